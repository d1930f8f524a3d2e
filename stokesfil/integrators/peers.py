"""Peer integrators: scipy ``solve_ivp`` (BDF, Radau, LSODA) and SUNDIALS CVODE (BDF, through
scikit-sundae), run on the scene's public ODE (:mod:`.ode`: the compiled right-hand side,
Jacobian and switch functions behind Python callables).

Each library is driven as it is meant to be used on a hybrid system (as the SUNDIALS FAQ and
scipy's terminal events advise): within a mode alpha the RHS is smooth, so each stretch
between two switches is ONE solve call (``solve_ivp`` over [t, T], CVODE's ``solve`` over
the sample times to T) with the switch functions g_k(y, alpha) as terminal events of
direction +1, located by the library's own root finder (scipy: ``brentq`` on the step's
dense output; CVODE: its Illinois root finder on the Nordsieck interpolant). The samples
come from the library's dense output (scipy's ``t_eval``, CVODE's output times). At the
event alpha is flipped (:meth:`.ode.OdeProblem.flip`) and the next solve call restarts from
the event state (``solve_ivp`` anew, ``CVodeReInit``), so no multistep history crosses the
discontinuity. Nothing runs in Python per step beyond the library's own callbacks (RHS,
Jacobian, switch functions); the stored samples and the event states are checked
(:meth:`.ode.OdeProblem.admissible`, the driver's criterion) after each stretch.

Corner cases (known pitfalls of the libraries' event handling):

* After a flip the flipped filament's g_k is -(theta_R - theta_L) < 0, strictly negative, so
  the restarted solver cannot re-detect the same event at its first point. Any other filament
  within round-off of its target at the event (g >= -EVENT_SLACK) is flipped together with
  it, so no event can sit at the start of the next segment either.
* scipy's ``OdeSolution`` fails on duplicate step times when a terminal root equals the
  bracket start (scipy#17066). It is never built here: samples come from ``t_eval`` (the
  per-step dense output) and steps are counted by a thin subclass of the scipy solver.
* An event reported at the very start of a segment is harmless (the reporting filament is
  flipped, so every event makes progress); a chain of more than 2F of them is an
  IntegrationError, not a silent loop.
* A segment between two switches closer than sample_dt holds no sample; solve_ivp then
  returns lists for ``t`` and ``y``, which are normalised before use.

Work counts (``RunResult.stats``) are the libraries' own counters, summed over the solve
calls (CVodeReInit zeroes CVODE's): ``rhs_evals`` = nfev, ``jacobian_evals`` = njev, for
scipy ``lu_decompositions`` = nlu and ``steps`` the accepted steps (successful
``OdeSolver.step`` calls, counted by the subclass); for CVODE ``steps`` =
CVodeGetNumSteps, ``rejected_steps`` = CVodeGetNumErrTestFails + CVodeGetNumNonlinSolvConvFails
(a step retried after a failed error test or a failed Newton iteration; cvode-compiled
counts the same) and ``lu_decompositions`` =
CVodeGetNumLinSolvSetups (each setup factors the dense iteration matrix), read from the
solver's memory through the SUNDIALS library that scikit-sundae ships (checked against
scikit-sundae's own nfev; None when they disagree or the library is not found). Counts a
library does not report are ``None`` (scipy: rejected steps). ``event_location_steps`` is 0
(the libraries locate events on dense output, without extra steps);
``event_function_evals`` counts calls of the switch functions.
"""

from __future__ import annotations

import ctypes
import math
import time
from typing import Any

import numpy as np

from ..errors import IntegrationError, ParameterError
from . import sundials
from .base import STAT_NAMES
from .ode import EVENT_SLACK, OdeProblem
from .result import EventLog, Recorder, RunResult, finish, progress_bar

__all__ = ["EVENT_SLACK", "PEER_METHODS", "SCIPY_METHODS", "integrate_peer",
           "require_located_events", "scipy_events"]

SCIPY_METHODS = {"scipy-bdf": "BDF", "scipy-radau": "Radau", "scipy-lsoda": "LSODA"}
PEER_METHODS = (*SCIPY_METHODS, "cvode")


def _sample_times(t_start: float, t_stop: float, sample_dt: float,
                  include_stop: bool = False) -> np.ndarray:
    """Multiples of sample_dt in (t_start, t_stop] (to round-off), plus t_stop itself if
    include_stop and it is not one of them."""
    tiny = 1e-9 * sample_dt
    first = math.floor((t_start + tiny) / sample_dt) + 1
    last = math.floor((t_stop + tiny) / sample_dt)
    times = np.minimum(np.arange(first, last + 1) * sample_dt, t_stop)
    if include_stop and t_stop > t_start and (times.size == 0 or times[-1] < t_stop - tiny):
        times = np.append(times, t_stop)
    return times


class _Mode:
    """The mode alpha (F,), flipped in place between segments, and the callbacks that read
    it at call time: what each library is given."""

    def __init__(self, ode: OdeProblem, alpha: np.ndarray):
        self.ode = ode
        self.alpha = alpha
        self._g = np.empty(alpha.size)
        self._g_t = math.nan

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        return self.ode.rhs(t, y, self.alpha)

    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        return self.ode.jac(t, y, self.alpha)

    def new_segment(self) -> None:
        """Forget the switch values kept for the last time (alpha has changed)."""
        self._g_t = math.nan

    def switch_at(self, t: float, y: np.ndarray) -> np.ndarray:
        """g (F,) at (t, y): computed once per t (scipy asks every event function at the same
        step end with the same y)."""
        if t != self._g_t:
            self.ode.switch_into(y, self.alpha, self._g)
            self._g_t = t
        return self._g


def scipy_events(mode: _Mode) -> list:
    """The switch functions as scipy terminal events of direction +1, one per switch."""

    def event(k: int):
        def g_k(t: float, y: np.ndarray) -> float:
            return float(mode.switch_at(t, y)[k])

        g_k.terminal = True
        g_k.direction = float(mode.ode.direction)
        return g_k

    return [event(k) for k in range(mode.alpha.size)]


def require_located_events(name: str, settings: dict[str, Any], why: str) -> None:
    """The one-line ParameterError of a peer asked for events other than 'located'; why
    says how that peer finds its switches."""
    if settings["events"] != "located":
        raise ParameterError(f"events must be 'located' for the peer integrator {name} "
                             f"({why}), got {settings['events']!r}")


def integrate_peer(scene, method, settings: dict[str, Any], *, y0=None, alpha0=None,
                   progress: bool = False, stop_after_events: int | None = None,
                   on_start=None, on_running=None, runner_factory=None) -> RunResult:
    """Integrate a scene with a peer library (module docstring); same result as the driver.

    method : a registered peer ("scipy-bdf", "scipy-radau", "scipy-lsoda", "cvode");
    settings : resolved by :func:`stokesfil.integrate` (rtol, atol; dt is the first step,
    None lets the library choose; events must be "located")
    runner_factory : (mode, settings) -> runner with ``segment(t0, y0, rec) -> (t, y,
    switch or None)`` and ``stats()``, for a method other than the peers above (a
    stretch plugin, :mod:`.plugins`)
    """
    name = method.info.name
    require_located_events(name, settings, "the library locates the switch with its root "
                           "finder; 'step-end' has no meaning there")
    ode = OdeProblem(scene, y0, alpha0, settings["max_strain"])
    y, alpha = ode.y0.copy(), ode.alpha0.copy()
    mode = _Mode(ode, alpha)
    if runner_factory is not None:
        runner = runner_factory(mode, settings)
    elif name == "cvode":
        runner = _CvodeRunner(mode, settings)
    else:
        runner = _ScipyRunner(mode, settings, SCIPY_METHODS[name])
    rec = Recorder(y.size, alpha.size, settings["T"], settings["sample_dt"])
    rec.add(0.0, y, alpha)
    events = EventLog()
    if on_start is not None:
        on_start()
    if on_running is not None:
        on_running()
    compile_seconds = ode.load_compiled()
    bar = progress_bar(progress, settings["T"], name)
    t = 0.0
    stalled = 0
    event = None
    wall0 = time.perf_counter()
    try:
        while t < settings["T"]:
            mode.new_segment()
            t_new, y, event = runner.segment(t, y, rec)
            _check(ode, name, t_new, y)
            if bar is not None:
                bar.update(t_new - bar.n)
            if event is None:
                t = t_new
                break
            # an event at the start of a segment is harmless (the reporting switch is
            # flipped below, so each event makes progress), but a chain of them is a bug
            stalled = stalled + 1 if t_new <= t else 0
            if stalled > 2 * alpha.size:
                raise IntegrationError(
                    f"{name} made no progress at t={t_new:.6g}: repeated switch events at "
                    f"the start of restarted segments"
                )
            t = t_new
            flipped = ode.flip(alpha.copy(), y, event)
            events.flip(alpha, flipped, t)
            rec.add(t, y, alpha)
            if stop_after_events is not None and len(events) >= stop_after_events:
                break
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    if event is None:  # the run reached T (CVODE samples only the multiples of sample_dt)
        rec.add_end(t, y, alpha)
    stats: dict[str, Any] = {name: 0 for name in STAT_NAMES}
    stats.update(runner.stats())
    stats["event_function_evals"] = ode.switch_evals
    return finish(scene, name, settings, rec, events, stats, wall, t, y, alpha,
                  compile_seconds)


def _check(ode: OdeProblem, name: str, t: float, y: np.ndarray) -> None:
    """IntegrationError when y is not an admissible state (the driver's criterion)."""
    if not ode.admissible(y):
        raise IntegrationError(f"{name} diverged at t={t:.6g}: {ode.failure_reason(y)}")


def _record(rec: Recorder, ode: OdeProblem, name: str, ts: np.ndarray, ys: np.ndarray,
            alpha: np.ndarray) -> None:
    """Store a segment's samples ts (S,), ys (S, n), after checking each: IntegrationError
    at the first that is not admissible (the driver's criterion: a collision between two
    switches is reported, not passed through)."""
    bad = ode.first_inadmissible(ys)
    if bad >= 0:
        _check(ode, name, float(ts[bad]), ys[bad])  # raises, in _check's words
    rec.extend(ts, ys, alpha)


def _too_many_steps(name: str, steps: int, t: float, max_steps: int) -> IntegrationError:
    return IntegrationError(f"{name} stopped after {steps} steps at t={t:.6g} "
                            f"(max_steps={max_steps})")


def _counting_solver(base: type, counter: list[int], max_steps: int) -> type:
    """A subclass of a scipy OdeSolver that counts its accepted steps in counter[0] and
    stops the run (IntegrationError) past max_steps."""

    class CountingSolver(base):
        def _step_impl(self):
            success, message = super()._step_impl()
            if success:
                counter[0] += 1
                if counter[0] > max_steps:
                    raise _too_many_steps("scipy-" + base.__name__.lower(), counter[0],
                                          self.t, max_steps)
            return success, message

    CountingSolver.__name__ = f"Counting{base.__name__}"
    return CountingSolver


class _ScipyRunner:
    """One ``scipy.integrate.solve_ivp`` call per stretch between switches."""

    def __init__(self, mode: _Mode, settings: dict[str, Any], scipy_name: str):
        import scipy.integrate as si

        self.mode = mode
        self.settings = settings
        self.name = "scipy-" + scipy_name.lower()
        self.counter = [0]
        self.solver_class = _counting_solver(getattr(si, scipy_name), self.counter,
                                             settings["max_steps"])
        self.nfev = self.njev = self.nlu = 0
        self.events = scipy_events(mode)

    def segment(self, t0: float, y0: np.ndarray, rec: Recorder):
        """Integrate from t0 to T or the first switch; returns (t, y, switch or None)."""
        from scipy.integrate import solve_ivp

        t_end = self.settings["T"]
        options: dict[str, Any] = {"rtol": self.settings["rtol"], "atol": self.settings["atol"],
                                   "jac": self.mode.jac}
        if self.settings["dt"] is not None:
            options["first_step"] = min(self.settings["dt"], t_end - t0)
        samples = _sample_times(t0, t_end, self.settings["sample_dt"], include_stop=True)
        try:
            sol = solve_ivp(self.mode.rhs, (t0, t_end), y0, method=self.solver_class,
                            t_eval=samples, events=self.events, **options)
        except (ValueError, ArithmeticError) as exc:
            raise IntegrationError(f"{self.name} failed after t={t0:.6g}: {exc}") from None
        self.nfev += int(sol.nfev)
        self.njev += int(sol.njev)
        self.nlu += int(sol.nlu)
        # solve_ivp returns lists, not arrays, when no t_eval point fell in the segment
        # (two switches closer than sample_dt)
        sol_t = np.asarray(sol.t, dtype=float)
        sol_y = np.reshape(np.asarray(sol.y, dtype=float), (y0.size, sol_t.size))
        _record(rec, self.mode.ode, self.name, sol_t, sol_y.T, self.mode.alpha)
        if sol.status == -1:
            t_fail = float(sol_t[-1]) if sol_t.size else t0
            raise IntegrationError(
                f"{self.name} failed near t={t_fail:.6g} (segment from t={t0:.6g}): "
                f"{sol.message}"
            )
        if sol.status == 1:
            # earliest terminal event; ties (same root) are flipped together by the caller
            firsts = [(te[0], k) for k, te in enumerate(sol.t_events) if te.size]
            t_event, k = min(firsts)
            return float(t_event), np.array(sol.y_events[k][0]), int(k)
        # t_eval always ends at T (see _sample_times), so the last sample is y(T)
        return t_end, np.array(sol_y[:, -1]), None

    def stats(self) -> dict[str, int | None]:
        return {"steps": self.counter[0], "rejected_steps": None, "rhs_evals": self.nfev,
                "jacobian_evals": self.njev, "lu_decompositions": self.nlu,
                "event_location_steps": 0}


#: the counters read from CVODE's memory (RunResult.stats name -> SUNDIALS getter)
def cvode_counters(solver, library) -> dict[str, int] | None:
    """CVODE's own counters (:data:`.sundials.COUNTERS`) of a scikit-sundae ``CVODE`` solver,
    read through ``library`` (:func:`.sundials.cvode_library`) from the solver's memory
    (the ``void* mem`` that follows the object header and the Cython vtable pointer of
    scikit-sundae's extension type); None when they cannot be read."""
    inner = getattr(solver, "_CVODE__CVODE", None)
    if library is None or inner is None:
        return None
    mem = ctypes.c_void_p.from_address(id(inner) + 3 * ctypes.sizeof(ctypes.c_void_p)).value
    if not mem:
        return None
    out = {}
    value = ctypes.c_long(0)
    for key, getter in sundials.COUNTERS:
        if getattr(library, getter)(mem, ctypes.addressof(value)) != 0:  # addresses: sundials._P
            return None
        out[key] = int(value.value)
    return out


class _CvodeRunner:
    """One CVODE ``solve`` call (BDF, dense linear solver, user Jacobian, root finding) per
    stretch between switches, in normal mode over the sample times."""

    def __init__(self, mode: _Mode, settings: dict[str, Any]):
        try:
            import sksundae
        except ImportError:
            raise ParameterError(
                "integrator cvode needs scikit-sundae: pip install -e '.[peers]'"
            ) from None
        self.mode = mode
        self.settings = settings
        ode = mode.ode
        alpha = mode.alpha
        n_switches = alpha.size

        def rhsfn(t, y, yp):
            ode.rhs_into(y, alpha, yp)

        def jacfn(t, y, yp, jj):
            ode.jac_into(y, alpha, jj)

        def eventsfn(t, y, events):
            ode.switch_into(y, alpha, events)

        eventsfn.terminal = [True] * n_switches
        eventsfn.direction = [ode.direction] * n_switches
        options: dict[str, Any] = dict(
            method="BDF", rtol=settings["rtol"], atol=settings["atol"],
            linsolver="lapackdense" if sundials.uses_lapack(ode.n) else "dense",
            jacfn=jacfn, eventsfn=eventsfn, num_events=n_switches,
            max_num_steps=min(100_000, settings["max_steps"]),
        )
        if settings["dt"] is not None:
            options["first_step"] = settings["dt"]
        self.solver = sksundae.cvode.CVODE(rhsfn, **options)
        self.library = sundials.cvode_library()
        self.totals: dict[str, int | None] = {key: 0 for key, _ in sundials.COUNTERS}

    def _add_counts(self, nfev: int, njev: int) -> None:
        """Add the segment's counters (zeroed by the next CVodeReInit) to the totals."""
        counts = cvode_counters(self.solver, self.library)
        if counts is None or counts["rhs_evals"] != nfev or counts["jacobian_evals"] != njev:
            counts = {key: None for key, _ in sundials.COUNTERS}
            counts.update(rhs_evals=nfev, jacobian_evals=njev)
        for key, value in counts.items():
            total = self.totals[key]
            self.totals[key] = None if total is None or value is None else total + value

    def segment(self, t0: float, y0: np.ndarray, rec: Recorder):
        """Integrate from t0 to T or the first root; returns (t, y, switch or None)."""
        t_end = self.settings["T"]
        tspan = np.concatenate([[t0], _sample_times(t0, t_end, self.settings["sample_dt"],
                                                    include_stop=True)])
        res = self.solver.solve(tspan, y0)  # CVodeInit / CVodeReInit: fresh BDF history
        self._add_counts(int(res.nfev), int(res.njev))
        steps = self.totals["steps"]
        t_last = float(res.t[-1])
        if steps is not None and steps > self.settings["max_steps"]:
            raise _too_many_steps("cvode", steps, t_last, self.settings["max_steps"])
        if not res.success:
            raise IntegrationError(f"cvode failed at t={t_last:.6g} (segment from "
                                   f"t={t0:.6g}): {res.message}")
        ts, ys = np.asarray(res.t, dtype=float)[1:], np.asarray(res.y, dtype=float)[1:]
        if tspan.size == 2:  # scikit-sundae returns every step for a two-point tspan
            ts, ys = ts[-1:], ys[-1:]
        if res.status == 2:  # CV_ROOT_RETURN: the last output is the root
            _record(rec, self.mode.ode, "cvode", ts[:-1], ys[:-1], self.mode.alpha)
            k = int(np.flatnonzero(np.asarray(res.i_events)[-1])[0])
            return t_last, ys[-1].copy(), k
        _record(rec, self.mode.ode, "cvode", ts, ys, self.mode.alpha)
        return t_end, ys[-1].copy(), None

    def stats(self) -> dict[str, int | None]:
        stats = dict(self.totals)
        stats.pop("g_evals")  # the switch callback counts them (event_function_evals)
        error_fails, newton_fails = stats.pop("error_test_fails"), stats.pop("convergence_fails")
        rejected = (None if error_fails is None or newton_fails is None
                    else error_fails + newton_fails)
        return {**stats, "rejected_steps": rejected, "event_location_steps": 0}
