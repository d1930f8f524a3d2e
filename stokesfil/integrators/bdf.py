"""Variable-order BDF (orders 1-5) with the NDF coefficients: a compiled port of scipy's
``solve_ivp(method="BDF")`` (``scipy/integrate/_ivp/bdf.py``; Shampine & Reichelt, "The
MATLAB ODE suite", SIAM J. Sci. Comput. 18 (1997) 1-22).

The method keeps the backward differences D[0..order+2] (n,) of the solution at a constant
step h (quasi-constant step size: a new h rescales D, :func:`rescale_differences`), solves
the corrector

    (I - c A) dy = c F(y) - psi - d,   c = h / alpha_k,   psi = sum_j gamma_j D_j / alpha_k

by a simplified Newton iteration with the kept matrix A (the problem's Jacobian M J_f, the
same one the peers use) and its LU, re-forms A only when Newton converges too slowly and the
LU only when c changes (a new h or order), and estimates the local error from the last
Newton correction d: err = error_const_k |d|.

How it sits on the one-step contract (:mod:`.base`): ``bdf_step`` is a pure function of the
*committed* history (MethodWork.history and the first rows of ``stages``), the start state y
and h: it rescales a copy of D to h, so the driver's trial steps from y_prev for event
location reproduce the crossing step. The driver then calls :func:`bdf_after_accept` for an
accepted step without a switch event (it commits the new differences and chooses the next
order and step factor as scipy does) and :func:`bdf_after_reject` for a rejected one (its
own factor); after a switch event the history is dropped
(:func:`.base.restart_history`) and the next step restarts at order 1 from the event
state, since the RHS is discontinuous there.

During event location (A frozen, :func:`.base.freeze_jacobian`) a trial step of size tau
from y_prev is the continuous extension of the crossing step (its interpolating polynomial,
:func:`dense_output`, as scipy's dense output): one polynomial in tau, so the switch is
located to round-off of it, and no RHS, LU or solve per trial. (Without a crossing step to
extend, a trial runs a fixed number of Newton iterations with the frozen A, again one
smooth map of tau.)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from .base import (
    HIST_ERR,
    HIST_H,
    HIST_N_EQUAL,
    HIST_NEWTON_FAILED,
    HIST_ORDER,
    HIST_RATE,
    HIST_RESCALED,
    HIST_SAFETY,
    HIST_STEP_H,
    HIST_VALID,
    JAC_AGE,
    JAC_EVALS,
    JAC_FROZEN,
    JAC_MAX_AGE,
    JAC_VALID,
    LU_GAMMA_H,
    N_HISTORY,
    RHS_EVALS,
    MethodInfo,
    MethodWork,
    NativeMethod,
    factor_iteration_matrix,
    solve_iteration_matrix,
)

MAX_ORDER = 5
NEWTON_MAXITER = 4
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
#: step factor after a step whose Newton iteration failed with a fresh A (scipy's)
NEWTON_FAIL_FACTOR = 0.5
#: Newton iterations of a frozen-A trial step with no crossing step to extend (event
#: trials are otherwise the crossing step's dense output): a fixed count, so that the trial
#: state is one smooth function of the trial step (a convergence test would make it jump
#: where the count changes)
EVENT_NEWTON_ITERATIONS = 3
#: steps after forming A during which the remembered rate may stand in for a measured one
#: (CVODE re-forms its Jacobian every 20 steps for the same reason)
RATE_MEMORY_MAX_AGE = 20
#: Newton contraction rate assumed after a new A, until one is measured (ODEPACK's 0.7;
#: times 1.5 it is > 1, so the first step with a new A waits for a measured rate)
RATE_AFTER_JACOBIAN = 0.7

#: Newton tolerance as a fraction of the local error test (:func:`newton_tolerance`; 0:
#: scipy's rule)
NEWTON_FRACTION = 0.01

#: the Newton iteration matrix: "block" factors one block per filament (block-Jacobi: the
#: hydrodynamic coupling between filaments is left to the iteration, which converges to the
#: same corrector; LUs and solves of F blocks of 2N instead of one of 2FN), "dense" the whole
#: I - c A. One filament: the same.
JACOBIAN_KINDS = ("block", "dense")

#: rows of MethodWork.stages: committed differences, their rescaled copy, then vectors
N_DIFF = MAX_ORDER + 3
ROW_DIFF, ROW_SCRATCH = 0, N_DIFF
ROW_PREDICT, ROW_PSI, ROW_CORR, ROW_F, ROW_DY, ROW_SCALE = range(2 * N_DIFF, 2 * N_DIFF + 6)
N_ROWS = 2 * N_DIFF + 6


def bdf_table(max_order: int = MAX_ORDER, newton_fraction: float = 0.0) -> np.ndarray:
    """[max_order, newton_fraction, gamma (6), alpha (6), error_const (6)] of the NDF
    formulas (scipy's kappa; kappa = 0 gives plain BDF). newton_fraction: see
    :func:`newton_tolerance`."""
    kappa = np.array([0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0])
    gamma = np.hstack((0.0, np.cumsum(1.0 / np.arange(1, MAX_ORDER + 1))))
    alpha = (1.0 - kappa) * gamma
    error_const = kappa * gamma + 1.0 / np.arange(1, MAX_ORDER + 2)
    return np.concatenate([[float(max_order), float(newton_fraction)], gamma, alpha,
                           error_const])


_G0, _A0, _E0 = 2, 2 + MAX_ORDER + 1, 2 + 2 * (MAX_ORDER + 1)


@njit(cache=True)
def newton_tolerance(rtol, newton_fraction, error_const):
    """Bound on the Newton iteration's remaining error, in the scaled units of the
    correction d (atol + rtol |y| = 1).

    newton_fraction = 0: scipy's max(10 eps / rtol, min(0.03, sqrt(rtol))), i.e. 0.5 % of
    the tolerance at rtol = 3e-5. newton_fraction > 0: that fraction of the local error
    test, as CVODE (0.1) and ODEPACK (0.5 / (order + 2)) bound it: the error estimate
    error_const |d| is then off by at most that fraction.
    """
    floor = 10.0 * np.finfo(np.float64).eps / rtol
    if newton_fraction > 0.0:
        return max(floor, newton_fraction / error_const)
    return max(floor, min(0.03, np.sqrt(rtol)))


@njit(cache=True)
def rescale_differences(diff, order, factor):
    """Rows 0..order of diff (rows >= order+1, n) rescaled from step h to factor h in place
    (scipy's change_D: D <- (R(factor) U)^T D with U = R(1))."""
    k = order + 1
    r = np.empty((k, k))
    u = np.empty((k, k))
    for j in range(k):
        r[0, j] = 1.0
        u[0, j] = 1.0
    for i in range(1, k):
        r[i, 0] = 0.0
        u[i, 0] = 0.0
        for j in range(1, k):
            r[i, j] = r[i - 1, j] * (i - 1.0 - factor * j) / i
            u[i, j] = u[i - 1, j] * (i - 1.0 - j) / i
    ru = r @ u
    n = diff.shape[1]
    tmp = np.zeros((k, n))
    for i in range(k):
        for m in range(k):
            c = ru[m, i]
            if c != 0.0:
                for q in range(n):
                    tmp[i, q] += c * diff[m, q]
    for i in range(k):
        for q in range(n):
            diff[i, q] = tmp[i, q]


@njit(cache=True)
def _rms_scaled(x, scale, coeff):
    acc = 0.0
    for i in range(x.shape[0]):
        acc += (coeff * x[i] / scale[i]) ** 2
    return np.sqrt(acc / x.shape[0])


# inlined (one compiled caller): a compiled level fewer, and numba emits every level with
# all its callees' code again (reports/compile_time.md)
@njit(cache=True, inline="always")
def _newton(system, work, method_work, alpha, c, y_new, stats, tol, maxiter, rate_memory):
    """Simplified Newton for the corrector from y_new = the prediction (in place); the
    correction d goes to stages[ROW_CORR]. Returns (converged, iterations, last rate).

    Converged when the remaining error estimated from the contraction rate, rate / (1 -
    rate) |dy|, is below tol (scaled units); tol < 0: exactly maxiter iterations, converged
    unless the last one grew. The rate is measured from the second
    iteration on; rate_memory > 0 is the rate of earlier steps, which (times 1.5, as
    ODEPACK does) lets the first iteration converge when its correction is small already
    (rate_memory <= 0: wait for a measured rate, as scipy does).
    """
    st = method_work.stages
    psi = st[ROW_PSI]
    d = st[ROW_CORR]
    f = st[ROW_F]
    dy = st[ROW_DY]
    scale = st[ROW_SCALE]
    n = y_new.shape[0]
    for q in range(n):
        d[q] = 0.0
    dy_norm_old = -1.0
    rate = -1.0
    for k in range(maxiter):
        problem.rhs(system, work, alpha, y_new, f)
        stats[RHS_EVALS] += 1
        finite = True
        for q in range(n):
            dy[q] = c * f[q] - psi[q] - d[q]
            if not np.isfinite(dy[q]):
                finite = False
        if not finite:
            return False, k + 1, rate
        solve_iteration_matrix(method_work, dy)
        dy_norm = _rms_scaled(dy, scale, 1.0)
        if dy_norm_old > 0.0:
            rate = dy_norm / dy_norm_old
            if tol > 0.0 and (rate >= 1.0
                              or rate ** (maxiter - k) / (1.0 - rate) * dy_norm > tol):
                return False, k + 1, rate
        for q in range(n):
            y_new[q] += dy[q]
            d[q] += dy[q]
        if tol < 0.0:  # a fixed number of iterations
            if k == maxiter - 1:
                return rate < 1.0, k + 1, rate
            dy_norm_old = dy_norm
            continue
        if dy_norm == 0.0:
            return True, k + 1, rate
        if rate > 0.0:
            if rate / (1.0 - rate) * dy_norm < tol:
                return True, k + 1, rate
        elif rate_memory > 0.0:
            r = 1.5 * rate_memory
            if r < 1.0 and r / (1.0 - r) * dy_norm < tol:
                return True, k + 1, rate
        dy_norm_old = dy_norm
    return False, maxiter, rate


@njit(cache=True)
def _form_jacobian(system, work, method_work, alpha, y, f_out, stats):
    # only the blocks the iteration matrix is factored in (one: the whole A)
    problem.rhs_and_block_jacobian(system, work, alpha, y, method_work.blocks, f_out,
                                   method_work.amat)
    stats[JAC_EVALS] += 1
    stats[RHS_EVALS] += 1
    state = method_work.jacobian_state
    state[JAC_VALID] = 1.0
    state[JAC_AGE] = 0.0
    state[LU_GAMMA_H] = 0.0  # the LU is of the old A
    method_work.history[HIST_RATE] = RATE_AFTER_JACOBIAN


@njit(cache=True)
def dense_output(method_work, tau, y_out):
    """The interpolating polynomial of the last step (from t_prev, size h, order k) at
    t_prev + tau: y(tau) = D_0 + sum_j D_j prod_{m<j} (tau/h - 1 + m) / (m + 1), with D the
    step's updated differences (scipy's BdfDenseOutput); y(h) is the step's result and
    y(0) its start. Reads what the last step left in stages (its rescaled differences and
    correction), so it is valid until the next step."""
    hist = method_work.history
    st = method_work.stages
    order = int(hist[HIST_ORDER])
    ratio = tau / hist[HIST_STEP_H]
    # the updated differences are D_j = d + sum_{i >= j} S_i (S: the rescaled ones), so
    # y = sum_i c_i S_i + c_order d with c_i = sum_{j <= i} w_j: row by row, nothing
    # allocated (the driver samples with this at every multiple of sample_dt)
    n = y_out.shape[0]
    weight = 1.0
    cumulative = 1.0
    first = st[ROW_SCRATCH]
    for q in range(n):
        y_out[q] = first[q]
    for i in range(1, order + 1):
        weight *= (ratio - 1.0 + (i - 1)) / i
        cumulative += weight
        row = st[ROW_SCRATCH + i]
        for q in range(n):
            y_out[q] += cumulative * row[q]
    d = st[ROW_CORR]
    for q in range(n):
        y_out[q] += cumulative * d[q]


class BDFWork(MethodWork):
    """Scratch of BDF/NDF (its type selects :func:`bdf_step` and the BDF hooks)."""

    __slots__ = ()


@njit(cache=True)
def bdf_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats):
    """One BDF step of size h from y (the contract of :mod:`.base`); returns the scaled error
    norm, or inf when Newton failed (then y_out = y)."""
    hist = method_work.history
    tab = method_work.coefficients
    st = method_work.stages
    state = method_work.jacobian_state
    n = y.shape[0]
    rtol = tols[0]
    atol = tols[1]
    fresh_jac = False
    if (state[JAC_FROZEN] != 0.0 and hist[HIST_VALID] != 0.0 and hist[HIST_STEP_H] > 0.0
            and hist[HIST_NEWTON_FAILED] == 0.0):
        # event location: the continuous extension of the crossing step (the last step,
        # from this y), no Newton iteration
        dense_output(method_work, h, y_out)
        return 0.0
    if hist[HIST_VALID] == 0.0:
        # (re)start at order 1 from y: D_0 = y, D_1 = h F(y)
        f = st[ROW_F]
        if state[JAC_VALID] == 0.0:
            _form_jacobian(system, work, method_work, alpha, y, f, stats)
            fresh_jac = True
        else:
            problem.rhs(system, work, alpha, y, f)
            stats[RHS_EVALS] += 1
        for i in range(N_DIFF):
            for q in range(n):
                st[ROW_DIFF + i, q] = 0.0
        for q in range(n):
            st[ROW_DIFF, q] = y[q]
            st[ROW_DIFF + 1, q] = h * f[q]
        hist[HIST_VALID] = 1.0
        hist[HIST_ORDER] = 1.0
        hist[HIST_H] = h
        hist[HIST_N_EQUAL] = 0.0
    elif state[JAC_VALID] == 0.0:
        _form_jacobian(system, work, method_work, alpha, y, st[ROW_F], stats)
        fresh_jac = True
    order = int(hist[HIST_ORDER])
    for i in range(N_DIFF):
        for q in range(n):
            st[ROW_SCRATCH + i, q] = st[ROW_DIFF + i, q]
    scratch = st[ROW_SCRATCH:ROW_SCRATCH + N_DIFF]
    factor = h / hist[HIST_H]
    hist[HIST_RESCALED] = 0.0
    if factor != 1.0:
        rescale_differences(scratch, order, factor)
        hist[HIST_RESCALED] = 1.0
    predict = st[ROW_PREDICT]
    psi = st[ROW_PSI]
    scale = st[ROW_SCALE]
    alpha_k = tab[_A0 + order]
    for q in range(n):
        acc = 0.0
        for i in range(order + 1):
            acc += scratch[i, q]
        predict[q] = acc
        y_out[q] = acc
        scale[q] = atol + rtol * abs(acc)
        p = 0.0
        for i in range(1, order + 1):
            p += scratch[i, q] * tab[_G0 + i]
        psi[q] = p / alpha_k
    c = h / alpha_k
    frozen = state[JAC_FROZEN] != 0.0
    if frozen:  # event location: a fixed number of iterations, no convergence test
        tol = -1.0
        maxiter = EVENT_NEWTON_ITERATIONS
        rate_memory = 0.0
    else:
        tol = newton_tolerance(rtol, tab[1], tab[_E0 + order])
        maxiter = NEWTON_MAXITER
        # the rate of earlier steps stands in for a measured one only while A is recent:
        # an A never re-checked could go stale unseen (one iteration cannot diverge), and
        # the error test would then shrink h to the explicit stability limit
        rate_memory = hist[HIST_RATE] if state[JAC_AGE] < RATE_MEMORY_MAX_AGE else 0.0
    converged = False
    n_iter = 0
    while True:
        if state[LU_GAMMA_H] != c and not factor_iteration_matrix(method_work, c, stats):
            break
        converged, n_iter, rate = _newton(system, work, method_work, alpha, c, y_out, stats,
                                          tol, maxiter, rate_memory)
        if rate > 0.0 and not frozen:
            hist[HIST_RATE] = max(0.2 * hist[HIST_RATE], rate)
        if converged or fresh_jac:
            break
        # slow convergence with a kept A: form it at the prediction and try again
        _form_jacobian(system, work, method_work, alpha, predict, st[ROW_F], stats)
        fresh_jac = True
        rate_memory = 0.0
        for q in range(n):
            y_out[q] = predict[q]
    if not converged:
        hist[HIST_NEWTON_FAILED] = 1.0
        for q in range(n):
            y_out[q] = y[q]
        return np.inf
    hist[HIST_NEWTON_FAILED] = 0.0
    hist[HIST_SAFETY] = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER
                                                          + min(n_iter, NEWTON_MAXITER))
    hist[HIST_STEP_H] = h
    for q in range(n):
        scale[q] = atol + rtol * abs(y_out[q])
    err = _rms_scaled(st[ROW_CORR], scale, tab[_E0 + order])
    hist[HIST_ERR] = err
    if not fresh_jac:
        state[JAC_AGE] += 1.0
    return err


@njit(cache=True)
def _factor(err, order):
    if err == 0.0:
        return np.inf
    return err ** (-1.0 / (order + 1.0))


@njit(cache=True)
def bdf_after_accept(method_work, tols, factor=1.0):
    """Commit the accepted step's differences; returns the factor of the next step (1: keep
    h, as scipy does until order + 1 equal steps have been taken) and sets the order (the
    controller's factor is not used: BDF chooses its step with its order)."""
    hist = method_work.history
    tab = method_work.coefficients
    st = method_work.stages
    order = int(hist[HIST_ORDER])
    n = st.shape[1]
    d = st[ROW_CORR]
    for q in range(n):
        st[ROW_DIFF + order + 2, q] = d[q] - st[ROW_SCRATCH + order + 1, q]
        st[ROW_DIFF + order + 1, q] = d[q]
    for i in range(order, -1, -1):
        for q in range(n):
            st[ROW_DIFF + i, q] = st[ROW_SCRATCH + i, q] + st[ROW_DIFF + i + 1, q]
    hist[HIST_H] = hist[HIST_STEP_H]
    if hist[HIST_RESCALED] != 0.0:
        hist[HIST_N_EQUAL] = 1.0
    else:
        hist[HIST_N_EQUAL] += 1.0
    if hist[HIST_N_EQUAL] < order + 1:
        return 1.0
    scale = st[ROW_SCALE]  # atol + rtol |y_new|, from the step
    max_order = int(tab[0])
    err = hist[HIST_ERR]
    f_same = _factor(err, order)
    f_lower = 0.0
    if order > 1:
        f_lower = _factor(_rms_scaled(st[ROW_DIFF + order], scale, tab[_E0 + order - 1]),
                          order - 1)
    f_higher = 0.0
    if order < max_order:
        f_higher = _factor(_rms_scaled(st[ROW_DIFF + order + 2], scale, tab[_E0 + order + 1]),
                           order + 1)
    best = f_same
    new_order = order
    if f_lower > best:
        best = f_lower
        new_order = order - 1
    if f_higher > best:
        best = f_higher
        new_order = order + 1
    hist[HIST_ORDER] = float(new_order)
    hist[HIST_N_EQUAL] = 0.0
    return min(MAX_FACTOR, hist[HIST_SAFETY] * best)


@njit(cache=True)
def bdf_after_reject(method_work, state_ok, default_factor):
    """Factor of the retry after a rejected step: 0.5 after a Newton failure, the error's own
    factor at the current order otherwise (default_factor for an inadmissible state)."""
    hist = method_work.history
    if hist[HIST_NEWTON_FAILED] != 0.0:
        return NEWTON_FAIL_FACTOR
    if not state_ok:
        return default_factor
    order = int(hist[HIST_ORDER])
    return max(MIN_FACTOR, hist[HIST_SAFETY] * _factor(hist[HIST_ERR], order))


class BDF(NativeMethod):
    """Variable-order BDF/NDF (orders 1..max_order), scipy's algorithm compiled."""

    step = staticmethod(bdf_step)
    work_class = BDFWork
    n_stages = N_ROWS
    needs_jacobian = True

    def __init__(self, max_order: int = MAX_ORDER, newton_fraction: float = NEWTON_FRACTION,
                 name: str | None = None, jacobian: str = "block"):
        if not 1 <= int(max_order) <= MAX_ORDER:
            raise ValueError(f"max_order must be in [1, {MAX_ORDER}], got {max_order!r}")
        if jacobian not in JACOBIAN_KINDS:
            raise ValueError(f"jacobian must be one of {', '.join(JACOBIAN_KINDS)}, "
                             f"got {jacobian!r}")
        self.max_order = int(max_order)
        self.newton_fraction = float(newton_fraction)
        self.jacobian = jacobian
        self.min_blocks = 2 if jacobian == "block" else None
        self.info = MethodInfo(
            name=name or ("bdf" if self.max_order == MAX_ORDER else f"bdf{self.max_order}"),
            order=self.max_order, treatment="implicit", adaptive=True,
            summary="variable-order BDF/NDF 1-5 (scipy's algorithm, compiled); A and LU "
                    "kept across steps, ~2-3 RHS per step",
            default_dt=1e-5, default_rtol=1e-6, error_order=1, constant_step=False,
        )

    def make_workspace(self, n_unknowns: int, blocks: np.ndarray | None = None) -> MethodWork:
        work = super().make_workspace(n_unknowns, blocks)
        # A is kept until Newton converges slowly (its age never forces a new one)
        work.jacobian_state[JAC_MAX_AGE] = 1e300
        return work._replace(coefficients=bdf_table(self.max_order, self.newton_fraction),
                             history=np.zeros(N_HISTORY))
