"""The compiled oscillator system (one oscillator or a coupled pair) and its scene.

State vector ``y`` (float64, shape (2 n,), n = 1 or 2 oscillators): oscillator i has its
position x_i at ``y[2 i]`` and its lumped shape s_i at ``y[2 i + 1]``; x_i is measured in the
lab frame (oscillator 2 is centred at d). The discrete mode ``alpha`` (float64, shape (n,),
entries +-1) is the drive direction of each oscillator. For fixed alpha the right-hand side
is (the low-order model of Guo et al. 2018, section 6 of the paper):

    xi(s_i) u_i = -k s_i + alpha_i F,           tau sdot_i = -s_i + alpha_i F,
    xi(s) = max(xi_0 - b s^2, xi_floor),

one oscillator: xdot = u; a pair with far-field coupling v_j(x_i) = xdot_j / r,
r = |x_1 - x_2|, where xdot_i - xdot_j / r = u_i, i.e. the 2x2 linear system

    [[1, -1/r], [-1/r, 1]] (xdot_1, xdot_2) = (u_1, u_2),
    xdot_1 = (u_1 + u_2 / r) / D,  xdot_2 = (u_2 + u_1 / r) / D,  D = 1 - 1/r^2,

solved in closed form at every evaluation. D vanishes at r = 1 (and changes sign inside):
:func:`oscillator_admissible` refuses a pair state with r - 1 < ``min_gap``, so a run that
gets that close stops with an error instead of producing inf or NaN.

Switch (the problem contract, :mod:`stokesfil.problem`): oscillator i flips alpha_i when it
reaches the end of its stroke in its direction of travel, |x_i - c_i| = X_s:

    g_i(y, alpha) = alpha_i (x_i - c_i) - X_s,

negative between switches, zero at the target.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from ..errors import ParameterError, check_range
from ..model.scene import tilt_alpha_from_phase

#: a pair state with r - 1 below this is inadmissible (a run stops there with an error):
#: there D = 1 - 1/r^2 < 0.0199, the coupling amplifies the free velocities about 50-fold
CLOSE_GAP = 0.01
#: |y_i| beyond this means the run blew up (strokes and shapes are O(X_s), O(F))
STATE_BOUND = 1e6


class OscillatorSystem(NamedTuple):
    """Parameters of the low-order model (dimensionless, as in the paper).

    centres : (n,) stroke centres c_i (0 and d); coupled : far-field coupling on (pair only);
    min_gap : smallest admissible r - 1 of a coupled pair (:data:`CLOSE_GAP`)
    """

    n_oscillators: int
    F: float  # drive magnitude
    b: float  # drag-shape coefficient of xi(s) = max(xi0 - b s^2, xi_floor)
    k: float  # shape feedback on the drive, -k s
    tau: float  # shape relaxation time
    x_switch: float  # X_s: half stroke; the switch is at |x - c| = X_s
    xi0: float  # drag at s = 0
    xi_floor: float  # lower bound of the drag
    centres: np.ndarray
    coupled: bool
    min_gap: float


class OscillatorWork(NamedTuple):
    """RHS scratch: free velocities u_i and their slopes du_i/ds_i, shape (n,) each."""

    free_velocity: np.ndarray
    free_slope: np.ndarray


def make_oscillator_work(system: OscillatorSystem) -> OscillatorWork:
    n = system.n_oscillators
    return OscillatorWork(free_velocity=np.zeros(n), free_slope=np.zeros(n))


@njit(cache=True)
def drag(system, s):
    """xi(s) = max(xi0 - b s^2, xi_floor)."""
    xi = system.xi0 - system.b * s * s
    return xi if xi > system.xi_floor else system.xi_floor


@njit(cache=True)
def _free_velocities(system, alpha, y, work):
    """u_i = (-k s_i + alpha_i F) / xi(s_i) and du_i/ds_i into work (both (n,))."""
    for i in range(system.n_oscillators):
        s = y[2 * i + 1]
        xi_raw = system.xi0 - system.b * s * s
        xi = drag(system, s)
        slope_xi = -2.0 * system.b * s if xi_raw > system.xi_floor else 0.0
        u = (-system.k * s + alpha[i] * system.F) / xi
        work.free_velocity[i] = u
        work.free_slope[i] = (-system.k - u * slope_xi) / xi


@njit(cache=True)
def _inverse_separation(system, y):
    """q = 1 / r of a coupled pair (0 when the oscillators do not interact)."""
    if system.n_oscillators == 2 and system.coupled:
        return 1.0 / abs(y[0] - y[2])
    return 0.0


@njit(cache=True)
def oscillator_rhs(system, work, alpha, y, out):
    """out = dy/dt, shapes (2 n,) (module docstring)."""
    _free_velocities(system, alpha, y, work)
    u = work.free_velocity
    for i in range(system.n_oscillators):
        out[2 * i] = u[i]
        out[2 * i + 1] = (-y[2 * i + 1] + alpha[i] * system.F) / system.tau
    q = _inverse_separation(system, y)
    if q != 0.0:
        det = 1.0 - q * q
        out[0] = (u[0] + q * u[1]) / det
        out[2] = (u[1] + q * u[0]) / det


@njit(cache=True)
def oscillator_rhs_and_jacobian(system, work, alpha, y, f_out, jac_out):
    """f_out = dy/dt (2 n,) and jac_out = its exact Jacobian (2 n, 2 n).

    Pair: with q = 1/r, D = 1 - q^2 and w_i = xdot_i,
    d w_1/d s_1 = u_1'/D, d w_1/d s_2 = q u_2'/D, d w_1/d q = (u_2 + 2 q w_1)/D and
    dq/dx_1 = -dq/dx_2 = -sign(x_1 - x_2) q^2 (symmetrically for w_2).
    """
    oscillator_rhs(system, work, alpha, y, f_out)
    n = y.shape[0]
    for i in range(n):
        for j in range(n):
            jac_out[i, j] = 0.0
    du = work.free_slope
    for i in range(system.n_oscillators):
        jac_out[2 * i, 2 * i + 1] = du[i]
        jac_out[2 * i + 1, 2 * i + 1] = -1.0 / system.tau
    q = _inverse_separation(system, y)
    if q != 0.0:
        u = work.free_velocity
        det = 1.0 - q * q
        jac_out[0, 1] = du[0] / det
        jac_out[0, 3] = q * du[1] / det
        jac_out[2, 1] = q * du[0] / det
        jac_out[2, 3] = du[1] / det
        dq_dx1 = -q * q if y[0] > y[2] else q * q
        c1 = (u[1] + 2.0 * q * f_out[0]) / det
        c2 = (u[0] + 2.0 * q * f_out[2]) / det
        jac_out[0, 0] = c1 * dq_dx1
        jac_out[0, 2] = -c1 * dq_dx1
        jac_out[2, 0] = c2 * dq_dx1
        jac_out[2, 2] = -c2 * dq_dx1


@njit(cache=True)
def oscillator_switch_functions(system, alpha, y, g):
    """g_i = alpha_i (x_i - c_i) - X_s, shape (n,); oscillator i flips when g_i reaches 0."""
    for i in range(system.n_oscillators):
        g[i] = alpha[i] * (y[2 * i] - system.centres[i]) - system.x_switch


@njit(cache=True)
def pair_gap(system, y):
    """r - 1 = |x_1 - x_2| - 1 of a coupled pair (inf otherwise)."""
    if system.n_oscillators == 2 and system.coupled:
        return abs(y[0] - y[2]) - 1.0
    return np.inf


@njit(cache=True)
def oscillator_admissible(system, y, strain_bound):
    """Finite, |y_i| <= STATE_BOUND, and r - 1 >= min_gap for a coupled pair.

    strain_bound is part of the contract (filament strain) and does not apply here.
    """
    for i in range(y.shape[0]):
        if not (abs(y[i]) <= STATE_BOUND):  # also catches NaN
            return False
    return pair_gap(system, y) >= system.min_gap


def failure_reason(system: OscillatorSystem, y: np.ndarray, strain_bound: float) -> str:
    """Why :func:`oscillator_admissible` refused y, in words."""
    y = np.ascontiguousarray(y, dtype=float)
    if not np.all(np.abs(y) <= STATE_BOUND):
        return f"the state left |y| < {STATE_BOUND:g} or stopped being finite"
    gap = float(pair_gap(system, y))
    return (f"the oscillators came within r - 1 = {gap:.3e} of r = |x_1 - x_2| = 1, where the "
            f"velocity system [[1, -1/r], [-1/r, 1]] is singular (runs stop at r - 1 < "
            f"{system.min_gap:g})")


problem.register(OscillatorSystem, problem.ProblemFunctions(
    rhs=oscillator_rhs, rhs_and_jacobian=oscillator_rhs_and_jacobian,
    switch_functions=oscillator_switch_functions, admissible=oscillator_admissible,
    make_work=make_oscillator_work, failure_reason=failure_reason,
))


# --- the scene --------------------------------------------------------------------------

#: the paper's pair-map parameters (tau = 1, b = 2, k = 0.1, X_s = 1, xi0 = 1)
PAIR_MAP_PARAMETERS = {"tau": 1.0, "b": 2.0, "k": 0.1, "x_switch": 1.0, "xi0": 1.0}
#: chosen drag floor (the paper leaves it unstated; reports/oscillator/oscillator.md)
XI_FLOOR = 0.01


@dataclass(frozen=True)
class OscillatorScene:
    """One oscillator (``d=None``) or a pair, with the paper's initial condition.

    Oscillator 1 is centred at 0 and starts at x = 0, alpha = +1, s = 0 (phase 0.25);
    oscillator 2 is centred at d and starts at the position and alpha of phase 0.25 + dphi0,
    s = 0. The phase of an oscillator is the filament's (docs/model.md §6) with x - c in
    place of theta_b and X_s in place of Theta:
    phi = (X_s + alpha (x - c)) / (4 X_s) + (1 - alpha) / 4.

    allow_close : accept d <= 2 X_s + 1 (where r = 1 is reachable); such a run stops with an
    error if r - 1 falls below CLOSE_GAP.
    """

    F: float = 0.5
    b: float = PAIR_MAP_PARAMETERS["b"]
    k: float = PAIR_MAP_PARAMETERS["k"]
    tau: float = PAIR_MAP_PARAMETERS["tau"]
    x_switch: float = PAIR_MAP_PARAMETERS["x_switch"]
    xi0: float = PAIR_MAP_PARAMETERS["xi0"]
    xi_floor: float = XI_FLOOR
    d: float | None = 4.0
    dphi0: float = 0.49
    coupled: bool = True
    allow_close: bool = False

    @property
    def n_oscillators(self) -> int:
        return 1 if self.d is None else 2

    @property
    def centres(self) -> np.ndarray:
        return np.array([0.0] if self.d is None else [0.0, float(self.d)])

    @property
    def close_bound(self) -> float:
        """2 X_s + 1: a separation d at or below it lets the pair reach r = 1."""
        return 2.0 * self.x_switch + 1.0

    def validate(self) -> OscillatorScene:
        check_range("F", self.F, 0.0, low_open=False)
        check_range("b", self.b, 0.0, low_open=False)
        check_range("k", self.k, 0.0, 1.0, low_open=False)
        check_range("tau", self.tau, 0.0)
        check_range("Xs", self.x_switch, 0.0)
        check_range("xi0", self.xi0, 0.0)
        check_range("xi-floor", self.xi_floor, 0.0, self.xi0, high_open=False)
        if self.d is not None:
            check_range("d", self.d, 0.0)
            check_range("dphi0", self.dphi0, -1.0, 1.0, low_open=False, high_open=False)
            if self.coupled and not self.allow_close and self.d <= self.close_bound:
                raise ParameterError(
                    f"d must be > 2 Xs + 1 = {self.close_bound:g} (closer pairs can reach "
                    f"r = |x_1 - x_2| = 1, where the coupled velocities are singular; "
                    f"--allow-close runs them and stops at r - 1 < {CLOSE_GAP:g}), got "
                    f"{self.d:g}"
                )
        return self

    def system(self) -> OscillatorSystem:
        """The compiled-system parameters (validated)."""
        self.validate()
        return OscillatorSystem(
            n_oscillators=self.n_oscillators, F=float(self.F), b=float(self.b),
            k=float(self.k), tau=float(self.tau), x_switch=float(self.x_switch),
            xi0=float(self.xi0), xi_floor=float(self.xi_floor), centres=self.centres,
            coupled=bool(self.coupled and self.d is not None), min_gap=CLOSE_GAP,
        )

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(y0 (2 n,), alpha0 (n,)) of the class docstring."""
        self.validate()
        y = np.zeros(2 * self.n_oscillators)
        alpha = np.ones(self.n_oscillators)
        if self.d is not None:
            offset, a2 = tilt_alpha_from_phase(0.25 + self.dphi0, -self.x_switch,
                                               self.x_switch)
            y[2] = self.d + offset
            alpha[1] = a2
            system = self.system()
            if pair_gap(system, y) < system.min_gap:
                raise ParameterError(
                    f"dphi0={self.dphi0:g} at d={self.d:g} starts the pair at r - 1 = "
                    f"{pair_gap(system, y):.3g} < {CLOSE_GAP:g} (too close to r = 1)"
                )
        return y, alpha

    def describe_start_beyond_target(self, k: int, alpha: float) -> str:
        """The error for a start whose oscillator k is already past its switch point."""
        side = "+Xs" if alpha > 0 else "-Xs"
        return (f"oscillator {k + 1} starts beyond its switch point (x - c past {side} "
                f"for alpha={alpha:+.0f})")

    def params(self) -> dict:
        """The parameters as plain JSON values (summary.json ``params``)."""
        return {"F": self.F, "b": self.b, "k": self.k, "tau": self.tau, "Xs": self.x_switch,
                "xi0": self.xi0, "xi_floor": self.xi_floor, "d": self.d,
                "dphi0": None if self.d is None else self.dphi0, "coupled": self.coupled,
                "allow_close": self.allow_close, "close_gap": CLOSE_GAP,
                "n_oscillators": self.n_oscillators}


def single_oscillator(F: float = 1.0, **params) -> OscillatorScene:
    """One oscillator centred at 0 (the cases of the paper's figure 9 use F = 1)."""
    return OscillatorScene(F=F, d=None, **params)


def oscillator_pair(F: float, d: float, dphi0: float, **params) -> OscillatorScene:
    """The pair of the paper's maps (figure 10) with the paper's initial condition."""
    return OscillatorScene(F=F, d=d, dphi0=dphi0, **params)


def phases(result) -> np.ndarray:
    """phi_i(t) in [0, 1] of a run's samples, shape (S, n) (OscillatorScene docstring)."""
    from ..model.scene import phase_of

    sc = result.scene
    xs = result.y[:, 0::2] - sc.centres
    return np.clip(phase_of(xs, result.alpha, -sc.x_switch, sc.x_switch), 0.0, 1.0)


def velocities(result) -> np.ndarray:
    """xdot_i at every sample, shape (S, n), from the compiled RHS."""
    system = result.scene.system()
    work = make_oscillator_work(system)
    out = np.empty(result.y.shape[1])
    vel = np.empty((result.y.shape[0], system.n_oscillators))
    for j in range(result.y.shape[0]):
        oscillator_rhs(system, work, np.ascontiguousarray(result.alpha[j]),
                       np.ascontiguousarray(result.y[j]), out)
        vel[j] = out[0::2]
    return vel


