"""policies.serve over a real websocket on 127.0.0.1: openpi's protocol (metadata, requests, replies, the error
frame + 1011), one runner per connection, /healthz, the API key; and the stack's RemoteRunner against it."""

import http.client

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosedError
from websockets.sync.client import connect

from policies import Observation, PolicyRunner
from policies.serve import PolicyServer
from policies.wire import pack, unpack
from stack.remote_policy import PolicyServerError, RemoteRunner

from tests.realtime.helpers import R3_INSTRUCTION, toy_checkpoint


@pytest.fixture
def server(tmp_path):
    servers = []

    def make(**kwargs):
        s = PolicyServer(str(toy_checkpoint(tmp_path)), "127.0.0.1", 0, **kwargs).start()
        servers.append(s)
        return s

    yield make
    for s in servers:
        s.stop()


ROUNDING = 1e-6  # float32 actions of magnitude ~1, summed in another order


def request(seed=0, reset=False, block=None):
    rng = np.random.default_rng(seed)
    r = {"observation/state": rng.normal(size=7).astype(np.float32), "prompt": R3_INSTRUCTION,
         "observation/objects": rng.normal(size=7).astype(np.float32)}
    if reset:
        r.update(reset=True, seed=7)
    if block is not None:
        r.update(executed_actions=block, executed_mask=np.ones(10, bool))
    return r


def test_metadata_replies_and_memory_match_a_local_runner(server, tmp_path):
    s = server()
    local = PolicyRunner.from_checkpoint(toy_checkpoint(tmp_path, "local.pt"))
    local.reset(R3_INSTRUCTION, 7)
    with connect(f"ws://127.0.0.1:{s.port}", max_size=None) as ws:
        meta = unpack(ws.recv())
        assert meta["horizon"] == 20 and meta["exec_steps"] == 10 and meta["action_rate_hz"] == 25.0
        assert meta["obs_mode"] == "lowdim" and meta["objects_dim"] == 7 and meta["cameras"] == []
        assert meta["memory"] is True and meta["instruction"] == R3_INSTRUCTION and meta["task"] == "R3"
        block = None
        for k in range(3):
            ws.send(pack(request(k, reset=k == 0, block=block)))
            reply = unpack(ws.recv())
            r = request(k)
            obs = Observation(state=r["observation/state"], instruction=R3_INSTRUCTION,
                              objects=r["observation/objects"])
            if block is not None:
                local.feed_executed(block, np.ones(10, bool))
            expected = local.act(obs)
            assert reply["actions"].dtype == np.float32 and reply["actions"].shape == (20, 7)
            np.testing.assert_array_equal(reply["actions"], expected)  # the same memory, the same noise
            assert reply["server_timing"]["infer_ms"] > 0
            block = expected[:10]


def test_a_bad_request_gets_the_error_and_1011_and_the_server_serves_on(server):
    s = server()
    with connect(f"ws://127.0.0.1:{s.port}") as good:
        unpack(good.recv())
        with connect(f"ws://127.0.0.1:{s.port}") as bad:
            unpack(bad.recv())
            bad.send(pack({"prompt": R3_INSTRUCTION, "reset": True}))  # no observation/state
            text = bad.recv()
            assert isinstance(text, str) and "observation/state" in text
            with pytest.raises(ConnectionClosedError) as closed:
                bad.recv()
            assert closed.value.rcvd.code == 1011
        with connect(f"ws://127.0.0.1:{s.port}") as second:  # a second episode without reset: refused, named
            unpack(second.recv())
            second.send(pack(request(0)))
            assert "reset: true" in second.recv()
        good.send(pack(request(0, reset=True)))
        assert unpack(good.recv())["actions"].shape == (20, 7)  # the other connection was not disturbed


def test_healthz_and_the_api_key(server):
    s = server(api_key="sesame")
    conn = http.client.HTTPConnection("127.0.0.1", s.port, timeout=5)
    conn.request("GET", "/healthz")
    assert conn.getresponse().status == 200
    with pytest.raises(PolicyServerError, match="HTTP 401"):
        RemoteRunner(f"ws://127.0.0.1:{s.port}", api_key="wrong")
    runner = RemoteRunner(f"ws://127.0.0.1:{s.port}", api_key="sesame")
    assert runner.horizon == 20
    runner.close()


def test_remote_runner_names_a_dead_and_a_stalled_server(server):
    s = server()
    runner = RemoteRunner(f"ws://127.0.0.1:{s.port}", timeout_s=0.5)
    r = request(0)
    obs = Observation(state=r["observation/state"], instruction=R3_INSTRUCTION, objects=r["observation/objects"])
    runner.reset(R3_INSTRUCTION)
    assert runner.act(obs).shape == (20, 7)
    with s.lock:  # the model busy past the timeout: a stall
        runner.feed_executed(np.zeros((10, 7), np.float32), np.ones(10, bool))
        with pytest.raises(PolicyServerError, match="stalled: no answer within 0.5 s"):
            runner.act(obs)
    s.stop()
    with pytest.raises(PolicyServerError, match="closed the connection|failed"):
        runner.act(obs)
    with pytest.raises(PolicyServerError, match="unreachable"):
        RemoteRunner(f"ws://127.0.0.1:{s.port}", timeout_s=0.5)


def test_realtime_requests_are_guided_as_in_process(server, tmp_path):
    from policies import RealTime

    s = server()
    local = PolicyRunner.from_checkpoint(toy_checkpoint(tmp_path, "local.pt"))
    remote = RemoteRunner(f"ws://127.0.0.1:{s.port}")
    chunks = {}
    for name, runner in (("local", local), ("remote", remote)):
        runner.reset(R3_INSTRUCTION, 7)
        got = []
        for k in range(3):
            r = request(k)
            obs = Observation(state=r["observation/state"], instruction=R3_INSTRUCTION,
                              objects=r["observation/objects"])
            if k:
                runner.feed_executed(got[-1][:10], np.ones(10, bool))
            got.append(runner.act(obs, RealTime(2, 10, 5.0)))
        chunks[name] = got
    # The same guided solve; equal to float32 rounding only: the guidance's backward pass runs on the server's thread,
    # whose intra-op split is not the test thread's (bit-equal with OMP_NUM_THREADS=1; up to 2e-9 apart beside two
    # busy processes on 2 cores, 25 Dec).
    for a, b in zip(chunks["local"], chunks["remote"]):
        np.testing.assert_allclose(a, b, rtol=0, atol=ROUNDING)
    plain = PolicyRunner.from_checkpoint(toy_checkpoint(tmp_path, "plain.pt"))
    plain.reset(R3_INSTRUCTION, 7)
    r = request(0)
    plain.act(Observation(state=r["observation/state"], instruction=R3_INSTRUCTION, objects=r["observation/objects"]))
    plain.feed_executed(chunks["local"][0][:10], np.ones(10, bool))
    r = request(1)
    second = plain.act(Observation(state=r["observation/state"], instruction=R3_INSTRUCTION,
                                   objects=r["observation/objects"]))
    assert np.abs(second - chunks["remote"][1]).max() > 1000 * ROUNDING  # the guidance acted on the server (0.026)
    remote.close()
