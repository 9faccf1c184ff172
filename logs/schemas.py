"""The log's topics and their schemas: Foxglove's well-known protobuf schemas where one exists, JSON Schema otherwise.

Foxglove opens these files with no custom code: joint states (measured, approved, proposed) are
`foxglove.JointStates`, camera frames `foxglove.CompressedImage` (JPEG), the arm's link poses
`foxglove.FrameTransforms`, safety and stack events `foxglove.Log`. Each camera also gets
`foxglove.CameraCalibration` beside its images, both in the camera's optical frame (x right, y down, z forward;
published on /tf), so the 3D panel can project the images into the scene. What Foxglove has no schema for (the
servo tick bookkeeping, policy chunks, executed actions) is JSON with a JSON Schema, which Foxglove also reads
natively.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.Log_pb2 import Log
from google.protobuf import descriptor_pb2

PROFILE = ""  # no ROS profile: protobuf and JSON channels
JOINT_STATES = "/robot/joint_states"  # measured q, dq and gripper opening at every servo tick
APPROVED = "/robot/approved_target"  # what the safety supervisor sealed and sent, every tick
PROPOSED = "/robot/proposed_target"  # what the target source asked for, every tick (before safety)
SERVO = "/robot/servo"  # tick bookkeeping: tick index, loop time, robot mode, safety state
TRANSFORMS = "/tf"  # base -> link poses (forward kinematics), for Foxglove's 3D panel
CHUNK = "/action/chunk"  # each policy chunk (H x 7) when it is produced
EXECUTED = "/action/executed"  # per action step, the action really executed (post-safety)
LOG = "/log"  # safety transitions and stack events
OBJECTS = "/sim/objects"  # flat object poses (the low-dimensional observation), when a task records them


def camera_topic(camera: str) -> str:
    return f"/camera/{camera}/image"


def calibration_topic(camera: str) -> str:
    return f"/camera/{camera}/calibration"


def camera_of(topic: str) -> str | None:
    """The camera name of an image topic, or None for any other topic."""
    if topic.startswith("/camera/") and topic.endswith("/image"):
        return topic[len("/camera/"):-len("/image")]
    return None


GRIPPER_JOINT = "gripper"  # the gripper travels in JointStates as one more joint: its opening in [0, 1]

_NUMBERS = {"type": "array", "items": {"type": "number"}}

SERVO_SCHEMA = {
    "title": "nova.ServoTick",
    "type": "object",
    "properties": {
        "tick": {"type": "integer"},
        "t": {"type": "number", "description": "s since the loop started (loop clock)"},
        "stamp_ns": {"type": "integer", "description": "state stamp: monotonic ns (simulated ns on the twin)"},
        "seq": {"type": "integer"},
        "mode": {"type": "string"},
        "collision": {"type": "boolean"},
        "safety": {"type": "string", "description": "the supervisor's state after this tick"},
        "stale": {"type": "boolean", "description": "the source had no fresh plan"},
    },
}

CHUNK_SCHEMA = {
    "title": "nova.ActionChunk",
    "type": "object",
    "properties": {
        "stamp_ns": {"type": "integer", "description": "loop-clock ns of the observation the chunk answers"},
        "step": {"type": "integer", "description": "action step the chunk starts at"},
        "actions": {"type": "array", "items": _NUMBERS, "description": "H rows of 6 joints (rad) + gripper"},
    },
}

EXECUTED_SCHEMA = {
    "title": "nova.ExecutedAction",
    "type": "object",
    "properties": {
        "stamp_ns": {"type": "integer", "description": "loop-clock ns at the start of the action step"},
        "step": {"type": "integer"},
        "action": {**_NUMBERS, "description": "6 joints (rad) + gripper, as approved and sent"},
        "valid": {"type": "boolean", "description": "false for padding of a block cut short"},
    },
}


OBJECTS_SCHEMA = {
    "title": "nova.ObjectPoses",
    "type": "object",
    "properties": {
        "stamp_ns": {"type": "integer"},
        "values": {**_NUMBERS, "description": "flat object poses, e.g. k objects x (x, y, z, qx, qy, qz, qw)"},
    },
}


@dataclass(frozen=True)
class SchemaSpec:
    name: str
    encoding: str  # MCAP schema encoding
    message_encoding: str  # MCAP channel message encoding
    data: bytes


def protobuf_spec(message_class) -> SchemaSpec:
    """A protobuf schema as MCAP wants it: the message's full name and a FileDescriptorSet with its dependencies."""
    files = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(file_descriptor) -> None:
        if file_descriptor.name in seen:
            return
        seen.add(file_descriptor.name)
        for dependency in file_descriptor.dependencies:
            add(dependency)
        file_descriptor.CopyToProto(files.file.add())

    add(message_class.DESCRIPTOR.file)
    return SchemaSpec(message_class.DESCRIPTOR.full_name, "protobuf", "protobuf", files.SerializeToString())


def json_spec(schema: dict) -> SchemaSpec:
    return SchemaSpec(schema["title"], "jsonschema", "json", json.dumps(schema).encode())


def topic_schemas() -> dict[str, SchemaSpec]:
    """Every fixed topic and its schema (camera topics take `image_schema()` and `calibration_schema()`)."""
    joints = protobuf_spec(JointStates)
    return {
        JOINT_STATES: joints,
        APPROVED: joints,
        PROPOSED: joints,
        SERVO: json_spec(SERVO_SCHEMA),
        TRANSFORMS: protobuf_spec(FrameTransforms),
        CHUNK: json_spec(CHUNK_SCHEMA),
        EXECUTED: json_spec(EXECUTED_SCHEMA),
        LOG: protobuf_spec(Log),
        OBJECTS: json_spec(OBJECTS_SCHEMA),
    }


def image_schema() -> SchemaSpec:
    return protobuf_spec(CompressedImage)


def calibration_schema() -> SchemaSpec:
    return protobuf_spec(CameraCalibration)
