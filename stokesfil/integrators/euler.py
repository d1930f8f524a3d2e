"""Forward Euler: y1 = y0 + h f(y0). The paper's method (docs/model.md §1, dt = 2e-5)."""

from __future__ import annotations

from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from .base import RHS_EVALS, MethodInfo, MethodWork, NativeMethod


class EulerWork(MethodWork):
    """Scratch of forward Euler (its type selects :func:`euler_step`)."""

    __slots__ = ()


@njit(cache=True)
def euler_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats):
    k1 = method_work.stages[0]
    problem.rhs(system, work, alpha, y, k1)
    stats[RHS_EVALS] += 1
    for i in range(y.shape[0]):
        y_out[i] = y[i] + h * k1[i]
    return 0.0


class Euler(NativeMethod):
    info = MethodInfo(
        name="euler", order=1, treatment="explicit", adaptive=False,
        summary="forward Euler, the paper's method; 1 RHS per step",
        default_dt=1e-5, stability_radius=2.0,
    )
    step = staticmethod(euler_step)
    work_class = EulerWork
    n_stages = 1
