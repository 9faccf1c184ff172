"""Scripted experts: mink IK + the ChunkExecutor, with human-like variation, one script per task."""

from sim.experts.expert import ScriptedExpert
from sim.experts.scripts import SCRIPTS
from sim.experts.style import Style, StyleRanges

__all__ = ["SCRIPTS", "ScriptedExpert", "Style", "StyleRanges"]
