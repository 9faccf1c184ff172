"""`python -m policies.serve --checkpoint CK --port 8000`: a policy checkpoint behind openpi's websocket protocol.

openpi's own client (openpi_client.websocket_client_policy.WebsocketClientPolicy) works unchanged: on connect the
server sends a metadata dict (msgpack, openpi's numpy encoding: policies/wire.py); then each request is a dict

    observation/state (7,) float32, observation/images/<camera> uint8 HxWx3 (image mode) or
    observation/objects (k,) float32 (low-dim mode), prompt: str, reset: true (an episode's first request),
    executed_actions (s, 7) float32 + executed_mask (s,) bool (from the second request on: the block executed
    since the previous request, the memory's input), optional seed (with reset) and
    realtime {delay, shift, max_guidance} (real-time chunking, policies/rtc.py)

and the reply {actions (H, 7) float32, server_timing {infer_ms[, prev_total_ms]}}. One PolicyRunner (its memory)
per connection, sharing the loaded weights. A bad request gets the error as a text frame and close code 1011, as
openpi does; the server goes on serving the other connections. GET /healthz answers 200. With --api-key, a
connection must send `Authorization: Api-Key KEY` (else 401). Imports only policies and stack.core.
"""

from __future__ import annotations

import argparse
import asyncio
import http
import logging
import threading
import time
from typing import Any

import numpy as np
import torch
import websockets
from websockets.asyncio.server import ServerConnection, serve
from websockets.http11 import Request

from policies.checkpoint import load_checkpoint
from policies.config import CAMERAS
from policies.errors import ObservationError, PolicyError
from policies.observation import Observation
from policies.runner import PolicyRunner, RealTime
from policies.wire import pack, unpack
from stack.core import cli
from stack.core.errors import ConfigError

log = logging.getLogger("policies.serve")


class Session:
    """One connection's episode: the runner and the request protocol (reset first, then a block with each)."""

    def __init__(self, runner: PolicyRunner):
        self.runner = runner
        self.started = False

    def answer(self, request: Any) -> dict:
        if not isinstance(request, dict):
            raise ObservationError(f"a request must be a dict, got {type(request).__name__}")
        prompt = request.get("prompt")
        if not isinstance(prompt, str):
            raise ObservationError("request field 'prompt' (the instruction, a str) is missing")
        if request.get("reset", False):
            seed = request.get("seed")
            self.runner.reset(prompt, None if seed is None else int(seed))
            self.started = True
        elif not self.started:
            raise ObservationError("the episode's first request must carry reset: true")
        else:
            if "executed_actions" not in request or "executed_mask" not in request:
                raise ObservationError("from the second request on, send executed_actions (s, 7) float32 and "
                                       "executed_mask (s,) bool: the block executed since the previous request")
            block = np.array(request["executed_actions"])
            mask = np.array(request["executed_mask"])
            self.runner.feed_executed(block.astype(np.float32, copy=False), mask)
        images = {cam[len("observation/images/"):]: np.array(value) for cam, value in request.items()
                  if cam.startswith("observation/images/")}
        if "observation/state" not in request:
            raise ObservationError("request field 'observation/state' ((7,) float32) is missing")
        objects = request.get("observation/objects")
        obs = Observation(images=images, state=np.array(request["observation/state"], dtype=np.float32),
                          instruction=prompt, objects=None if objects is None else np.array(objects, np.float32))
        realtime = request.get("realtime")
        if realtime is not None:
            realtime = RealTime(int(realtime["delay"]), int(realtime["shift"]),
                                float(realtime.get("max_guidance", 5.0)))
        return {"actions": self.runner.act(obs, realtime)}


class PolicyServer:
    """The loaded checkpoint, served: `serve_forever()`, or `start()` on a thread (tests, benchmarks)."""

    def __init__(self, checkpoint: str, host: str = "127.0.0.1", port: int = 8000, api_key: str | None = None,
                 device: str = "cpu"):
        try:
            self.loaded = load_checkpoint(checkpoint, device)
        except PolicyError as err:
            raise ConfigError("--checkpoint", str(err), "pass a file written by `python -m policies.train`") from None
        self.host, self.port, self.api_key = host, port, api_key
        self.lock = threading.Lock()  # one inference at a time: the model's threads are the machine's cores
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._thread: threading.Thread | None = None
        self.metadata = self._metadata()

    def _metadata(self) -> dict:
        cfg, meta = self.loaded.base.cfg, self.loaded.meta
        plugin = self.loaded.plugin
        data = {"horizon": cfg.horizon, "exec_steps": cfg.exec_steps, "action_rate_hz": float(cfg.action_rate_hz),
                "obs_mode": cfg.obs_mode, "cameras": list(CAMERAS) if cfg.obs_mode == "images" else [],
                "instruction": meta.get("instruction"), "instructions": [meta["instruction"]] if meta.get(
                    "instruction") else [], "memory": plugin is not None and plugin.memory is not None,
                "realtime_chunking": True, "num_steps": cfg.num_steps}
        if cfg.obs_mode == "lowdim":
            data["objects_dim"] = cfg.object_dim
        else:
            data["image_size"] = cfg.image_size
            if meta.get("image_contract"):  # how its demonstrations' frames were made: clients make theirs alike
                data["image_contract"] = dict(meta["image_contract"])
        for key in ("task", "step_limit", "arm"):
            if meta.get(key) is not None:
                data[key] = meta[key]
        return data

    def runner(self) -> PolicyRunner:
        return PolicyRunner(self.loaded.base, self.loaded.norm, self.loaded.plugin)

    def _health(self, connection: ServerConnection, request: Request):
        if request.path == "/healthz":
            return connection.respond(http.HTTPStatus.OK, "OK\n")
        if self.api_key is not None and request.headers.get("Authorization") != f"Api-Key {self.api_key}":
            return connection.respond(http.HTTPStatus.UNAUTHORIZED, "missing or wrong Authorization: Api-Key\n")
        return None

    async def _handle(self, ws: ServerConnection) -> None:
        session = Session(self.runner())
        await ws.send(pack(self.metadata))
        previous_total = None
        while True:
            try:
                message = await ws.recv()
            except websockets.ConnectionClosed:
                return
            start = time.monotonic()
            try:
                request = unpack(message) if isinstance(message, bytes) else None
                reply = await asyncio.to_thread(self._infer, session, request)
            except Exception as err:  # noqa: BLE001: any bad request ends this connection only, named
                text = f"{type(err).__name__}: {err}"
                log.warning("policy server: request refused: %s", text)
                try:
                    await ws.send(text)
                    await ws.close(code=1011, reason="bad request: the error is in the previous frame")
                except websockets.ConnectionClosed:
                    pass
                return
            if previous_total is not None:
                reply["server_timing"]["prev_total_ms"] = previous_total * 1000
            try:
                await ws.send(pack(reply))
            except websockets.ConnectionClosed:
                return
            previous_total = time.monotonic() - start

    def _infer(self, session: Session, request: Any) -> dict:
        with self.lock:
            start = time.monotonic()
            reply = session.answer(request)
            reply["server_timing"] = {"infer_ms": (time.monotonic() - start) * 1000}
        return reply

    async def _serve(self, ready: threading.Event | None = None) -> None:
        self._loop, self._stop = asyncio.get_running_loop(), asyncio.Event()
        async with serve(self._handle, self.host, self.port, compression=None, max_size=None,
                         process_request=self._health) as server:
            self.port = server.sockets[0].getsockname()[1]  # port 0: the one the OS gave
            if ready is not None:
                ready.set()
            await self._stop.wait()

    def serve_forever(self) -> None:
        asyncio.run(self._serve())

    def start(self) -> PolicyServer:
        """Serve on a background thread; returns once listening (self.port is then the real port)."""
        ready = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._serve(ready)), name="policy-server",
                                        daemon=True)
        self._thread.start()
        if not ready.wait(30):
            raise RuntimeError(f"policy server did not start listening on {self.host}:{self.port}")
        return self

    def stop(self) -> None:
        if self._loop is not None and self._stop is not None and not self._loop.is_closed():
            self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(10)


def build_parser() -> argparse.ArgumentParser:
    parser = cli.parser("python -m policies.serve", "Serve a policy checkpoint over openpi's websocket protocol "
                        "(openpi's client works unchanged; one runner, with its memory, per connection).",
                        examples=["python -m policies.serve --checkpoint policies/checkpoints/r3_lowdim.pt "
                                  "--port 8000"])
    parser.add_argument("--checkpoint", required=True, metavar="PATH", help="the checkpoint to serve")
    cli.add_host(parser, "127.0.0.1", "where the policy server listens")
    parser.add_argument("--port", type=int, default=8000, help="port to listen on (default 8000; 0: any free)")
    parser.add_argument("--api-key", metavar="KEY", help="require `Authorization: Api-Key KEY` from clients")
    parser.add_argument("--device", default="cpu", help="torch device (cpu, cuda; default cpu)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1: fastest for small models)")
    return parser


@cli.command(build_parser)
def main(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise ConfigError("--port", f"must be in [0, 65535], got {args.port}", "use 8000")
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError("--device", f"{args.device} asked for, but torch sees no CUDA device", "use --device cpu")
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    server = PolicyServer(args.checkpoint, args.host, args.port, args.api_key, args.device)
    print(f"serving {args.checkpoint} on ws://{args.host}:{args.port} (metadata: {server.metadata})", flush=True)
    try:
        server.serve_forever()
    except OSError as err:
        raise ConfigError("--port", f"cannot listen on {args.host}:{args.port}: {err}", "pick a free port") from None
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
