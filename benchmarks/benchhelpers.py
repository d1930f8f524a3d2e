"""Helpers shared by the benchmark files (see conftest.py for how the suite times things)."""

from __future__ import annotations

import numpy as np

from stokesfil.model.system import make_system_work

#: calls per benchmark round of the compiled loops
CALLS = 1000


def record_per_call(benchmark, calls: int) -> None:
    """Store the per-call minimum and mean (s) once the rounds are done."""
    benchmark.extra_info["calls_per_round"] = calls
    stats = getattr(benchmark, "stats", None)
    if stats is not None and getattr(stats, "stats", None) is not None:
        benchmark.extra_info["min_seconds_per_call"] = stats.stats.min / calls
        benchmark.extra_info["mean_seconds_per_call"] = stats.stats.mean / calls


class Problem:
    """A scene's compiled system, RHS scratch and initial state."""

    def __init__(self, scene):
        self.scene = scene
        self.system = scene.system()
        self.work = make_system_work(self.system)
        self.y, self.alpha = scene.initial_state()
        self.out = np.empty_like(self.y)
