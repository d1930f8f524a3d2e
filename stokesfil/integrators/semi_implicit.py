"""Linearly implicit (Rosenbrock-)Euler with the elastic forces implicit, mobility frozen.

    (I - h M(y0) J_f(y0)) dy = h M(y0) f(y0),   y1 = y0 + dy

J_f is the exact Jacobian of the node forces (:func:`planar_forces_jacobian`); M is frozen at
the step start, so the neglected (dM/dy) f term, which is not stiff, is treated explicitly.
First order, L-stable for the stiff elastic modes: stable at steps far beyond forward Euler.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model.system import system_jacobian
from .base import JAC_EVALS, LU_DECOMPS, RHS_EVALS, MethodInfo, NativeMethod
from .linalg import lu_factor, lu_solve


@njit(cache=True)
def factor_w(system, work, mwork, alpha, y, gamma_h, k1, stats):
    """Build W = I - gamma_h M J_f at y, factor it in mwork.jac, and put f_sys(y) in k1.

    mwork.jac holds M J_f, then the LU of W. Returns False if W is singular. The RHS value
    comes with the Jacobian (system_jacobian leaves M and f in work): one dense product.
    """
    n = y.shape[0]
    jac = mwork.jac
    system_jacobian(system, work, alpha, y, jac)
    stats[JAC_EVALS] += 1
    # f_sys = M f from the stored mobility and forces
    f = work.forces.reshape(-1)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += work.mobility[i, j] * f[j]
        k1[i] = s
    stats[RHS_EVALS] += 1
    for i in range(n):
        for j in range(n):
            jac[i, j] = -gamma_h * jac[i, j]
        jac[i, i] += 1.0
    stats[LU_DECOMPS] += 1
    return lu_factor(jac, mwork.piv)


@njit(cache=True)
def linearly_implicit_euler_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats):
    k1 = mwork.stages[0]
    if not factor_w(system, work, mwork, alpha, y, h, k1, stats):
        y_out[:] = np.nan
        return 0.0
    lu_solve(mwork.jac, mwork.piv, k1)
    for i in range(y.shape[0]):
        y_out[i] = y[i] + h * k1[i]
    return 0.0


class LinearlyImplicitEuler(NativeMethod):
    info = MethodInfo(
        name="semi-implicit", order=1, treatment="linearly implicit", adaptive=False,
        summary="Rosenbrock-Euler: exact elastic Jacobian, mobility frozen; 1 LU per step",
        default_dt=2e-4,
    )
    step = staticmethod(linearly_implicit_euler_step)
    n_stages = 1
    needs_jacobian = True
