"""The driver: time loop, switch events, step-size control, sampling, divergence checks.

The inner loop (:func:`run_segment`) is compiled and calls the method's compiled ``step``
(the contract of :mod:`stokesfil.integrators.base`); it returns to Python only at a switch
event, at the end time, after ``chunk_steps`` steps (progress) or on failure, so even forward
Euler's 10^6 steps run without Python in the loop.

Switch events (MODEL.md section 5) follow one of two policies:

``located`` (default)
    The crossing g_k = 0 is found inside the step by the Illinois variant of regula falsi on
    tau -> g_k(step(y_prev, tau)), using the method's own step map, so the event time is
    located to round-off of the discrete solution. The step is split there, alpha flipped,
    and integration restarts from the event (for fixed-step methods the remainder of the step
    brings the grid back). Each method keeps its order across switches.
``step-end``
    The paper's policy: the switch is checked after each step and alpha flipped at the step
    end. It caps every method at first order.

Work counts: ``steps`` counts every step the method took, so a located event in a fixed-step
run adds two to T/dt (the crossing step, which is then redone, the step that lands on the
event, and the remainder back to the grid, in place of one grid step); the extra steps of
the root search are in ``event_location_steps``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from ..errors import IntegrationError, ParameterError, check_range
from ..model.scene import Scene
from ..model.system import PlanarSystem, make_system_work, max_strain, switch_functions
from .base import EVENT_STEPS, N_STATS, REJECTED, STAT_NAMES, STEPS
from .native import NATIVE_IDS, native_step
from .rosenbrock import invalidate_jacobian

# run_segment status codes
DONE, EVENT, CHUNK, DIVERGED, STEP_UNDERFLOW, BUFFER_FULL = range(6)
EVENT_POLICIES = ("located", "step-end")
#: positions beyond this many filament lengths from the origin mean the run blew up
POSITION_BOUND = 50.0
#: default bound on segment strain: an explicit method just past its stability limit does
#: not blow up, its unstable mode saturates with 3-35 % strain (reports/stability.md), while
#: stable runs at the paper's parameters stay below 1 %
MAX_STRAIN = 0.05


@njit(cache=True)
def _state_ok(y, bound):
    for i in range(y.shape[0]):
        v = y[i]
        if not (abs(v) <= bound):  # also catches NaN
            return False
    return True


@njit(cache=True)
def run_segment(method_id, system, work, mwork, alpha, t, y, t_stop, h, adaptive, tols,
                error_order, chunk_steps, stats, y_prev, y_new, g_new, sample_dt, samples_t,
                samples_y, samples_alpha, n_samples, h_min, strain_bound):
    """Advance y (in place) from t towards t_stop.

    Returns (status, t, h, t_prev, h_taken). On EVENT, y holds the state after the crossing
    step, y_prev the state before it (at t_prev), h_taken its size and g_new the switch
    functions after it. Samples are taken at the first step end at or after each multiple of
    sample_dt.
    """
    n_taken = 0
    t_prev = t
    h_taken = 0.0
    tiny = 1e-12 * max(1.0, abs(t_stop))
    expo = -1.0 / (error_order + 1.0)
    while True:
        if t >= t_stop - tiny:
            return DONE, t_stop, h, t_prev, h_taken
        if n_taken >= chunk_steps:
            return CHUNK, t, h, t_prev, h_taken
        h_try = h
        last = False
        if t + h_try >= t_stop - tiny:
            h_try = t_stop - t
            last = True
        if not adaptive and mwork.memo.shape[0] > 0:
            mwork.memo[0] = 0.0  # no error estimate to catch a stale A: form it every step
        err = native_step(method_id, system, work, mwork, alpha, t, y, h_try, tols, y_new,
                          stats)
        ok = _state_ok(y_new, POSITION_BOUND) and max_strain(system, y_new) <= strain_bound
        if adaptive:
            if not ok or not (err <= 1.0):
                stats[REJECTED] += 1
                if mwork.memo[1] > 0.0:  # a reused Jacobian may be why: form a fresh one
                    mwork.memo[0] = 0.0
                if ok and err < np.inf:
                    fac = max(0.2, 0.9 * err ** expo)
                else:
                    fac = 0.25
                h = h_try * fac
                if h < h_min:
                    return STEP_UNDERFLOW, t, h, t, h_try
                continue
            fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** expo))
            if 1.0 <= fac <= 1.2:
                fac = 1.0  # hold h for small gains, so a linearly implicit method keeps its LU
            if not last:
                h = h_try * fac
            else:
                h = max(h, h_try * fac)
        elif not ok:
            return DIVERGED, t, h, t, h_try
        stats[STEPS] += 1
        n_taken += 1
        for i in range(y.shape[0]):
            y_prev[i] = y[i]
            y[i] = y_new[i]
        t_prev = t
        h_taken = h_try
        t = t_stop if last else t + h_try
        switch_functions(system, alpha, y, g_new)
        for k in range(g_new.shape[0]):
            if g_new[k] >= 0.0:
                return EVENT, t, h, t_prev, h_taken
        # sampling
        ns = n_samples[0]
        if ns < samples_t.shape[0]:
            if t >= n_samples[1] * sample_dt - tiny:
                samples_t[ns] = t
                samples_y[ns, :] = y
                samples_alpha[ns, :] = alpha
                n_samples[0] = ns + 1
                n_samples[1] = int(np.floor(t / sample_dt + 1e-9)) + 1
        else:
            return BUFFER_FULL, t, h, t_prev, h_taken


@njit(cache=True)
def trial_switch(method_id, system, work, mwork, alpha, t, y, h, tols, y_out, stats, g):
    """One step of size h from y, then the switch functions at its end (event location).

    The kept Jacobian is dropped first, so every trial from y uses A formed at y: g(tau) is
    then one smooth function of tau, and the root search converges to round-off.
    """
    invalidate_jacobian(mwork)
    native_step(method_id, system, work, mwork, alpha, t, y, h, tols, y_out, stats)
    stats[EVENT_STEPS] += 1
    switch_functions(system, alpha, y_out, g)


@dataclass
class RunResult:
    """A finished run: samples, exact switch events, work counts and timing.

    t : (S,) sample times; y : (S, n) states; alpha : (S, F) switch states
    event_t, event_filament, event_alpha : (E,) time, filament index and the new alpha of
    every switch (alpha -> +1 is a left-side switch, at theta_L)
    """

    scene: Scene
    integrator: str
    settings: dict[str, Any]
    t: np.ndarray
    y: np.ndarray
    alpha: np.ndarray
    event_t: np.ndarray
    event_filament: np.ndarray
    event_alpha: np.ndarray
    stats: dict[str, int]
    wall_seconds: float
    t_end: float
    y_end: np.ndarray
    alpha_end: np.ndarray
    extra: dict[str, Any] = field(default_factory=dict)


class _Recorder:
    """Growable sample buffers shared with the compiled loop."""

    def __init__(self, n_dof: int, n_fil: int, t_end: float, sample_dt: float):
        cap = min(int(math.ceil(t_end / sample_dt)) + 64, 1 << 16)  # grows on demand
        self.t = np.empty(cap)
        self.y = np.empty((cap, n_dof))
        self.alpha = np.empty((cap, n_fil))
        self.count = np.zeros(2, dtype=np.int64)  # [samples written, next sample index]
        self.sample_dt = sample_dt

    def add(self, t: float, y: np.ndarray, alpha: np.ndarray) -> None:
        if self.count[0] >= self.t.size:
            self.grow()
        i = self.count[0]
        self.t[i], self.y[i], self.alpha[i] = t, y, alpha
        self.count[0] += 1

    def grow(self) -> None:
        extra = max(1024, self.t.size // 2)
        self.t = np.concatenate([self.t, np.empty(extra)])
        self.y = np.concatenate([self.y, np.empty((extra, self.y.shape[1]))])
        self.alpha = np.concatenate([self.alpha, np.empty((extra, self.alpha.shape[1]))])

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.count[0]
        return self.t[:n].copy(), self.y[:n].copy(), self.alpha[:n].copy()


def _illinois(g_of_tau, g_lo: float, g_hi: float, h: float, t_scale: float):
    """Root of g on (0, h] with g(0) = g_lo < 0 <= g_hi = g(h), by Illinois regula falsi.

    Returns (tau, g(tau)) with |g| at round-off, or the bracket end when the bracket width
    reaches round-off of the time.
    """
    lo, hi = 0.0, h
    best_tau, best_g = hi, g_hi
    side = 0
    width_tol = 4.0 * np.finfo(float).eps * max(t_scale, 1.0)
    for _ in range(100):
        if hi - lo <= width_tol or best_g == 0.0 or abs(best_g) < 1e-15:
            break
        tau = hi - g_hi * (hi - lo) / (g_hi - g_lo)
        if not (lo < tau < hi):
            tau = 0.5 * (lo + hi)
        g = g_of_tau(tau)
        if abs(g) < abs(best_g) or (abs(g) == abs(best_g) and g >= 0):
            best_tau, best_g = tau, g
        if g >= 0.0:
            hi, g_hi = tau, g
            if side == 1:
                g_lo *= 0.5
            side = 1
        else:
            lo, g_lo = tau, g
            if side == -1:
                g_hi *= 0.5
            side = -1
    return best_tau, best_g


def get_method(name: str):
    from . import registry

    return registry.get(name)


def integrate(
    scene: Scene,
    method: str = "euler",
    t_end: float = 20.0,
    *,
    dt: float | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    events: str = "located",
    sample_dt: float = 2e-3,
    y0: np.ndarray | None = None,
    alpha0: np.ndarray | None = None,
    max_steps: int = 50_000_000,
    progress: bool = False,
    stop_after_events: int | None = None,
    adaptive: bool | None = None,
    max_strain: float = MAX_STRAIN,
) -> RunResult:
    """Integrate a scene from t = 0 to t_end with a registered method.

    dt : step (fixed-step methods) or first step (adaptive); default the method's own
    rtol, atol : tolerances of adaptive methods (atol defaults to rtol; positions are O(l))
    events : "located" or "step-end" (module docstring)
    sample_dt : sampling interval of the stored trajectory
    stop_after_events : stop right after this many switch events (used by studies)
    adaptive : False runs an adaptive method at the constant step dt (the step-size
        controller is separate from the method, as in diffrax); None uses the method's own
    max_strain : a step whose segment strain exceeds this is unstable (rejected by adaptive
        methods, an IntegrationError for fixed-step ones)
    """
    info = get_method(method).info
    if info.kind != "native":
        from .peers import integrate_peer

        return integrate_peer(scene, method, t_end, dt=dt, rtol=rtol, atol=atol,
                              events=events, sample_dt=sample_dt, y0=y0, alpha0=alpha0,
                              progress=progress, stop_after_events=stop_after_events)
    settings = resolve_settings(info, t_end, dt, rtol, atol, events, sample_dt)
    if adaptive is not None:
        if adaptive and not info.adaptive:
            raise ParameterError(f"{info.name} has no error estimate: it cannot adapt its step")
        settings["adaptive"] = bool(adaptive)
    settings["max_strain"] = check_range("max_strain", max_strain, 0.0)
    system = scene.system()
    y_start, a_start = scene.initial_state()
    y = np.array(y_start if y0 is None else y0, dtype=float)
    alpha = np.array(a_start if alpha0 is None else alpha0, dtype=float)
    return _integrate_native(scene, system, get_method(method), y, alpha, settings,
                             max_steps, progress, stop_after_events)


def resolve_settings(info, t_end, dt, rtol, atol, events, sample_dt) -> dict[str, Any]:
    """Validate and fill in the run settings (one-line ParameterError on bad input)."""
    t_end = check_range("T", t_end, 0.0)
    if events not in EVENT_POLICIES:
        raise ParameterError(f"events must be one of {EVENT_POLICIES}, got {events!r}")
    dt = info.default_dt if dt is None else check_range("dt", dt, 0.0, 1.0)
    settings: dict[str, Any] = {"T": t_end, "dt": dt, "events": events,
                                "sample_dt": check_range("sample_dt", sample_dt, 0.0)}
    if info.adaptive:
        rtol = info.default_rtol if rtol is None else check_range("rtol", rtol, 0.0, 1.0)
        atol = rtol if atol is None else check_range("atol", atol, 0.0, 1.0)
        settings.update(rtol=rtol, atol=atol)
    return settings


def _integrate_native(scene, system: PlanarSystem, method, y, alpha, settings, max_steps,
                      progress, stop_after_events) -> RunResult:
    info = method.info
    t_end, h, policy = settings["T"], settings["dt"], settings["events"]
    adaptive = settings.get("adaptive", info.adaptive)
    work = make_system_work(system)
    mwork = method.make_workspace(system)
    tols = np.array([settings.get("rtol", 0.0), settings.get("atol", 0.0)])
    stats = np.zeros(N_STATS, dtype=np.int64)
    n = y.size
    y_prev, y_new, y_trial = np.empty(n), np.empty(n), np.empty(n)
    g_new = np.empty(system.n_filaments)
    g_prev = np.empty(system.n_filaments)
    g_trial = np.empty(system.n_filaments)
    rec = _Recorder(n, system.n_filaments, t_end, settings["sample_dt"])
    rec.add(0.0, y, alpha)
    rec.count[1] = 1
    ev_t: list[float] = []
    ev_k: list[int] = []
    ev_a: list[float] = []
    switch_functions(system, alpha, y, g_prev)
    if np.any(g_prev >= 0):
        k = int(np.argmax(g_prev))
        raise ParameterError(
            f"filament {k + 1} starts beyond its switch target (base angle past theta_"
            f"{'right' if alpha[k] > 0 else 'left'} for alpha={alpha[k]:+.0f})"
        )
    method_id = NATIVE_IDS[info.name]
    chunk = 20000 if adaptive else 200000
    h_min = 1e-14 * max(1.0, t_end)
    t = 0.0
    grid_stop = None  # fixed-step methods return to their grid after a located event
    # Adaptive methods: the beat right after a switch is much faster than just before it, so
    # the step that worked right after the previous switch starts the next one (instead of
    # the pre-switch step, which the controller would reject several times)
    post_event_h = None
    after_event = False
    bar = _progress_bar(progress, t_end, info.name)
    wall0 = time.perf_counter()
    while t < t_end:
        stop = t_end if grid_stop is None else min(grid_stop, t_end)
        status, t, h_next, t_prev, h_taken = run_segment(
            method_id, system, work, mwork, alpha, t, y, stop, h, adaptive, tols,
            float(info.error_order or info.order), 1 if after_event else chunk, stats,
            y_prev, y_new, g_new, settings["sample_dt"], rec.t, rec.y, rec.alpha, rec.count,
            h_min, settings.get("max_strain", MAX_STRAIN),
        )
        if after_event and status in (CHUNK, EVENT, DONE) and h_taken > 0.0:
            post_event_h = h_taken
        after_event = False
        if adaptive:
            h = h_next
        if bar is not None:
            bar.update(t - bar.n)
        if status == DONE:
            if grid_stop is not None and t < t_end:
                grid_stop = None
                continue
            break
        if status == CHUNK:
            if stats[STEPS] > max_steps:
                raise IntegrationError(
                    f"{info.name} stopped after {stats[STEPS]} steps at t={t:.6g} "
                    f"(max_steps={max_steps})"
                )
            continue
        if status == BUFFER_FULL:
            rec.grow()
            continue
        if status in (DIVERGED, STEP_UNDERFLOW):
            raise divergence_error(info, system, alpha, y_new, t, stats[STEPS], h_taken, status,
                                   settings.get("max_strain", MAX_STRAIN))
        # a switch event
        triggered = np.flatnonzero(g_new >= 0.0)
        if policy == "step-end":
            t_event = t
        else:
            switch_functions(system, alpha, y_prev, g_prev)

            def g_of_tau(tau, k, t_prev=t_prev):
                trial_switch(method_id, system, work, mwork, alpha, t_prev, y_prev, tau, tols,
                             y_trial, stats, g_trial)
                return g_trial[k]

            # the earliest crossing among the filaments that crossed in this step
            best_tau, best_k = min(
                (_illinois(lambda tau, k=k: g_of_tau(tau, k), g_prev[k], g_new[k], h_taken,
                           abs(t))[0], int(k))
                for k in triggered
            )
            trial_switch(method_id, system, work, mwork, alpha, t_prev, y_prev, best_tau, tols,
                         y, stats, g_trial)
            stats[STEPS] += 1
            t_event = t_prev + best_tau
            # flip every filament that has reached its target at the event (round-off)
            triggered = np.flatnonzero(g_trial >= -1e-12)
            if best_k not in triggered:
                triggered = np.append(triggered, best_k)
            if not adaptive and best_tau < h_taken:
                grid_stop = t_prev + h_taken
            t = t_event
        invalidate_jacobian(mwork)
        if adaptive:
            after_event = True
            if post_event_h is not None:
                h = min(h, post_event_h)
        for k in triggered:
            alpha[k] = -alpha[k]
            ev_t.append(t_event)
            ev_k.append(int(k))
            ev_a.append(float(alpha[k]))
        rec.add(t_event, y, alpha)
        if stop_after_events is not None and len(ev_t) >= stop_after_events:
            break
    wall = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    ts, ys, als = rec.arrays()
    return RunResult(
        scene=scene, integrator=info.name, settings=settings, t=ts, y=ys, alpha=als,
        event_t=np.array(ev_t), event_filament=np.array(ev_k, dtype=int),
        event_alpha=np.array(ev_a), stats=dict(zip(STAT_NAMES, map(int, stats), strict=True)),
        wall_seconds=wall, t_end=t, y_end=y.copy(), alpha_end=alpha.copy(),
    )


def divergence_error(info, system, alpha, y_bad, t, steps, h, status,
                     strain_bound: float = MAX_STRAIN) -> IntegrationError:
    """The error a failed run raises: method, dt, time, step, why, and the stability estimate.

    y_bad is the state the failed step produced.
    """
    from ..stability_estimate import spectral_dt_limit

    try:
        limit = spectral_dt_limit(system, alpha, None, info)
        hint = f"; spectral estimate of the stable limit at t=0: dt <= {limit:.3g}" if limit \
            else ""
    except Exception:  # the estimate is advice only
        hint = ""
    if status == STEP_UNDERFLOW:
        return IntegrationError(
            f"{info.name} failed at t={t:.6g} (step {steps}): step size fell below {h:.3g} "
            f"without meeting the tolerance"
        )
    strain = max_strain(system, y_bad)
    if _state_ok(y_bad, POSITION_BOUND) and np.isfinite(strain):
        why = f"segment strain reached {strain:.3g} (> max_strain={strain_bound:g})"
    else:
        why = f"the state left |r| < {POSITION_BOUND:g} or stopped being finite"
    return IntegrationError(
        f"{info.name} diverged at t={t:.6g} (step {steps}) with dt={h:.3g}: {why}{hint}"
    )


def _progress_bar(enabled: bool, total: float, name: str):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"{name}", unit="T", bar_format="{l_bar}{bar}| t={n:.2f}/"
                "{total:.2f} [{elapsed}<{remaining}]")
