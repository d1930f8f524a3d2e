"""Classical fourth-order Runge-Kutta (fixed step, 4 RHS per step)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..model.system import system_rhs
from .base import RHS_EVALS, MethodInfo, NativeMethod


class RK4Work(NamedTuple):
    k1: np.ndarray
    k2: np.ndarray
    k3: np.ndarray
    k4: np.ndarray
    stage: np.ndarray


@njit(cache=True)
def rk4_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats):
    n = y.shape[0]
    k1, k2, k3, k4, stage = mwork.k1, mwork.k2, mwork.k3, mwork.k4, mwork.stage
    system_rhs(system, work, alpha, y, k1)
    for i in range(n):
        stage[i] = y[i] + 0.5 * h * k1[i]
    system_rhs(system, work, alpha, stage, k2)
    for i in range(n):
        stage[i] = y[i] + 0.5 * h * k2[i]
    system_rhs(system, work, alpha, stage, k3)
    for i in range(n):
        stage[i] = y[i] + h * k3[i]
    system_rhs(system, work, alpha, stage, k4)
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

    def make_workspace(self, system) -> RK4Work:
        n = 2 * system.n_filaments * system.n_nodes
        return RK4Work(*(np.zeros(n) for _ in range(5)))
