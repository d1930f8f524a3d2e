"""Classical fourth-order Runge-Kutta (fixed step, 4 RHS per step)."""

from __future__ import annotations

from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from .base import RHS_EVALS, MethodInfo, MethodWork, NativeMethod


class RK4Work(MethodWork):
    """Scratch of classical Runge-Kutta (its type selects :func:`rk4_step`)."""

    __slots__ = ()


@njit(cache=True)
def rk4_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats):
    n = y.shape[0]
    st = method_work.stages
    k1, k2, k3, k4, stage = st[0], st[1], st[2], st[3], st[4]
    problem.rhs(system, work, alpha, y, k1)
    for i in range(n):
        stage[i] = y[i] + 0.5 * h * k1[i]
    problem.rhs(system, work, alpha, stage, k2)
    for i in range(n):
        stage[i] = y[i] + 0.5 * h * k2[i]
    problem.rhs(system, work, alpha, stage, k3)
    for i in range(n):
        stage[i] = y[i] + h * k3[i]
    problem.rhs(system, work, alpha, stage, k4)
    stats[RHS_EVALS] += 4
    for i in range(n):
        y_out[i] = y[i] + h * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0
    return 0.0


class RK4(NativeMethod):
    info = MethodInfo(
        name="rk4", order=4, treatment="explicit", adaptive=False,
        summary="classical Runge-Kutta; 4 RHS per step",
        default_dt=2e-5, stability_radius=2.785,
    )
    step = staticmethod(rk4_step)
    work_class = RK4Work
    n_stages = 5
