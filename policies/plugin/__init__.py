"""The ActMem memory plug-in: execution memory (Mamba-2), PreAction Expert, handover."""

from policies.plugin.actmem import ActMem
from policies.plugin.memory import ExecutionMemory, MemoryState
from policies.plugin.pae import HistoryKV, PreActionExpert

__all__ = ["ActMem", "ExecutionMemory", "HistoryKV", "MemoryState", "PreActionExpert"]
