"""The memoryless flow-matching base VLA and the interface the plug-in relies on."""

from policies.base.interface import KV, ExpertParts, FlowBase, ObsBatch, PrefixKV, run_expert
from policies.base.model import FlowVLA

__all__ = ["KV", "ExpertParts", "FlowBase", "FlowVLA", "ObsBatch", "PrefixKV", "run_expert"]
