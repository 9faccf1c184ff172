"""openpi's own client (the openpi-client package, unchanged) against policies.serve on 127.0.0.1.

openpi-client pins numpy < 2, so it gets its own virtual environment, built once with `python -m venv` + pip and
cached under .cache/openpi-client-venv (gitignored). Without a reachable package registry the test skips, saying so.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from policies import Observation, PolicyRunner
from policies.serve import PolicyServer

from tests.realtime.helpers import R3_INSTRUCTION, toy_checkpoint

VENV = Path(__file__).resolve().parents[2] / ".cache" / "openpi-client-venv"
PYTHON = VENV / "bin" / "python"

CLIENT = r"""
import json, sys
import numpy as np
from openpi_client.websocket_client_policy import WebsocketClientPolicy

policy = WebsocketClientPolicy(host="127.0.0.1", port=int(sys.argv[1]), api_key="k")
meta = policy.get_server_metadata()
out = {"meta": {k: meta[k] for k in ("horizon", "exec_steps", "action_rate_hz", "obs_mode", "memory", "objects_dim")},
       "numpy": np.__version__, "actions": []}
block = None
for k in range(3):
    rng = np.random.default_rng(k)
    obs = {"observation/state": rng.normal(size=7).astype(np.float32), "prompt": sys.argv[2],
           "observation/objects": rng.normal(size=7).astype(np.float32)}
    if k == 0:
        obs.update(reset=True, seed=7)
    else:
        obs.update(executed_actions=block, executed_mask=np.ones(10, bool))
    reply = policy.infer(obs)
    out["actions"].append(reply["actions"].tolist())
    out["dtype"] = str(reply["actions"].dtype)
    out["infer_ms"] = reply["server_timing"]["infer_ms"]
    block = reply["actions"][:10]
try:
    policy.infer({"prompt": sys.argv[2]})
except RuntimeError as err:
    out["error"] = str(err)
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def openpi_python():
    if not PYTHON.exists():
        made = subprocess.run([sys.executable, "-m", "venv", str(VENV)], capture_output=True, text=True)
        if made.returncode:
            pytest.skip(f"cannot make a venv for openpi-client: {made.stderr.strip()[-200:]}")
    check = subprocess.run([str(PYTHON), "-c", "import openpi_client.websocket_client_policy"], capture_output=True)
    if check.returncode:
        installed = subprocess.run([str(PYTHON), "-m", "pip", "install", "-q", "--timeout", "30", "openpi-client",
                                    "typing-extensions"],  # imported by its client, not declared by 0.1.2
                                   capture_output=True, text=True, timeout=600)
        if installed.returncode:
            pytest.skip(f"openpi-client not installable (package registry unreachable?): "
                        f"{installed.stderr.strip()[-300:]}")
    return PYTHON


def test_openpi_client_works_unchanged(openpi_python, tmp_path):
    server = PolicyServer(str(toy_checkpoint(tmp_path)), "127.0.0.1", 0, api_key="k").start()
    try:
        run = subprocess.run([str(openpi_python), "-c", CLIENT, str(server.port), R3_INSTRUCTION],
                             capture_output=True, text=True, timeout=120)
    finally:
        server.stop()
    assert run.returncode == 0, run.stderr[-2000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["numpy"].startswith("1.")  # really openpi's environment, numpy < 2
    assert out["meta"] == {"horizon": 20, "exec_steps": 10, "action_rate_hz": 25.0, "obs_mode": "lowdim",
                           "memory": True, "objects_dim": 7}
    assert out["dtype"] == "float32" and out["infer_ms"] > 0
    assert "Error in inference server" in out["error"] and "executed_actions" in out["error"]
    local = PolicyRunner.from_checkpoint(toy_checkpoint(tmp_path, "local.pt"))
    local.reset(R3_INSTRUCTION, 7)
    for k, actions in enumerate(out["actions"]):
        rng = np.random.default_rng(k)
        obs = Observation(state=rng.normal(size=7).astype(np.float32), instruction=R3_INSTRUCTION,
                          objects=rng.normal(size=7).astype(np.float32))
        if k:
            local.feed_executed(np.asarray(out["actions"][k - 1], np.float32)[:10], np.ones(10, bool))
        # float32 rounding apart: CI with a busy core beside it gave 4e-9 differences (the math library picks its
        # threads by load, so sums add in another order); a wrong seed or a missed feed is ~1e-2 off
        np.testing.assert_allclose(np.asarray(actions, np.float32), local.act(obs), rtol=0, atol=1e-6)
