"""pytest-benchmark suite of stokesfil (not part of the default test run).

Run it with ``pytest benchmarks`` (the default ``testpaths`` is ``tests``), e.g.

    pytest benchmarks --benchmark-json=bench.json        # one run, saved
    pytest benchmarks --benchmark-autosave               # .benchmarks/<machine>/NNNN_*.json
    pytest benchmarks --benchmark-compare=0001 --benchmark-group-by=group
    python benchmarks/summarize.py bench.json > reports/benchmarks.md

Compiled functions are timed through a compiled loop of many calls (``stokesfil.bench``'s
``repeat_*`` functions, e.g. 1000 calls of ``system_rhs`` in one numba loop) and the round
time is divided by the number of calls: timing one call from Python would mostly measure
numba's argument unboxing (several microseconds, as long as an N = 20 RHS). Errors and work
counts go in ``benchmark.extra_info`` so ``--benchmark-compare`` keeps them next to times.
"""

from __future__ import annotations

import pytest
from benchhelpers import Problem

from stokesfil.model.scene import pair_scene, single_scene
from stokesfil.studies.engine import Provenance


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """Benchmarks time in one process: the test suite's ``-n auto`` (pyproject addopts)
    would distribute them, and pytest-benchmark switches itself off under xdist; the
    suite's ``--benchmark-disable`` is undone here."""
    config.option.numprocesses = 0
    config.option.dist = "no"
    config.option.benchmark_disable = False


def pytest_benchmark_update_machine_info(config, machine_info):
    """CPU model and the versions that set the speed, next to pytest-benchmark's own."""
    facts = Provenance.start("pytest benchmarks").as_dict()
    machine_info["stokesfil"] = {k: facts[k] for k in ("cpu", "cores", "load_start",
                                                       "versions", "commit")}


@pytest.fixture(scope="session")
def single():
    """One N = 20 filament, M_b = 2, straight and normal to the wall."""
    return Problem(single_scene(base_moment=2.0))


@pytest.fixture(scope="session")
def pair():
    """Two N = 20 filaments, d = 0.7, M_b = 2, coupled (the paper's pair)."""
    return Problem(pair_scene(separation=0.7, base_moment=2.0))
