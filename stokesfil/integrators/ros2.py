"""ROS2: two-stage second-order Rosenbrock-W method with an embedded first-order estimate.

Verwer, Spee, Blom & Hundsdorfer, SIAM J. Sci. Comput. 20 (1999) 1456:

    W = I - gamma h A,   gamma = 1 + 1/sqrt(2),   A = M(y0) J_f(y0)
    W k1 = F(y0)
    W k2 = F(y0 + h k1) - 2 k1
    y1   = y0 + (3/2) h k1 + (1/2) h k2,    error = y1 - (y0 + h k1) = h (k1 + k2) / 2

It is second order for any matrix A (a W-method), so freezing the mobility costs no order,
and L-stable. One Jacobian, one LU and two RHS per step; adaptive through the error norm.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model.system import system_rhs
from .base import RHS_EVALS, MethodInfo, NativeMethod, scaled_error_norm
from .linalg import lu_solve
from .semi_implicit import factor_w

GAMMA = 1.0 + 1.0 / np.sqrt(2.0)


@njit(cache=True)
def ros2_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats):
    n = y.shape[0]
    k1, k2, stage = mwork.stages[0], mwork.stages[1], mwork.stages[2]
    if not factor_w(system, work, mwork, alpha, y, GAMMA * h, k1, stats):
        y_out[:] = np.nan
        return np.inf
    lu_solve(mwork.jac, mwork.piv, k1)
    for i in range(n):
        stage[i] = y[i] + h * k1[i]
    system_rhs(system, work, alpha, stage, k2)
    stats[RHS_EVALS] += 1
    for i in range(n):
        k2[i] -= 2.0 * k1[i]
    lu_solve(mwork.jac, mwork.piv, k2)
    for i in range(n):
        y_out[i] = y[i] + 1.5 * h * k1[i] + 0.5 * h * k2[i]
        stage[i] = 0.5 * h * (k1[i] + k2[i])  # local error estimate
    return scaled_error_norm(stage, y, y_out, tols)


class ROS2(NativeMethod):
    info = MethodInfo(
        name="ros2", order=2, treatment="linearly implicit", adaptive=True,
        summary="2-stage Rosenbrock-W (Verwer 1999), embedded order 1, adaptive; 1 LU + 2 RHS",
        default_dt=1e-4, default_rtol=1e-5,
    )
    step = staticmethod(ros2_step)
    n_stages = 3
    needs_jacobian = True
