"""Linearly implicit (Rosenbrock-W) methods, written as data tables and one compiled step.

Every method here solves, per stage, a linear system with the same matrix

    W = I - gamma h A,   A = M(y) J_f(y)

where J_f is the exact Jacobian of the elastic node forces and the mobility M is frozen at
the state y where A was formed. A is not the full RHS Jacobian (the (dM/dy) f term is left
out), ros2 keeps it for a few steps (the table's max age) and event location reuses the
crossing step's A for every trial, which is why only W-methods (order conditions that hold
for any A) are used: they keep their order. For the same reason W may leave out the
coupling between filaments: on rows of three or more W is block-diagonal, one block per
filament (:attr:`RosenbrockW.min_blocks`), and its LUs cost O(n N^3) instead of O((nN)^3).

Tables are given in the Hairer-Wanner form (gamma, alpha, Gamma, b, b_hat) and run in the
transformed variables u_i = sum_j Gamma_ij k_j (Hairer & Wanner, Solving ODEs II, IV.7),
which need no matrix-vector products with A:

    W u_i = gamma [ h F(y0 + sum_{j<i} a_ij u_j) + sum_{j<i} c_ij u_j ]
    y1 = y0 + sum_i m_i u_i,      error = sum_i (m_i - m_hat_i) u_i

with G = (Gamma + gamma I)^-1, a = alpha G, c = diag(1/gamma) - G, m = b G, m_hat = b_hat G.

Methods:
- ``semi-implicit``: linearly implicit Euler (s = 1, gamma = 1), order 1, L-stable; a fresh
  A every step (a fixed-step method has no error estimate to catch a stale one).
- ``ros2``: Verwer, Spee, Blom & Hundsdorfer, SIAM J. Sci. Comput. 20 (1999) 1456;
  2 stages, order 2 for any A, embedded order 1, L-stable.
- ``ros34pw2``: Rang & Angermann, BIT 45 (2005) 761; 4 stages, W-method of order 3,
  embedded order 2, L-stable and stiffly accurate.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from .base import (
    JAC_AGE,
    JAC_EVALS,
    JAC_FROZEN,
    JAC_MAX_AGE,
    JAC_VALID,
    LU_GAMMA_H,
    RHS_EVALS,
    MethodInfo,
    MethodWork,
    NativeMethod,
    drop_jacobian,
    factor_iteration_matrix,
    scaled_error_norm,
    solve_iteration_matrix,
)


def transformed_table(gamma: float, stage_alpha, big_gamma, b, b_hat=None,
                      jacobian_max_age: int = 0) -> np.ndarray:
    """Pack (s, gamma, max age of A, a, c, m, m - m_hat) into one array for the compiled step.

    jacobian_max_age: how many further steps may reuse A (0: a fresh A every step).
    """
    stage_alpha = np.atleast_2d(np.asarray(stage_alpha, dtype=float))
    s = stage_alpha.shape[0]
    g_full = np.asarray(big_gamma, dtype=float) + gamma * np.eye(s)
    g_inv = np.linalg.inv(g_full)
    a = stage_alpha @ g_inv
    c = np.diag(np.full(s, 1.0 / gamma)) - g_inv
    m = np.asarray(b, dtype=float) @ g_inv
    err = np.zeros(s) if b_hat is None else m - np.asarray(b_hat, dtype=float) @ g_inv
    return np.concatenate([[s, gamma, jacobian_max_age], np.tril(a, -1).ravel(),
                           np.tril(c, -1).ravel(), m, err])


_G2 = 1.0 + 1.0 / np.sqrt(2.0)
_G34 = 4.3586652150845900e-01
#: method name -> packed table
TABLES = {
    "semi-implicit": transformed_table(1.0, [[0.0]], [[0.0]], [1.0], jacobian_max_age=0),
    # ros2 and its embedded Euler are both W-methods, so A may be kept a few steps; the
    # error estimate of ros34pw2 is not robust to a stale A (kept 1, 2 or 4 steps on the
    # pair at M_b = 3: 22,700-25,300 rejected steps instead of 8, 1.6x slower;
    # reports/benchmarks.md), so it forms A every step
    "ros2": transformed_table(_G2, [[0, 0], [1.0, 0]], [[0, 0], [-2.0 * _G2, 0]],
                              [0.5, 0.5], [1.0, 0.0], jacobian_max_age=4),
    "ros34pw2": transformed_table(
        _G34,
        [[0, 0, 0, 0],
         [8.7173304301691801e-01, 0, 0, 0],
         [8.4457060015369423e-01, -1.1299064236484185e-01, 0, 0],
         [0, 0, 1.0, 0]],
        [[0, 0, 0, 0],
         [-8.7173304301691801e-01, 0, 0, 0],
         [-9.0338057013044082e-01, 5.4180672388095326e-02, 0, 0],
         [2.4212380706095346e-01, -1.2232505839045147e00, 5.4526025533510214e-01, 0]],
        [2.4212380706095346e-01, -1.2232505839045147e00, 1.5452602553351020e00,
         4.3586652150845900e-01],
        [3.7810903145819369e-01, -9.6042292212423178e-02, 0.5, 2.1793326075422950e-01],
    ),
}


@njit(cache=True)
def factor_w(system, work, method_work, alpha, y, gamma_h, max_age, f_out, stats):
    """Factor W = I - gamma_h A in method_work.jac and put F(y) = M f in f_out.

    A (the problem's ``rhs_and_block_jacobian``: the blocks W is factored in) is recomputed
    when the kept one is invalid or max_age steps old (and not frozen,
    :func:`.base.freeze_jacobian`), F(y) coming with it; otherwise the kept A is reused and
    F(y) is one RHS. The LU is reused too when neither A nor gamma_h changed (the controller
    holds h for small changes so that this happens).
    Returns False if W is singular.
    """
    state = method_work.jacobian_state
    amat = method_work.amat
    fresh = state[JAC_VALID] == 0.0 or (state[JAC_AGE] >= max_age and state[JAC_FROZEN] == 0.0)
    if fresh:
        # only the blocks W is factored in (one: the whole A, the same call as
        # rhs_and_jacobian)
        problem.rhs_and_block_jacobian(system, work, alpha, y, method_work.blocks, f_out,
                                       amat)
        stats[JAC_EVALS] += 1
        state[JAC_VALID] = 1.0
        state[JAC_AGE] = 0.0
    else:
        problem.rhs(system, work, alpha, y, f_out)
        state[JAC_AGE] += 1.0
    stats[RHS_EVALS] += 1
    if fresh or state[LU_GAMMA_H] != gamma_h:
        if not factor_iteration_matrix(method_work, gamma_h, stats):
            drop_jacobian(method_work)
            return False
    return True


class RosenbrockWWork(MethodWork):
    """Scratch of a Rosenbrock-W method (its type selects :func:`rosenbrock_w_step`; the
    method's table is in ``coefficients``)."""

    __slots__ = ()


@njit(cache=True)
def rosenbrock_w_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats):
    """One step of the Rosenbrock-W method whose table is method_work.coefficients.

    method_work.stages rows: 0..s-1 the u_i, s the stage state, s + 1 the stage RHS.
    Returns the scaled error norm (0.0 for a method without an embedded estimate).
    """
    tab = method_work.coefficients
    s = int(tab[0])
    gamma = tab[1]
    max_age = tab[2]
    a0 = 3
    c0 = a0 + s * s
    m0 = c0 + s * s
    e0 = m0 + s
    n = y.shape[0]
    u = method_work.stages
    stage = u[s]
    rhs = u[s + 1]
    if not factor_w(system, work, method_work, alpha, y, gamma * h, max_age, rhs, stats):
        y_out[:] = np.nan
        return np.inf
    for i in range(s):
        if i > 0:
            for q in range(n):
                acc = y[q]
                for j in range(i):
                    acc += tab[a0 + i * s + j] * u[j, q]
                stage[q] = acc
            problem.rhs(system, work, alpha, stage, rhs)
            stats[RHS_EVALS] += 1
        for q in range(n):
            acc = h * rhs[q]
            for j in range(i):
                acc += tab[c0 + i * s + j] * u[j, q]
            u[i, q] = gamma * acc
        solve_iteration_matrix(method_work, u[i])
    has_error = False
    for i in range(s):
        if tab[e0 + i] != 0.0:
            has_error = True
    for q in range(n):
        acc = y[q]
        err = 0.0
        for i in range(s):
            acc += tab[m0 + i] * u[i, q]
            err += tab[e0 + i] * u[i, q]
        y_out[q] = acc
        stage[q] = err
    if not has_error:
        return 0.0
    return scaled_error_norm(stage, y, y_out, tols)


class RosenbrockW(NativeMethod):
    """A Rosenbrock-W method given by its table in :data:`TABLES`."""

    step = staticmethod(rosenbrock_w_step)
    work_class = RosenbrockWWork
    needs_jacobian = True

    def __init__(self, info: MethodInfo):
        self.info = info
        self.table = TABLES[info.name]
        self.n_stages = int(self.table[0]) + 2

    #: W block-diagonal, one block per filament, from rows of three filaments: a W-method
    #: keeps its order for any A, and leaving the coupling between filaments out of W made
    #: ros34pw2 1.75x, 2.6x and 3.7x faster at n = 4, 8 and 16 for 1-3 % more steps
    #: (reports/rows/restart.md). Pairs keep the dense W of the committed work-precision
    #: study (the block W was 1.3x faster there too, with 3 % more steps).
    min_blocks = 3

    def make_workspace(self, n_unknowns: int, blocks: np.ndarray | None = None) -> MethodWork:
        work = super().make_workspace(n_unknowns, blocks)
        work.jacobian_state[JAC_MAX_AGE] = self.table[2]
        return work._replace(coefficients=self.table.copy())


SEMI_IMPLICIT = RosenbrockW(MethodInfo(
    name="semi-implicit", order=1, treatment="linearly implicit", adaptive=False,
    summary="linearly implicit Euler: exact elastic Jacobian, mobility frozen; 1 LU/step",
    default_dt=2e-4,
))
ROS2 = RosenbrockW(MethodInfo(
    name="ros2", order=2, treatment="linearly implicit", adaptive=True,
    summary="2-stage Rosenbrock-W (Verwer 1999), embedded order 1; 1 LU + 2 RHS per step",
    default_dt=1e-4, default_rtol=1e-5, error_order=1,
))
ROS34PW2 = RosenbrockW(MethodInfo(
    name="ros34pw2", order=3, treatment="linearly implicit", adaptive=True,
    summary="4-stage Rosenbrock-W of order 3 (Rang & Angermann 2005), embedded order 2; "
            "1 LU + 4 RHS per step",
    default_dt=1e-4, default_rtol=3e-6, error_order=2,
))
