"""Helpers shared by the benchmark files (see conftest.py for how the suite times things)."""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numba import njit

from stokesfil import problem
from stokesfil.model.system import make_system_work
from stokesfil.studies.engine.provenance import Provenance

#: calls per benchmark round of the compiled loops
CALLS = 1000
#: rounds of the timing helpers below (median and spread over them)
ROUNDS = 7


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


def per_call(fn, args, seconds: float = 0.2) -> tuple[float, float]:
    """(median, max - min) over ROUNDS rounds of about ``seconds`` of the mean seconds of one
    call of ``fn(*args)`` from Python (a compiled function also pays numba's dispatch)."""
    fn(*args)
    t0 = time.perf_counter()
    fn(*args)
    once = max(time.perf_counter() - t0, 1e-7)
    calls = max(1, int(seconds / once))
    times = []
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn(*args)
        times.append((time.perf_counter() - t0) / calls)
    return statistics.median(times), max(times) - min(times)


@njit
def repeat_rhs(system, work, alpha, y, out, calls):
    """``calls`` right-hand sides inside compiled code (a call from Python also pays
    numba's dispatch, which unboxes every field of the system and its scratch: about 10 us
    for the filament's NamedTuples, more than the RHS of one filament)."""
    for _ in range(calls):
        problem.rhs(system, work, alpha, y, out)


def in_compiled_loop(system, work, alpha, y, out, seconds: float = 0.2) -> tuple[float, float]:
    """(median, max - min) over ROUNDS of the seconds of one RHS in a compiled loop."""
    repeat_rhs(system, work, alpha, y, out, 1)
    t0 = time.perf_counter()
    repeat_rhs(system, work, alpha, y, out, 100)
    calls = max(100, int(seconds / max((time.perf_counter() - t0) / 100, 1e-9)))
    times = []
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        repeat_rhs(system, work, alpha, y, out, calls)
        times.append((time.perf_counter() - t0) / calls)
    return statistics.median(times), max(times) - min(times)


def report_parser(doc: str) -> argparse.ArgumentParser:
    """The parser of a script that measures a report: its description the first paragraph
    of ``doc``, with ``--out`` (the report's directory, default reports/carpets) and
    ``--report-only`` (rewrite the markdown from the stored JSON instead of measuring)."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("reports/carpets"))
    parser.add_argument("--report-only", action="store_true")
    return parser


def measured_report(args: argparse.Namespace, name: str, command: str,
                    measure: Callable[[], dict], report: Callable[[dict], str],
                    **notes) -> None:
    """The report ``name`` in ``args.out``: its data read back from NAME.json
    (``--report-only``), or measured now with its provenance (the command, this machine, the
    commit; ``notes`` beside them) and written there; then NAME.md written from
    ``report(data)`` and printed."""
    json_path = args.out / f"{name}.json"
    if args.report_only:
        data = json.loads(json_path.read_text())
    else:
        prov = Provenance.start(command, **notes)
        data = measure()
        data["provenance"] = prov.finish().markdown()
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(data, indent=1) + "\n")
    text = report(data)
    (args.out / f"{name}.md").write_text(text)
    print(text)
