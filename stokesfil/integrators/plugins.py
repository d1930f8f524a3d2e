"""A user's own integrator, written outside the package: the plugin contract and its driver.

A plugin method is any object with

``info``
    a :class:`~stokesfil.integrators.base.MethodInfo` with ``kind="plugin"``: its name (the
    ``--integrator`` name), nominal ``order``, ``treatment``, ``adaptive`` (True: ``step``
    returns an error estimate and the driver controls the step; then also
    ``default_rtol`` and ``error_order``, the order of the estimate), ``default_dt`` (the
    fixed step, or the first step of an adaptive run);
``step(ode, alpha, t, y, h) -> (y_new, err)``
    one step of size h from the state y (n,) at time t in the mode alpha (F,), with the
    scene's problem ``ode`` (an :class:`~stokesfil.integrators.ode.OdeProblem`: call
    ``ode.rhs(t, y, alpha)``, ``ode.jac(t, y, alpha)``); returns the new state (n,) and, for
    an adaptive method, the scaled error norm (RMS of err_i / (atol + rtol max(|y_i|,
    |y_new_i|)), <= 1 accepts; the tolerances are ``ode.tolerances``), else None. The step
    never looks at the switch and must not modify y or alpha.

The package's driver (:func:`integrate_plugin`) runs it exactly as the native driver runs a
compiled step: fixed steps of dt, or adaptive steps (the controller of
:mod:`.controller`: factor 0.9 err^(-1/(q+1)) clipped to [0.2, 5], 0.25 after a failed
step), the switch located inside the step with ``events="located"`` (a root search in the
step size tau of trial steps from the step's start; each trial counts as an
``event_location_steps``) or flipped at the step end with ``"step-end"``, samples at the
first step end at or after each multiple of sample_dt, the state checked
(``ode.admissible``) after every step. Work counters: steps, rejected steps and event trial
steps counted by the driver; RHS and Jacobian evaluations counted by ``ode`` (every call
of ``ode.rhs`` / ``ode.jac`` the step makes); LU decompositions None (the driver cannot see
them). So a plugin runs in ``stokesfil run``, ``verify`` (``convergence_dt``,
``integrator_agreement``, ``mms_time``), ``study work-precision`` and ``sweep`` like a
native method.

A library that chooses its own steps (scipy's ``solve_ivp``, SUNDIALS) fits that contract
badly: called one step at a time it loses its step-size history and its own event location.
Such a method is a *stretch plugin* instead: the same ``info`` (adaptive, ``default_rtol``)
and, in place of ``step``,

``stretch(ode, alpha, t, y, t_end, t_eval) -> Stretch``
    integrate from the state y (n,) at t in the mode alpha (F,) to t_end or to the first
    upward zero crossing of any switch function ``ode.switch(y, alpha)`` (the library's
    own root finding), with the tolerances ``ode.tolerances``; t_eval (S,) are the sample
    times in (t, t_end] (t_end the last of them). Returns a :class:`Stretch`: where it
    stopped, the switch that fired (None at t_end), the state at the sample times it
    passed before stopping (its dense output) and its library's own counters.

The package flips alpha at each switch (``ode.flip``) and calls ``stretch`` again from the
event state, exactly as it drives its peers (:func:`.peers.integrate_peer`: one call per
stretch between switches, the samples and event states checked with ``ode.admissible``,
``max_steps`` checked after each stretch). Work counters: RHS and Jacobian evaluations
counted by ``ode``; steps, rejected steps and LU decompositions summed from the stretches'
``counts`` (None where the library does not report them); no event trial steps.
tests/plugins/scipy_dop853.py wraps scipy's DOP853 this way.

Registering: a module (file or importable name) with a list ``STOKESFIL_INTEGRATORS`` of
method objects, given to the CLI with ``--plugin MODULE_OR_FILE`` (or in the environment
variable ``STOKESFIL_PLUGINS``, ``os.pathsep``-separated, which is how sweep workers in
other processes load it too), or installed with an entry point in the group
``stokesfil.integrators`` that names such a method object or a list of them
(:mod:`.registry` loads both). docs/methods.md walks through tests/plugins/heun.py.
"""

from __future__ import annotations

import math
import time
from typing import Any, NamedTuple

import numpy as np

from ..errors import IntegrationError, ParameterError
from .base import STAT_NAMES
from .controller import FACTOR_MAX, FACTOR_MIN, REJECT_FACTOR, SAFETY
from .driver import hermite
from .ode import OdeProblem
from .peers import _record, _sample_times, integrate_peer
from .result import EventLog, Recorder, RunResult, finish, progress_bar

#: relative accuracy of the located switch time (of max(1, |t|))
EVENT_XTOL = 1e-14


class Stretch(NamedTuple):
    """What a stretch plugin's ``stretch`` returns (module docstring).

    t : where it stopped (t_end, or the switch time); y : (n,) the state there;
    switch : index of the switch that fired at t (None: t = t_end, no switch);
    t_samples : (S,) the sample times passed, t_samples[i] <= t (at t_end: t_end included;
    at a switch: only those before it); y_samples : (S, n) the states there;
    counts : the library's own counters for this stretch, any of "steps",
    "rejected_steps", "lu_decompositions" (a missing one is None in the run's stats)
    """

    t: float
    y: np.ndarray
    switch: int | None
    t_samples: np.ndarray
    y_samples: np.ndarray
    counts: dict[str, int]


#: the counters a stretch plugin may report (Stretch.counts)
STRETCH_COUNTS = ("steps", "rejected_steps", "lu_decompositions")


class _StretchRunner:
    """A stretch plugin as a runner of :func:`.peers.integrate_peer`: one ``stretch`` call
    per stretch between switches."""

    def __init__(self, method, mode, settings: dict[str, Any]):
        self.method = method
        self.mode = mode
        self.settings = settings
        self.name = method.info.name
        self.totals: dict[str, int | None] = {key: 0 for key in STRETCH_COUNTS}

    def segment(self, t0: float, y0: np.ndarray, rec: Recorder):
        """Integrate from t0 to T or the first switch; returns (t, y, switch or None)."""
        ode, alpha, t_end = self.mode.ode, self.mode.alpha, self.settings["T"]
        t_eval = _sample_times(t0, t_end, self.settings["sample_dt"], include_stop=True)
        out = self.method.stretch(ode, alpha.copy(), t0, y0.copy(), t_end, t_eval)
        if not isinstance(out, Stretch):
            raise IntegrationError(f"{self.name}: stretch must return a "
                                   f"stokesfil.integrators.plugins.Stretch, got "
                                   f"{type(out).__name__}")
        t = float(out.t)
        y = np.asarray(out.y, dtype=float)
        ts = np.asarray(out.t_samples, dtype=float).reshape(-1)
        ys = np.asarray(out.y_samples, dtype=float).reshape(ts.size, y0.size)
        if y.shape != y0.shape or not t0 <= t <= t_end or (out.switch is None and t < t_end):
            raise IntegrationError(f"{self.name}: stretch from t={t0:.6g} stopped at "
                                   f"t={t:.6g} with no switch (or a state of shape "
                                   f"{y.shape}, expected {y0.shape})")
        if out.switch is not None and ts.size and ts[-1] >= t:
            ts, ys = ts[ts < t], ys[ts < t]  # the event state is recorded after the flip
        _record(rec, ode, self.name, ts, ys, alpha)
        for key in STRETCH_COUNTS:
            value = out.counts.get(key)
            total = self.totals[key]
            self.totals[key] = None if total is None or value is None else total + int(value)
        steps = self.totals["steps"]
        if steps is not None and steps > self.settings["max_steps"]:
            raise IntegrationError(f"{self.name} stopped after {steps} steps at t={t:.6g} "
                                   f"(max_steps={self.settings['max_steps']})")
        return t, y.copy(), None if out.switch is None else int(out.switch)

    def stats(self) -> dict[str, int | None]:
        ode = self.mode.ode
        return {**self.totals, "rhs_evals": ode.rhs_evals,
                "jacobian_evals": ode.jacobian_evals, "event_location_steps": 0}


def _factor(err: float, order: int, accepted: bool) -> float:
    """The controller's step factor (:mod:`.controller`, in Python)."""
    expo = -1.0 / (order + 1.0)
    if not accepted:
        return max(FACTOR_MIN, SAFETY * err ** expo) if math.isfinite(err) else REJECT_FACTOR
    if err == 0.0:
        return FACTOR_MAX
    return min(FACTOR_MAX, max(FACTOR_MIN, SAFETY * err ** expo))


def _sample_multiples(rec: Recorder, ode: OdeProblem, alpha: np.ndarray, t0: float,
                      y0: np.ndarray, t1: float, y1: np.ndarray, sample_dt: float,
                      tiny: float, sample_evals: list[int]) -> None:
    """Record the multiples of sample_dt in (t0, t1] (to round-off ``tiny``) of one step from
    (t0, y0) to (t1, y1) in the mode alpha: y1 itself at t1, else the cubic Hermite
    interpolant of the step's end states and derivatives, as the native methods sample
    (two RHS calls per step that holds a sample, added to sample_evals[0])."""
    first = int(np.floor((t0 + tiny) / sample_dt)) + 1
    last = int(np.floor((t1 + tiny) / sample_dt))
    derivatives = None
    for k in range(first, last + 1):
        t_sample = k * sample_dt
        if abs(t_sample - t1) <= tiny:
            rec.add(t1, y1, alpha)
            continue
        if derivatives is None:
            derivatives = (ode.rhs(t0, y0, alpha), ode.rhs(t1, y1, alpha))
            sample_evals[0] += 2
        out = np.empty(y0.size)
        h = t1 - t0
        hermite(y0, derivatives[0], y1, derivatives[1], h, (t_sample - t0) / h, out)
        rec.add(t_sample, out, alpha)


def _locate(method, ode: OdeProblem, alpha, t: float, y, h: float, g_new,
            counts: dict[str, int]) -> tuple[float, int, np.ndarray]:
    """(tau, k, y(t + tau)): switch k's crossing, the earliest zero in (0, h] of the switch
    functions that crossed in the step, by Brent's method on tau -> g_k(step(y, tau))
    (trial steps from y)."""
    from scipy.optimize import brentq

    def g_at(tau: float, k: int) -> float:
        counts["event_location_steps"] += 1
        y_tau, _ = method.step(ode, alpha, t, y, tau)
        return float(ode.switch(y_tau, alpha)[k])

    xtol = EVENT_XTOL * max(1.0, abs(t + h))
    best, best_k = math.inf, -1
    for k in np.flatnonzero(g_new >= 0.0):
        tau = h if g_new[k] == 0.0 else brentq(g_at, 0.0, h, args=(int(k),), xtol=xtol,
                                               rtol=4 * np.finfo(float).eps)
        if tau < best:
            best, best_k = tau, int(k)
    counts["event_location_steps"] += 1
    y_event, _ = method.step(ode, alpha, t, y, best)
    return best, best_k, np.asarray(y_event, dtype=float)


def integrate_plugin(scene, method, settings: dict[str, Any], *, y0=None, alpha0=None,
                     progress: bool = False, stop_after_events: int | None = None,
                     on_start=None, on_running=None) -> RunResult:
    """Run a plugin method (module docstring) on a scene with resolved ``settings`` (see
    :func:`stokesfil.integrate`); the same RunResult as the native driver's. A stretch
    plugin runs as the peers run (:func:`.peers.integrate_peer`)."""
    if callable(getattr(method, "stretch", None)):
        if not settings["adaptive"]:
            raise ParameterError(f"{method.info.name} runs a library that chooses its own "
                                 "steps: it has no constant-step mode (adaptive=False)")
        ode_tolerances = (settings.get("rtol"), settings.get("atol"))

        def runner(mode, peer_settings):
            mode.ode.tolerances = ode_tolerances
            return _StretchRunner(method, mode, peer_settings)

        return integrate_peer(scene, method, settings, y0=y0, alpha0=alpha0,
                              progress=progress, stop_after_events=stop_after_events,
                              on_start=on_start, on_running=on_running,
                              runner_factory=runner)
    info = method.info
    name = info.name
    ode = OdeProblem(scene, y0, alpha0, settings["max_strain"])
    adaptive = bool(settings["adaptive"])
    ode.tolerances = (settings.get("rtol"), settings.get("atol"))
    t_end, sample_dt = settings["T"], settings["sample_dt"]
    located = settings["events"] == "located"
    h = settings["dt"] if settings["dt"] is not None else 1e-4
    y, alpha = ode.y0.copy(), ode.alpha0.copy()
    rec = Recorder(y.size, alpha.size, t_end, sample_dt)
    rec.add(0.0, y, alpha)
    events = EventLog()
    counts = {"steps": 0, "rejected_steps": 0, "event_location_steps": 0}
    error_order = info.error_order if info.error_order is not None else info.order - 1
    tiny = 1e-12 * max(1.0, abs(t_end))
    sample_evals = [0]  # RHS calls of the Hermite samples (sample_rhs_evals)
    grid_stop = 0.0  # a fixed-step run returns to its grid here after an event
    if on_start is not None:
        on_start()
    if on_running is not None:
        on_running()
    bar = progress_bar(progress, t_end, name)
    t = 0.0
    compile_seconds = ode.load_compiled()
    wall0 = time.perf_counter()
    try:
        while t < t_end - tiny:
            t_stop = min(grid_stop, t_end) if grid_stop > 0.0 else t_end
            if t >= t_stop - tiny:
                t, grid_stop = t_stop, 0.0
                continue
            last = t + h >= t_stop - tiny
            h_try = t_stop - t if last else h
            y_new, err = method.step(ode, alpha, t, y, h_try)
            y_new = np.asarray(y_new, dtype=float)
            ok = y_new.shape == y.shape and ode.admissible(y_new)
            if adaptive:
                err = math.inf if err is None else float(err)
                if not ok or not err <= 1.0:
                    counts["rejected_steps"] += 1
                    h = h_try * _factor(err if ok else math.inf, error_order, False)
                    if h < 1e-14 * max(1.0, t):
                        raise IntegrationError(f"{name}: step size underflow at t={t:.6g}")
                    continue
                h_next = h_try * _factor(err, error_order, True)
                h = max(h, h_next) if last else h_next
            elif not ok:
                why = ode.failure_reason(y_new) if y_new.shape == y.shape else \
                    f"step returned shape {y_new.shape}, expected {y.shape}"
                raise IntegrationError(f"{name} diverged at t={t + h_try:.6g}: {why}")
            counts["steps"] += 1
            if counts["steps"] > settings["max_steps"]:
                raise IntegrationError(f"{name} stopped after {counts['steps']} steps at "
                                       f"t={t:.6g} (max_steps={settings['max_steps']})")
            g_new = ode.switch(y_new, alpha)
            if np.any(g_new >= 0.0):
                if located:
                    tau, fired, y_event = _locate(method, ode, alpha, t, y, h_try, g_new,
                                                  counts)
                    if not adaptive and tau < h_try:
                        grid_stop = t + h_try
                    t_next, y_next = t + tau, y_event
                else:
                    t_next, y_next = (t_stop if last else t + h_try), y_new
                    fired = int(np.argmax(g_new))
                # the multiples before the switch, from the part of the step before it
                _sample_multiples(rec, ode, alpha, t, y, t_next, y_next, sample_dt, tiny,
                                  sample_evals)
                t, y = t_next, y_next
                events.flip(alpha, ode.flip(alpha.copy(), y, fired), t)
                rec.add(t, y, alpha)
                if bar is not None:
                    bar.update(t - bar.n)
                if stop_after_events is not None and len(events) >= stop_after_events:
                    break
                continue
            t_next = t_stop if last else t + h_try
            _sample_multiples(rec, ode, alpha, t, y, t_next, y_new, sample_dt, tiny,
                              sample_evals)
            t, y = t_next, y_new
            if bar is not None and t - bar.n > 0.01 * t_end:
                bar.update(t - bar.n)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    if t >= t_end - tiny:  # the state at T is the last sample
        rec.add_end(t_end, y, alpha)
    stats: dict[str, Any] = {key: 0 for key in STAT_NAMES}
    stats.update(counts, rhs_evals=ode.rhs_evals - sample_evals[0],
                 jacobian_evals=ode.jacobian_evals, lu_decompositions=None,
                 sample_rhs_evals=sample_evals[0])
    stats["event_function_evals"] = ode.switch_evals
    return finish(scene, name, settings, rec, events, stats, wall, min(t, t_end), y, alpha,
                  compile_seconds)
