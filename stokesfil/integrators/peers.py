"""Peer integrators: scipy ``solve_ivp`` (BDF, Radau, LSODA) and SUNDIALS CVODE (BDF, through
scikit-sundae), run on the same compiled right-hand side and Jacobian as the native methods.

The switch is treated as a hybrid system (as the SUNDIALS FAQ and scipy's terminal events
advise): within a mode alpha the RHS is smooth; the switch functions g_k(y, alpha) of
:mod:`stokesfil.problem` contract are terminal events with direction +1,
located by the library's own root finder (scipy: ``brentq`` on the step's dense output,
CVODE: its Illinois root finder on the Nordsieck interpolant). At the event alpha is flipped
and the solver is **restarted** from the event state (a fresh ``solve_ivp`` call, or
``CVodeReInit``), so no multistep history crosses the discontinuity.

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

Work counts (``RunResult.stats``): ``steps`` are accepted steps (scipy: successful
``OdeSolver.step`` calls; CVODE: ``CV_ONE_STEP`` returns), ``rhs_evals`` = nfev,
``jacobian_evals`` = njev, ``lu_decompositions`` = nlu (scipy). Counts a library does not
report are ``None`` (scipy: rejected steps; CVODE through scikit-sundae: rejected steps and
LU decompositions). ``event_location_steps`` is 0 (the libraries locate events on dense
output, without extra steps); ``event_function_evals`` counts calls of the switch functions.

The RHS callbacks copy y into a contiguous writable buffer before calling the compiled RHS:
scipy may pass non-contiguous views and scikit-sundae passes read-only views, either of
which would give the numba function a new signature.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from .. import _numba_cache
from .. import problem as problem_contract
from ..errors import IntegrationError, ParameterError
from .base import STAT_NAMES
from .result import EventLog, Recorder, RunResult, finish, progress_bar, start_state

#: filaments whose g is within this of zero at an event flip together (round-off of g)
EVENT_SLACK = 1e-12
SCIPY_METHODS = {"scipy-bdf": "BDF", "scipy-radau": "Radau", "scipy-lsoda": "LSODA"}
PEER_METHODS = (*SCIPY_METHODS, "cvode")


class _Problem:
    """The compiled system wrapped as Python callables, with the mode alpha held by reference.

    ``alpha`` is flipped in place between segments; every callback reads it at call time.
    """

    def __init__(self, system, alpha: np.ndarray, n: int, strain_bound: float):
        self.system = system
        fns = problem_contract.functions_of(system)
        self._rhs_fn = fns.rhs
        self._rhs_jac_fn = fns.rhs_and_jacobian
        self._switch_fn = fns.switch_functions
        self._admissible_fn = fns.admissible
        self.work = fns.make_work(system)
        self.alpha = alpha
        self.n = n
        self.n_switches = alpha.size
        self.strain_bound = strain_bound
        self._y = np.empty(n)
        self._rhs = np.empty(n)
        self._jac = np.empty((n, n))
        self._g = np.empty(alpha.size)
        self.event_evals = 0

    def check(self, name: str, t: float, y: np.ndarray) -> None:
        """IntegrationError when y is not an admissible state (the driver's criterion)."""
        if not self._admissible_fn(self.system, self._load(y), self.strain_bound):
            why = problem_contract.failure_reason(self.system, self._y, self.strain_bound)
            raise IntegrationError(f"{name} diverged at t={t:.6g}: {why}")

    def load_compiled(self, y: np.ndarray) -> float:
        """Compile (or load from the disk cache) the compiled callbacks for these types
        without calling them; returns the seconds that took."""
        y = self._load(y)
        calls = ((self._rhs_fn, (self.system, self.work, self.alpha, y, self._rhs)),
                 (self._rhs_jac_fn, (self.system, self.work, self.alpha, y, self._rhs,
                                     self._jac)),
                 (self._switch_fn, (self.system, self.alpha, y, self._g)),
                 (self._admissible_fn, (self.system, y, self.strain_bound)))
        return sum(_numba_cache.load_compiled(fn, args) for fn, args in calls)

    def _load(self, y: np.ndarray) -> np.ndarray:
        self._y[:] = y  # contiguous, writable copy (views from scipy / sksundae)
        return self._y

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt, a fresh (n,) array (scipy keeps references to returned values)."""
        out = np.empty(self.n)
        self._rhs_fn(self.system, self.work, self.alpha, self._load(y), out)
        return out

    def rhs_into(self, y: np.ndarray, out: np.ndarray) -> None:
        """out[:] = dy/dt (out may be a foreign buffer: computed in our own, then copied)."""
        self._rhs_fn(self.system, self.work, self.alpha, self._load(y), self._rhs)
        out[:] = self._rhs

    def jacobian(self, t: float, y: np.ndarray) -> np.ndarray:
        """The problem's Jacobian (M(y) J_f(y) for filaments), a fresh (n, n) array."""
        self._rhs_jac_fn(self.system, self.work, self.alpha, self._load(y), self._rhs,
                         self._jac)
        return self._jac.copy()

    def jacobian_into(self, y: np.ndarray, out: np.ndarray) -> None:
        self._rhs_jac_fn(self.system, self.work, self.alpha, self._load(y), self._rhs,
                         self._jac)
        out[:, :] = self._jac

    def switches(self, y: np.ndarray) -> np.ndarray:
        """g_k(y, alpha), shape (F,), in an internal buffer."""
        self.event_evals += 1
        self._switch_fn(self.system, self.alpha, self._load(y), self._g)
        return self._g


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


def integrate_peer(scene, method, settings: dict[str, Any], *, y0=None, alpha0=None,
                   progress: bool = False, stop_after_events: int | None = None,
                   on_start=None, on_running=None) -> RunResult:
    """Integrate a scene with a peer library (module docstring); same result as the driver.

    method : a registered peer ("scipy-bdf", "scipy-radau", "scipy-lsoda", "cvode");
    settings : resolved by :func:`stokesfil.integrate` (rtol, atol; dt is the first step,
    None lets the library choose; events must be "located")
    """
    name = method.info.name
    if settings["events"] != "located":
        raise ParameterError(
            f"events must be 'located' for the peer integrator {name} (the library locates "
            f"the switch with its root finder; 'step-end' has no meaning there), got "
            f"{settings['events']!r}"
        )
    system, y, alpha = start_state(scene, y0, alpha0, settings["max_strain"])
    prob = _Problem(system, alpha, y.size, settings["max_strain"])
    runner = _CvodeRunner(prob, settings) if name == "cvode" else \
        _ScipyRunner(prob, settings, SCIPY_METHODS[name])
    rec = Recorder(y.size, alpha.size, settings["T"], settings["sample_dt"])
    rec.add(0.0, y, alpha)
    events = EventLog()
    if on_start is not None:
        on_start()
    if on_running is not None:
        on_running()
    compile_seconds = prob.load_compiled(y)
    bar = progress_bar(progress, settings["T"], name)
    runner.bar = bar
    t = 0.0
    stalled = 0
    event = None
    wall0 = time.perf_counter()
    try:
        while t < settings["T"]:
            t_new, y, event = runner.segment(t, y, rec)
            prob.check(name, t_new, y)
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
            g = prob.switches(y)
            triggered = set(np.flatnonzero(g >= -EVENT_SLACK).tolist()) | {event}
            events.flip(alpha, sorted(triggered), t)
            rec.add(t, y, alpha)
            if bar is not None:
                bar.update(t - bar.n)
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
    stats["event_function_evals"] = prob.event_evals
    return finish(scene, name, settings, rec, events, stats, wall, t, y, alpha,
                  compile_seconds)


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
    """Segments of ``scipy.integrate.solve_ivp`` with terminal switch events."""

    def __init__(self, problem: _Problem, settings: dict[str, Any], scipy_name: str):
        import scipy.integrate as si

        self.problem = problem
        self.settings = settings
        self.name = "scipy-" + scipy_name.lower()
        self.counter = [0]
        self.solver_class = _counting_solver(getattr(si, scipy_name), self.counter,
                                             settings["max_steps"])
        self.nfev = self.njev = self.nlu = 0
        self.bar = None
        self.events = [self._event(k) for k in range(problem.n_switches)]

    def _event(self, k: int):
        def g_k(t: float, y: np.ndarray) -> float:
            if self.bar is not None and t - self.bar.n > 0.01 * self.bar.total:
                self.bar.update(t - self.bar.n)
            return float(self.problem.switches(y)[k])

        g_k.terminal = True
        g_k.direction = 1.0
        return g_k

    def segment(self, t0: float, y0: np.ndarray, rec: Recorder):
        """Integrate from t0 to T or the first switch; returns (t, y, switch or None)."""
        from scipy.integrate import solve_ivp

        t_end = self.settings["T"]
        options: dict[str, Any] = {"rtol": self.settings["rtol"], "atol": self.settings["atol"],
                                   "jac": self.problem.jacobian}
        if self.settings["dt"] is not None:
            options["first_step"] = min(self.settings["dt"], t_end - t0)
        samples = _sample_times(t0, t_end, self.settings["sample_dt"], include_stop=True)
        try:
            sol = solve_ivp(self.problem.rhs, (t0, t_end), y0, method=self.solver_class,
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
        for ts, ys in zip(sol_t, sol_y.T, strict=True):
            self.problem.check(self.name, float(ts), ys)
            rec.add(float(ts), ys, self.problem.alpha)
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
        return t_end, np.array(sol.y[:, -1]), None

    def stats(self) -> dict[str, int | None]:
        return {"steps": self.counter[0], "rejected_steps": None, "rhs_evals": self.nfev,
                "jacobian_evals": self.njev, "lu_decompositions": self.nlu,
                "event_location_steps": 0}


class _CvodeRunner:
    """Segments of CVODE (BDF, dense linear solver, user Jacobian) with root finding."""

    def __init__(self, problem: _Problem, settings: dict[str, Any]):
        try:
            import sksundae
        except ImportError:
            raise ParameterError(
                "integrator cvode needs scikit-sundae: pip install -e '.[peers]'"
            ) from None
        self.problem = problem
        self.settings = settings
        self.bar = None
        self.steps = self.nfev = self.njev = 0
        n_fil = problem.n_switches

        def rhsfn(t, y, yp):
            problem.rhs_into(y, yp)

        def jacfn(t, y, yp, jj):
            problem.jacobian_into(y, jj)

        def eventsfn(t, y, events):
            events[:] = problem.switches(y)

        eventsfn.terminal = [True] * n_fil
        eventsfn.direction = [1] * n_fil
        options: dict[str, Any] = dict(
            method="BDF", rtol=settings["rtol"], atol=settings["atol"], linsolver="dense",
            jacfn=jacfn, eventsfn=eventsfn, num_events=n_fil, max_num_steps=100_000,
        )
        if settings["dt"] is not None:
            options["first_step"] = settings["dt"]
        self.solver = sksundae.cvode.CVODE(rhsfn, **options)

    def segment(self, t0: float, y0: np.ndarray, rec: Recorder):
        """Integrate from t0 to T or the first root; returns (t, y, switch or None)."""
        t_end = self.settings["T"]
        sample_dt = self.settings["sample_dt"]
        solver = self.solver
        start = solver.init_step(t0, y0)  # CVodeInit / CVodeReInit: fresh BDF history
        if not start.success:
            raise IntegrationError(f"cvode could not start at t={t0:.6g}: {start.message}")
        nfev0 = njev0 = 0
        t_last = t0
        try:
            while True:
                res = solver.step(t_end, method="onestep", tstop=t_end)
                if not res.success:
                    raise IntegrationError(
                        f"cvode failed at t={float(res.t):.6g} (segment from t={t0:.6g}): "
                        f"{res.message}"
                    )
                self.steps += 1
                t_now = float(res.t)
                if self.steps > self.settings["max_steps"]:
                    raise _too_many_steps("cvode", self.steps, t_now,
                                          self.settings["max_steps"])
                y_now = res.y.copy()
                self.problem.check("cvode", t_now, y_now)
                # samples inside the last step, from CVODE's interpolant (CVodeGetDky)
                for ts in _sample_times(t_last, t_now, sample_dt):
                    if ts < t_now:
                        rec.add(float(ts), solver.step(float(ts), method="normal").y,
                                self.problem.alpha)
                    else:
                        rec.add(t_now, y_now, self.problem.alpha)
                t_last = t_now
                nfev0, njev0 = int(res.nfev), int(res.njev)
                if self.bar is not None and t_now - self.bar.n > 0.01 * self.bar.total:
                    self.bar.update(t_now - self.bar.n)
                if res.status == 2:  # CV_ROOT_RETURN
                    k = int(np.flatnonzero(np.asarray(res.i_events)[-1])[0])
                    return t_now, y_now, k
                if res.status == 1 or t_now >= t_end:  # CV_TSTOP_RETURN
                    return t_end, y_now, None
        finally:
            self.nfev += nfev0
            self.njev += njev0

    def stats(self) -> dict[str, int | None]:
        return {"steps": self.steps, "rejected_steps": None, "rhs_evals": self.nfev,
                "jacobian_evals": self.njev, "lu_decompositions": None,
                "event_location_steps": 0}
