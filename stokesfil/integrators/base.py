"""The step contract shared by every native integrator, and the method metadata.

A native method is a numba function with one signature (the contract):

    err = step(system, work, mwork, alpha, t, y, h, tols, y_out, stats)

    system : PlanarSystem          (scene parameters, read only)
    work   : SystemWork            (RHS scratch)
    mwork  : MethodWork scratch, from ``method.make_workspace(system)``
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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit

# indices into the stats array
STEPS, REJECTED, RHS_EVALS, JAC_EVALS, LU_DECOMPS, EVENT_STEPS = range(6)
N_STATS = 6
STAT_NAMES = ("steps", "rejected_steps", "rhs_evals", "jacobian_evals", "lu_decompositions",
              "event_location_steps")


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
    kind: str = "native"  # "native" (compiled step) or "peer" (external library)
    stability_radius: float | None = None  # real-axis stability interval, explicit methods
    requires: str | None = None  # optional extra that provides it
    error_order: int | None = None  # order of the embedded estimate (step-size control)


class MethodWork(NamedTuple):
    """Scratch of a native method. One type for every method, so that the compiled driver
    can dispatch on a method id and be cached on disk (numba gives a function passed as an
    argument a new cache entry in every process).

    stages : (n_stages, n) stage vectors; jac : (n, n) or (0, 0); piv : (n,) or (0,) int64
    coefficients : (k,) the method's table, for methods written as data (else empty)
    amat : (n, n) or (0, 0) the Jacobian approximation A kept between steps
    memo : (3,) state kept between steps: [A valid (0/1), steps since A, h of the LU in jac]
    """

    stages: np.ndarray
    jac: np.ndarray
    piv: np.ndarray
    coefficients: np.ndarray
    amat: np.ndarray
    memo: np.ndarray


def make_method_work(system, n_stages: int, needs_jacobian: bool) -> MethodWork:
    n = 2 * system.n_filaments * system.n_nodes
    m = n if needs_jacobian else 0
    return MethodWork(
        stages=np.zeros((n_stages, n)), jac=np.zeros((m, m)), piv=np.zeros(m, dtype=np.int64),
        coefficients=np.zeros(0), amat=np.zeros((m, m)), memo=np.zeros(3),
    )


class NativeMethod:
    """A compiled one-step method: ``info``, ``step`` (the contract) and its scratch size.

    Registering one: a module with the step and this class, plus one line in
    :mod:`stokesfil.integrators.native` (the compiled dispatch).
    """

    info: MethodInfo
    step: Any  # numba dispatcher
    n_stages: int = 1
    needs_jacobian: bool = False

    def make_workspace(self, system) -> MethodWork:
        return make_method_work(system, self.n_stages, self.needs_jacobian)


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
