"""The step contract shared by every native integrator, and the method metadata.

A native method is a numba function with one signature (the contract):

    err = step(system, work, method_work, alpha, t, y, h, tols, y_out, stats)

    system : a registered problem  (parameters, read only; :mod:`stokesfil.problem`)
    work   : its RHS scratch       (``stokesfil.problem.make_work(system)``)
    method_work : MethodWork       (``method.make_workspace(n)``)
    alpha  : float64 (F,)          switch state, constant over the step (the RHS is smooth)
    t, h   : float                 step start and size
    y      : float64 (n,)          state at t (not modified)
    tols   : float64 (2,)          (rtol, atol); ignored by fixed-step methods
    y_out  : float64 (n,)          state at t + h (written)
    stats  : int64 (N_STATS,)      work counters, incremented in place
    err    : float                 scaled error norm of the step (<= 1 accept) for adaptive
                                   methods, 0.0 for fixed-step ones

The step never looks at the switch: the driver (:mod:`stokesfil.integrators.driver`) owns
events, step-size control, sampling and divergence checks, as scipy's ``solve_ivp`` owns
events on top of ``OdeSolver.step``.

Multistep methods (BDF) fit the same contract with three additions, all no-ops for the
one-step methods (:mod:`stokesfil.integrators.native`):

- ``step`` is a pure function of the *committed* history in ``method_work`` (it may change
  the kept A and its LU, never the history), so that the driver's trial steps from y_prev
  for event location reproduce the crossing step;
- ``after_accept(method_work, tols, factor) -> factor``: called after an accepted step
  that crossed no switch; the method commits the step to its history and may replace the
  controller's factor for the next step (BDF chooses its order and step here);
  ``after_reject(method_work, state_ok, factor) -> factor`` likewise after a rejected step;
- :func:`restart_history`: the driver drops the history after a switch event (the RHS is
  discontinuous there), so the next step restarts from the event state (BDF at order 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below
from .linalg import PIVOT_DTYPE, lu_factor, lu_solve

# indices into the stats array
STEPS, REJECTED, RHS_EVALS, JAC_EVALS, LU_DECOMPS, EVENT_STEPS, SAMPLE_RHS_EVALS = range(7)
N_STATS = 7
#: sample_rhs_evals: RHS evaluations of the driver's cubic Hermite sampling (the end
#: derivatives of a step with a sample inside it; not in rhs_evals, the method's own work)
STAT_NAMES = ("steps", "rejected_steps", "rhs_evals", "jacobian_evals", "lu_decompositions",
              "event_location_steps", "sample_rhs_evals")


@dataclass(frozen=True)
class MethodInfo:
    """What a user needs to choose a method (printed by ``stokesfil integrators``)."""

    name: str
    order: int
    treatment: str  # "explicit", "linearly implicit", "implicit"
    adaptive: bool
    summary: str
    default_dt: float | None = None  # fixed-step default (or initial step)
    default_rtol: float | None = None
    kind: str = "native"  # "native" (compiled step), "peer" (external library) or
    # "plugin" (a user's method registered from outside the package, :mod:`.plugins`)
    stability_radius: float | None = None  # real-axis stability interval, explicit methods
    requires: str | None = None  # optional extra that provides it
    error_order: int | None = None  # order of the embedded estimate (step-size control)
    constant_step: bool = True  # False: no constant-step mode (a multistep method's step
    # and order are chosen together)


class MethodWork(NamedTuple):
    """Scratch of a native method: the fields every method has. Each kind of step
    subclasses it (``EulerWork``, ``BDFWork``, ...), and the class is the method's identity
    in compiled code: the driver's loop is compiled for the class it is given and contains
    that one step (:mod:`.native`), so a run compiles only its own method, and the loop is
    cached on disk per method (numba would give a step function passed as an argument a new
    cache entry in every process).

    stages : (n_stages, n) stage vectors; jac : (n, n) or (0, 0); piv : (n,) or (0,) of
        :data:`.linalg.PIVOT_DTYPE` (LAPACK's integer)
    coefficients : (k,) the method's table, for methods written as data (else empty)
    amat : (n, n) or (0, 0) the Jacobian approximation A kept between steps
    jacobian_state : (5,) what is kept between steps, indexed by JAC_VALID (A is current,
        0/1), JAC_AGE (steps since A was formed), LU_GAMMA_H (gamma h of the LU in jac),
        JAC_FROZEN (1: reuse the kept A whatever its age, as event location does) and
        JAC_MAX_AGE (how many further steps the method may reuse A; 0: a fresh A per step)
    history : (N_HISTORY,) the scalars a multistep method keeps between steps (HIST_*
        fields), or (0,) for a one-step method
    blocks : (B + 1,) int64 offsets of the diagonal blocks of the iteration matrix W = I -
        gamma h A that are factored: [0, n] is one dense LU; several blocks (one per
        filament) leave the coupling between them out of W, which only a method that
        iterates to convergence may do (BDF's Newton iteration: block-Jacobi)
    """

    stages: np.ndarray
    jac: np.ndarray
    piv: np.ndarray
    coefficients: np.ndarray
    amat: np.ndarray
    jacobian_state: np.ndarray
    history: np.ndarray
    blocks: np.ndarray


#: fields of MethodWork.jacobian_state
JAC_VALID, JAC_AGE, LU_GAMMA_H, JAC_FROZEN, JAC_MAX_AGE = 0, 1, 2, 3, 4
N_JACOBIAN_STATE = 5

#: fields of MethodWork.history (multistep methods): the history is valid (0: restart at
#: order 1), its order, the step h its differences are at, equal steps taken at that h, and
#: what the last step left for the accept / reject hooks (step-size safety from the Newton
#: iterations, scaled error, Newton failed, its h, whether it rescaled the history) and the
#: Newton convergence rate carried from step to step
(HIST_VALID, HIST_ORDER, HIST_H, HIST_N_EQUAL, HIST_SAFETY, HIST_ERR, HIST_NEWTON_FAILED,
 HIST_STEP_H, HIST_RESCALED, HIST_RATE) = range(10)
N_HISTORY = 10


def make_method_work(n_unknowns: int, n_stages: int, needs_jacobian: bool,
                     blocks: np.ndarray | None = None,
                     work_class: type[MethodWork] = MethodWork) -> MethodWork:
    """Scratch (of class work_class) for a method on n_unknowns; blocks: offsets of W's
    diagonal blocks (None: one dense block)."""
    n = int(n_unknowns)
    m = n if needs_jacobian else 0
    return work_class(
        stages=np.zeros((n_stages, n)), jac=np.zeros((m, m)), piv=np.zeros(m, dtype=PIVOT_DTYPE),
        coefficients=np.zeros(0), amat=np.zeros((m, m)), jacobian_state=np.zeros(N_JACOBIAN_STATE),
        history=np.zeros(0), blocks=checked_blocks(blocks, m),
    )


def checked_blocks(blocks: np.ndarray | None, n: int) -> np.ndarray:
    """Offsets (B + 1,) int64 of diagonal blocks covering 0..n ([0, n] for None)."""
    if blocks is None:
        return np.array([0, n], dtype=np.int64)
    out = np.asarray(blocks, dtype=np.int64)
    if out.ndim != 1 or out.size < 2 or out[0] != 0 or out[-1] != n or np.any(np.diff(out) <= 0):
        raise ValueError(f"blocks must be increasing offsets from 0 to {n}, got {blocks!r}")
    return out


@njit(cache=True)
def drop_jacobian(method_work):
    """Forget the kept A and its LU (after a switch, or when a step with it failed)."""
    method_work.jacobian_state[JAC_VALID] = 0.0
    method_work.jacobian_state[LU_GAMMA_H] = 0.0
    method_work.jacobian_state[JAC_FROZEN] = 0.0


@njit(cache=True)
def restart_history(method_work):
    """Forget a multistep method's history (after a switch event: the RHS is discontinuous
    there), so that its next step starts again at order 1; a no-op for one-step methods."""
    if method_work.history.shape[0] > HIST_VALID:
        method_work.history[HIST_VALID] = 0.0


@njit(cache=True)
def freeze_jacobian(method_work, frozen):
    """While frozen, steps reuse the kept A (if valid) whatever its age; the LU of W is still
    redone whenever gamma h changes. Event location freezes A so that every trial step from
    the same state uses the same A, which keeps g(tau) one smooth function of tau."""
    if method_work.jacobian_state.shape[0] > JAC_FROZEN:
        method_work.jacobian_state[JAC_FROZEN] = 1.0 if frozen else 0.0


@njit(cache=True, inline="always")
def _packed_block(jac, first, stop, offset):
    """The (m, m) C-contiguous view, m = stop - first, at element offset of jac's memory:
    block LUs are stored one after another, so each is dense for LAPACK (a block factored in
    place inside the n x n matrix, leading dimension n, cost 1.5 us more per 40 x 40 LU)."""
    m = stop - first
    return jac.reshape(-1)[offset:offset + m * m].reshape((m, m))


@njit(cache=True, inline="always")
def _factor_block(w, amat, first, gamma_h, piv):
    """w (m, m) <- I - gamma_h A[first:first+m, first:first+m], factored with pivots piv."""
    m = w.shape[0]
    for i in range(m):
        row = w[i]
        src = amat[first + i]
        for j in range(m):
            row[j] = -gamma_h * src[first + j]
        row[i] += 1.0
    return lu_factor(w, piv)


@njit(cache=True)
def factor_iteration_matrix(method_work, gamma_h, stats):
    """Form W = I - gamma_h A (A = method_work.amat) and factor it, block by block of
    method_work.blocks (only the diagonal blocks of A are read; each block's LU is stored
    densely, one after another, in method_work.jac); counts one LU and records gamma_h in
    LU_GAMMA_H. Returns False (LU_GAMMA_H = 0) when W is singular or not finite. The matrix
    of the Rosenbrock-W stages and of BDF's Newton iteration alike."""
    jac = method_work.jac
    blocks = method_work.blocks
    stats[LU_DECOMPS] += 1
    method_work.jacobian_state[LU_GAMMA_H] = gamma_h
    if blocks.shape[0] == 2:
        # one block is W itself: its arrays as they are (through the packed views and the
        # pivot slice it cost 1.3 us more per 40 x 40 LU)
        ok = _factor_block(jac, method_work.amat, 0, gamma_h, method_work.piv)
    else:
        ok = True
        offset = 0
        for b in range(blocks.shape[0] - 1):
            first = blocks[b]
            stop = blocks[b + 1]
            if not _factor_block(_packed_block(jac, first, stop, offset), method_work.amat,
                                 first, gamma_h, method_work.piv[first:stop]):
                ok = False
                break
            offset += (stop - first) * (stop - first)
    if not ok:
        method_work.jacobian_state[LU_GAMMA_H] = 0.0
    return ok


@njit(cache=True)
def solve_iteration_matrix(method_work, b):
    """b <- W^-1 b in place, with the (block) LU of :func:`factor_iteration_matrix`."""
    blocks = method_work.blocks
    if blocks.shape[0] == 2:
        lu_solve(method_work.jac, method_work.piv, b)
        return
    offset = 0
    for k in range(blocks.shape[0] - 1):
        first = blocks[k]
        stop = blocks[k + 1]
        lu_solve(_packed_block(method_work.jac, first, stop, offset),
                 method_work.piv[first:stop], b[first:stop])
        offset += (stop - first) * (stop - first)


@njit(cache=True)
def keeps_lu(method_work):
    """True for a method that may reuse A, and so its LU while h is unchanged."""
    state = method_work.jacobian_state
    return state.shape[0] > JAC_MAX_AGE and state[JAC_MAX_AGE] > 0.0


@njit(cache=True)
def jacobian_was_reused(method_work):
    """True when the last step used an A formed at an earlier step."""
    return method_work.jacobian_state[JAC_AGE] > 0.0


class NativeMethod:
    """A compiled one-step method: ``info``, ``step`` (the contract) and its scratch size.

    Registering one: a module with the step, its ``MethodWork`` subclass and this class,
    the pair (work class, step) in :data:`stokesfil.integrators.native.STEPS`, and its
    entry in :mod:`stokesfil.integrators.registry`.
    """

    info: MethodInfo
    step: Any  # numba dispatcher
    work_class: type[MethodWork]  # its scratch type, which selects its step in compiled code
    n_stages: int = 1
    needs_jacobian: bool = False
    #: factors W block by block when the problem names at least this many blocks (one per
    #: filament; None: always the dense W)
    min_blocks: int | None = None

    def factors_by_blocks(self, n_blocks: int) -> bool:
        """Whether W is factored block by block on a problem of n_blocks blocks."""
        return self.min_blocks is not None and n_blocks >= self.min_blocks

    def make_workspace(self, n_unknowns: int, blocks: np.ndarray | None = None) -> MethodWork:
        """Scratch for n_unknowns; blocks: the problem's Jacobian blocks
        (:func:`stokesfil.problem.jacobian_blocks`), used if :meth:`factors_by_blocks`."""
        use = blocks is not None and self.factors_by_blocks(len(blocks) - 1)
        return make_method_work(n_unknowns, self.n_stages, self.needs_jacobian,
                                blocks if use else None, self.work_class)


@njit(cache=True)
def scaled_error_norm(err, y0, y1, tols):
    """RMS of err_i / (atol + rtol max(|y0_i|, |y1_i|)), the usual ODE error norm."""
    rtol = tols[0]
    atol = tols[1]
    acc = 0.0
    for i in range(err.shape[0]):
        sc = atol + rtol * max(abs(y0[i]), abs(y1[i]))
        acc += (err[i] / sc) ** 2
    return np.sqrt(acc / err.shape[0])
