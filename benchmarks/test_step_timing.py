"""One step of every native integrator, 1 and 2 filaments, with its local error."""

from __future__ import annotations

import numpy as np
import pytest
from benchhelpers import record_per_call

from stokesfil.integrators.base import N_STATS, STAT_NAMES
from stokesfil.integrators.registry import METHODS, get
from stokesfil.studies.bench.timing import repeat_native_step

NATIVE = [name for name in METHODS if METHODS[name].info.kind == "native"]
STEPS = 200  # steps per benchmark round (a Jacobian step of a pair takes ~0.1-0.3 ms)


def reference_step(p, h: float, substeps: int = 64) -> np.ndarray:
    """rk4 with h / substeps from the same state: the exact step to ~1e-15 here."""
    rk4 = get("rk4")
    method_work = rk4.make_workspace(p.y.size)
    stats = np.zeros(N_STATS, dtype=np.int64)
    y = p.y.copy()
    y_next = np.empty_like(y)
    tols = np.zeros(2)
    for _ in range(substeps):
        repeat_native_step(p.system, p.work, method_work, p.alpha, y,
                           h / substeps, tols, y_next, stats, 1)
        y[:] = y_next
    return y


@pytest.mark.benchmark(group="one step")
@pytest.mark.parametrize("scene_name", ["single", "pair"])
@pytest.mark.parametrize("method", NATIVE)
def test_native_step(benchmark, request, method, scene_name):
    p = request.getfixturevalue(scene_name)
    m = get(method)
    info = m.info
    h = info.default_dt  # the method's default (first) step
    method_work = m.make_workspace(p.y.size)
    tols = np.array([info.default_rtol or 0.0, info.default_rtol or 0.0])
    stats = np.zeros(N_STATS, dtype=np.int64)
    y_out = np.empty_like(p.y)
    benchmark(repeat_native_step, p.system, p.work, method_work, p.alpha, p.y,
              h, tols, y_out, stats, STEPS)
    # per-step work counts from one more single step
    one = np.zeros(N_STATS, dtype=np.int64)
    repeat_native_step(p.system, p.work, method_work, p.alpha, p.y, h, tols,
                       y_out, one, 1)
    local_error = float(np.max(np.abs(y_out - reference_step(p, h))))
    benchmark.extra_info.update(
        method=method, h=h, filaments=p.system.n_filaments, local_error_max_norm=local_error,
        **{f"{k}_per_step": int(v) for k, v in zip(STAT_NAMES, one, strict=True) if v},
    )
    record_per_call(benchmark, STEPS)
    assert np.isfinite(local_error) and local_error < 1e-2

