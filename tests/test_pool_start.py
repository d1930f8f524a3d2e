"""The sweep's process pool: on Linux its workers are forked from the parent after the parent
warmed the kernels, so they start with the compiled code in memory (nothing to import or
load again), and they ignore the ending signals whatever handlers the parent installed."""

from __future__ import annotations

import os
import signal
import sys

import pytest

from stokesfil.integrators import driver
from stokesfil.sweep import Grid, get_kind
from stokesfil.sweep.executors import LocalPool, start_method

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="workers are forked on Linux only")


def worker_state(params: dict) -> dict:
    """What a worker holds before it runs anything: the compiled versions of the driver
    loop in its memory, whether it has the modules of the parent (pytest: a copy of this
    process), its actions of the ending signals, its process ids."""
    return {"run_segment_versions": len(driver.run_segment.overloads),
            "copy_of_parent": "pytest" in sys.modules,
            "ending_signals_ignored": all(signal.getsignal(s) == signal.SIG_IGN for s in
                                          (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)),
            "pid": os.getpid(), "parent": os.getppid()}


@linux_only
def test_forked_workers_start_with_the_warmed_kernels_and_ignore_ending_signals():
    kind = get_kind("filament-pair")
    point = Grid("filament-pair", {"N": (10,), "T": (0.6,), "Tstar": (0.3,)}).points()[0]
    assert start_method() == "fork"
    before = signal.signal(signal.SIGTERM, lambda *_: None)  # a handler the workers drop
    pool = LocalPool(2)
    try:
        pool.warm(kind.warm, dict(point.params))  # loads the loop here, in the parent
        loaded = len(driver.run_segment.overloads)
        outcomes = [pool.outcome(pool.submit(worker_state, {}, "1")) for _ in range(4)]
    finally:
        pool.close()
        signal.signal(signal.SIGTERM, before)
    assert loaded >= 1
    states = [o["results"] for o in outcomes]
    assert all(o["status"] == "ok" for o in outcomes)
    assert all(s["copy_of_parent"] for s in states)  # forked, not a fresh interpreter
    assert all(s["run_segment_versions"] == loaded for s in states)  # inherited, not loaded
    assert all(s["ending_signals_ignored"] for s in states)  # the parent's handler dropped
    assert all(s["parent"] == os.getpid() and s["pid"] != os.getpid() for s in states)


@linux_only
def test_a_pool_after_threaded_kernels_spawns(monkeypatch):
    """Once numba's threading layer runs in the parent its threads cannot be forked: the
    pool spawns fresh interpreters instead."""
    import numba.np.ufunc.parallel as parallel

    monkeypatch.setattr(parallel, "_is_initialized", True)
    assert start_method() == "spawn"
