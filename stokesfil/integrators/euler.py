"""Forward Euler: y1 = y0 + h f(y0). The paper's method (MODEL.md section 1, dt = 2e-5)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..model.system import system_rhs
from .base import RHS_EVALS, MethodInfo, NativeMethod


class EulerWork(NamedTuple):
    k1: np.ndarray


@njit(cache=True)
def euler_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats):
    system_rhs(system, work, alpha, y, mwork.k1)
    stats[RHS_EVALS] += 1
    for i in range(y.shape[0]):
        y_out[i] = y[i] + h * mwork.k1[i]
    return 0.0


class Euler(NativeMethod):
    info = MethodInfo(
        name="euler", order=1, treatment="explicit", adaptive=False,
        summary="forward Euler, the paper's method; 1 RHS per step",
        default_dt=1e-5, stability_radius=2.0,
    )
    step = staticmethod(euler_step)

    def make_workspace(self, system) -> EulerWork:
        return EulerWork(k1=np.zeros(2 * system.n_filaments * system.n_nodes))
