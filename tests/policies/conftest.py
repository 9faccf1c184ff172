"""Set-up for the policies tests.

The folder tests/policies has the same name as the package `policies`; run as `pytest` (not `python -m pytest`),
pytest puts tests/ on sys.path without the repository root, and `import policies` would find this folder as a
namespace package instead of the real one. Putting the root first keeps every way of running the tests working.
Small CPU models run fastest on one thread (less dispatch overhead than work).
"""

import sys
from pathlib import Path

import torch

ROOT = str(Path(__file__).resolve().parents[2])
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
if getattr(sys.modules.get("policies"), "__file__", "") is None:  # a namespace package picked up earlier
    del sys.modules["policies"]

torch.set_num_threads(1)
