"""The problem of a scene as a public ODE, for any solver: ``sf.ode(scene)``.

A scene is a *hybrid* ODE: within a mode alpha (F values of +-1, one per switch, i.e. per
filament) the right-hand side ``dy/dt = rhs(t, y, alpha)`` is smooth in y; switch k fires
when its switch function ``g_k(y, alpha)`` (negative between switches) crosses zero
upward, and then alpha_k flips sign. Integrate it with any solver by integrating one mode
at a time, stopping at the first zero of any g_k with direction +1 (scipy: terminal events
with ``direction = 1``; SUNDIALS: root finding with direction +1), flipping alpha with
:meth:`OdeProblem.flip` and restarting the solver from the event state (no history across
the discontinuity). docs/methods.md integrates a pair this way with scipy's ``solve_ivp``.

Every callable is a thin Python wrapper of the package's compiled functions (the problem
contract of :mod:`stokesfil.problem`, the ones the native methods call): y, out are
float64 (n,), alpha float64 (F,), the Jacobian (n, n) with ``jac[i, j] = d rhs_i / d y_j``
(for filaments the approximation M(y) J_f(y) with the mobility frozen, the one the native
implicit methods use; docs/methods.md). Time is in units of T = l^4 mu / B, positions in
filament lengths l. The RHS does not depend on t (the argument is there for the solvers).

The observables of a run follow from its switch events alone: :meth:`OdeProblem.observables`
takes the event times, the switch (filament) of each and the new alpha, and returns omega
per filament, and Q and the locked phase lag for a pair, exactly as ``stokesfil run``
reports them (:mod:`stokesfil.observables`).

Compiled entry points (numba cfunc addresses with a C signature, for a compiled solver that
calls the problem with no Python in its loop) are :meth:`OdeProblem.compiled`.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
from numba import njit

from .. import _numba_cache
from .. import observables as obs
from .. import problem as problem_contract
from .compiled_abi import CompiledProblem, compiled_problem_for
from .result import MAX_STRAIN, start_state

#: at an event, every other switch whose g is within this of zero flips too (round-off of g:
#: two filaments switching at the same instant are flipped together)
EVENT_SLACK = 1e-12
#: the sign change that fires a switch: g_k goes from negative to zero
SWITCH_DIRECTION = 1


class OdeProblem:
    """A scene's problem as Python callables (module docstring).

    Attributes: ``scene``, ``system`` (the compiled problem's parameters), ``n`` unknowns,
    ``n_switches`` F, ``y0`` (n,) and ``alpha0`` (F,) the scene's start (copies),
    ``direction`` (+1: a switch fires when g_k crosses zero upward), ``event_slack``,
    ``strain_bound`` (the admissibility bound of :meth:`admissible`) and the call counters
    ``rhs_evals``, ``jacobian_evals``, ``switch_evals`` (calls of :meth:`rhs` /
    :meth:`rhs_into`, :meth:`jac` / :meth:`jac_into`, :meth:`switch` / :meth:`switch_into`).
    """

    direction = SWITCH_DIRECTION
    event_slack = EVENT_SLACK

    def __init__(self, scene: Any, y0: np.ndarray | None = None,
                 alpha0: np.ndarray | None = None, strain_bound: float = MAX_STRAIN):
        system, y, alpha = start_state(scene, y0, alpha0, strain_bound)
        fns = problem_contract.functions_of(system)
        self.scene = scene
        self.system = system
        self.y0 = y
        self.alpha0 = alpha
        self.n = int(y.size)
        self.n_switches = int(alpha.size)
        self.strain_bound = float(strain_bound)
        self._rhs_fn = fns.rhs
        self._rhs_jac_fn = fns.rhs_and_jacobian
        self._switch_fn = fns.switch_functions
        self._admissible_fn = fns.admissible
        self._work = fns.make_work(system)
        # contiguous writable copies of the inputs: solvers pass views (scipy) or read-only
        # arrays (scikit-sundae), either of which would give the compiled function a new
        # signature to compile
        self._y = np.empty(self.n)
        self._alpha = np.empty(self.n_switches)
        self._f = np.empty(self.n)
        self._jac = np.empty((self.n, self.n))
        self._g = np.empty(self.n_switches)
        self.rhs_evals = self.jacobian_evals = self.switch_evals = 0

    def _load(self, y: np.ndarray, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._y[:] = y
        self._alpha[:] = alpha
        return self._y, self._alpha

    def rhs(self, t: float, y: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """dy/dt at y in the mode alpha: a new (n,) array."""
        out = np.empty(self.n)
        self.rhs_into(y, alpha, out)
        return out

    def rhs_into(self, y: np.ndarray, alpha: np.ndarray, out: np.ndarray) -> None:
        """out[:] = dy/dt at y in the mode alpha (out: any writable (n,) float64 array)."""
        self.rhs_evals += 1
        yy, aa = self._load(y, alpha)
        if out.flags.c_contiguous and out.flags.writeable and out.dtype == np.float64:
            self._rhs_fn(self.system, self._work, aa, yy, out)
        else:
            self._rhs_fn(self.system, self._work, aa, yy, self._f)
            out[:] = self._f

    def jac(self, t: float, y: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """The Jacobian d rhs / dy (n, n) at y in the mode alpha: a new array."""
        out = np.empty((self.n, self.n))
        self.jac_into(y, alpha, out)
        return out

    def jac_into(self, y: np.ndarray, alpha: np.ndarray, out: np.ndarray) -> None:
        """out[:, :] = the Jacobian (n, n) at y in the mode alpha."""
        self.jacobian_evals += 1
        yy, aa = self._load(y, alpha)
        self._rhs_jac_fn(self.system, self._work, aa, yy, self._f, self._jac)
        out[:, :] = self._jac

    def switch(self, y: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """The switch functions g (F,) at y in the mode alpha: negative between switches,
        switch k fires when g_k reaches 0 from below. A new array."""
        out = np.empty(self.n_switches)
        self.switch_into(y, alpha, out)
        return out

    def switch_into(self, y: np.ndarray, alpha: np.ndarray, out: np.ndarray) -> None:
        """out[:] = g (F,) at y in the mode alpha."""
        self.switch_evals += 1
        yy, aa = self._load(y, alpha)
        self._switch_fn(self.system, aa, yy, self._g)
        out[:] = self._g

    def flip(self, alpha: np.ndarray, y: np.ndarray, fired: int | None = None) -> list[int]:
        """The flip rule at an event state y: alpha_k -> -alpha_k (in place) for the switch
        ``fired`` that the solver reported and for every switch with g_k(y, alpha) >=
        -event_slack (the ones at their target too, to round-off); returns the flipped
        indices, ascending. After the flip each flipped g_k is strictly negative (for a
        filament -(theta_R - theta_L)), so a restarted solver does not find the same event
        at its first point."""
        g = self.switch(y, alpha)
        flipped = set(np.flatnonzero(g >= -self.event_slack).tolist())
        if fired is not None:
            flipped.add(int(fired))
        out = sorted(flipped)
        for k in out:
            alpha[k] = -alpha[k]
        return out

    def load_compiled(self) -> float:
        """Compile (or load from the disk cache) the compiled functions behind the callables
        for this problem's argument types, without calling them; returns the seconds that
        took (about 0 once they are in memory). A peer times this apart from its run. Done
        once per kind of system in a process (:func:`_system_kind`): typing the arguments
        again costs a short peer run about 1.7 ms."""
        kind = _system_kind(self.system)
        if kind in _LOADED_KINDS:
            return 0.0
        seconds = self._load_compiled()
        _LOADED_KINDS.add(kind)
        return seconds

    def _load_compiled(self) -> float:
        y, alpha = self._load(self.y0, self.alpha0)
        calls = ((self._rhs_fn, (self.system, self._work, alpha, y, self._f)),
                 (self._rhs_jac_fn, (self.system, self._work, alpha, y, self._f, self._jac)),
                 (self._switch_fn, (self.system, alpha, y, self._g)),
                 (self._admissible_fn, (self.system, y, self.strain_bound)),
                 (first_inadmissible_row, (self.system, y.reshape(1, -1), self.strain_bound)))
        return sum(_numba_cache.load_compiled(fn, args) for fn, args in calls)

    def admissible(self, y: np.ndarray) -> bool:
        """False when y is not a valid state (not finite, crossing the wall, segment strain
        above strain_bound): the native driver's criterion."""
        return bool(self._admissible_fn(self.system, self._load(y, self._alpha)[0],
                                        self.strain_bound))

    def first_inadmissible(self, ys: np.ndarray) -> int:
        """The index of the first row of ys (S, n) that :meth:`admissible` refuses, -1 if
        none: one compiled call for a stretch's samples (a call per sample costs a peer
        about 9 us of Python dispatch each)."""
        rows = np.ascontiguousarray(ys, dtype=float).reshape(-1, self.n)
        return int(first_inadmissible_row(self.system, rows, self.strain_bound))

    def failure_reason(self, y: np.ndarray) -> str:
        """Why :meth:`admissible` refused y, in words."""
        return problem_contract.failure_reason(self.system, np.array(y, dtype=float),
                                               self.strain_bound)

    def observables(self, event_t: np.ndarray, event_switch: np.ndarray,
                    event_alpha: np.ndarray, t_end: float,
                    t_from: float | None = None) -> dict[str, Any]:
        """omega, Q and the phase lag from a run's switch events, as ``stokesfil run``
        computes them.

        event_t (E,) : event times, ascending; event_switch (E,) : the switch (filament)
        index of each; event_alpha (E,) : alpha of that switch after the event (+1: a left
        switch, at theta_L, which is what omega counts); t_end : the run's end; t_from :
        start of the late window (default 3/4 of t_end, the paper's T* / T).
        Returns ``omega`` (list of F, cycles per unit time), and for two or more filaments
        ``Q`` (None when not measured) and for a pair ``lag`` (:func:`~stokesfil.observables.
        phase_lag`'s dict).
        """
        t_from = 0.75 * float(t_end) if t_from is None else float(t_from)
        run = SimpleNamespace(
            event_t=np.asarray(event_t, dtype=float),
            event_filament=np.asarray(event_switch, dtype=int),
            event_alpha=np.asarray(event_alpha, dtype=float),
            t_end=float(t_end), alpha=self.alpha0[np.newaxis, :])
        out: dict[str, Any] = {
            "omega": [obs.frequency(run, k, t_from) for k in range(self.n_switches)]}
        if self.n_switches >= 2:
            out["Q"] = obs.measured_q(run, t_from)
        if self.n_switches == 2:
            out["lag"] = obs.phase_lag(obs.left_switch_times(run, 0),
                                       obs.left_switch_times(run, 1), t_from, run.t_end)
        return out

    def compiled(self) -> CompiledProblem:
        """The compiled entry points of rhs, Jacobian and switch functions (numba cfunc
        addresses with the C signature of :mod:`stokesfil.integrators.compiled_abi`), for a
        compiled solver with no Python in its loop. The first call for a system compiles
        them (about 2 s with the problem's kernels in the disk cache, 30-90 s on a cold
        cache); later calls in this process return the kept one. Not reentrant: one
        solve at a time on the returned object."""
        return compiled_problem_for(self.system, self.n, self.n_switches)


def ode(scene: Any, y0: np.ndarray | None = None, alpha0: np.ndarray | None = None,
        strain_bound: float = MAX_STRAIN) -> OdeProblem:
    """The problem of ``scene`` for any solver (module docstring); y0 (n,), alpha0 (F,)
    replace the scene's own start (checked as :func:`stokesfil.integrate` checks them)."""
    return OdeProblem(scene, y0, alpha0, strain_bound)


#: the kinds of system (:func:`_system_kind`) whose compiled functions this process loaded
_LOADED_KINDS: set = set()


def _system_kind(value: Any) -> Any:
    """What decides a system's numba type, cheaply: its class and, field by field, the
    class, dtype, number of dimensions and contiguity of what it holds (nested tuples
    recursed). Two systems of one kind share their compiled functions."""
    if isinstance(value, tuple):
        return (type(value), tuple(_system_kind(v) for v in value))
    if isinstance(value, np.ndarray):
        return (np.ndarray, value.dtype.str, value.ndim, value.flags.c_contiguous)
    return type(value)


@njit(cache=True)
def first_inadmissible_row(system, ys, strain_bound):
    """The first row i of ys (S, n) with admissible(system, ys[i], strain_bound) false,
    -1 if none (the problem contract's criterion, :mod:`stokesfil.problem`)."""
    for i in range(ys.shape[0]):
        if not problem_contract.admissible(system, ys[i], strain_bound):
            return i
    return -1
