"""The driver: time loop, switch events, step-size control, sampling, divergence checks.

The inner loop (:func:`run_segment`) is compiled and calls the method's compiled ``step``
(the contract of :mod:`stokesfil.integrators.base`) and handles the switch events itself
(root search, flips, the event log); it returns to Python only at the end time, after
``chunk_steps`` steps, to grow a buffer, or on failure, so neither forward Euler's 10^6
steps nor a pair's 1,500 switch events run Python in the loop (event handling in Python
cost 12 % of a bdf pair run, reports/benchmarks.md). The chunk is sized to about
``CHUNK_SECONDS`` of work (first from :func:`step_seconds_estimate`, then from the measured
time per step), so the progress bar moves and Ctrl-C is honoured between chunks whatever
N; steps too costly for that (a Jacobian at N = 2000) run in a worker thread (the loop
releases the GIL) while the main thread waits for the interrupt.

Switch events (docs/model.md §5) follow one of two policies:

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

import sys
import threading
import time

import numba
import numpy as np
from numba import njit
from numba.extending import overload

from .. import (
    _numba_cache,  # installs the cache locator before the njit below
    problem,
)
from ..errors import IntegrationError, ParameterError
from ..kernels.arrays import copy_row
from ..problem import direct_implementation
from .base import (
    EVENT_STEPS,
    N_STATS,
    REJECTED,
    SAMPLE_RHS_EVALS,
    STAT_NAMES,
    STEPS,
    drop_jacobian,
    freeze_jacobian,
    keeps_lu,
    restart_history,
)
from .controller import factor_after_accept, factor_after_reject
from .native import (
    after_accept,
    after_reject,
    has_dense_output,
    method_has_dense_output,
    native_step,
    step_dense_output,
)
from .result import EventLog, Recorder, RunResult, finish, progress_bar, start_state

#: switches within this of their target at a located event flip together (round-off of g)
EVENT_TOGETHER = 1e-12
#: ... and so do switches that crossed in the same step and reach their target within
#: EVENT_WINDOW * max(1, t) after the event (1e-11 t: a flip that early moves the state by
#: |dr/dt| x 2e-10 <~ 2e-8 l at t = 20, far below any tolerance in use)
EVENT_WINDOW = 1e-11
# run_segment status codes
DONE, EVENTS_DONE, CHUNK, DIVERGED, STEP_UNDERFLOW, BUFFER_FULL = range(6)

#: wall-clock seconds of work in one compiled chunk: Python regains control (Ctrl-C, the
#: progress bar) at least this often
CHUNK_SECONDS = 0.25
MAX_CHUNK_STEPS = 200_000
#: a step estimated to cost more than this runs in a worker thread, so that Ctrl-C is
#: honoured while it computes
THREAD_STEP_SECONDS = 0.05
#: a run whose own estimate exceeds this many seconds is announced before it starts
COST_WARNING_SECONDS = 300.0
#: explicit methods are checked against the spectral stability estimate up to this many
#: unknowns (an eigenvalue problem of that size takes about a second)
SPECTRAL_CHECK_MAX_UNKNOWNS = 800


def step_seconds_estimate(n_unknowns: int, n_stages: int, needs_jacobian: bool) -> float:
    """A deliberately high estimate of the seconds one step takes, from the unknowns n.

    An RHS evaluation is O(n^2) (0.026 s at n = 4000 on the 2-core development machine, so
    ~2e-9 n^2 s), forming the Jacobian M J_f is O(n^3) (56 s at n = 4000, ~1e-9 n^3 s).
    """
    n = float(n_unknowns)
    return 2e-9 * n * n * max(1, n_stages) + (1e-9 * n ** 3 if needs_jacobian else 0.0)


def chunk_steps_for(seconds_per_step: float) -> int:
    """Steps in one compiled chunk of about CHUNK_SECONDS, in [1, MAX_CHUNK_STEPS]."""
    if not seconds_per_step > 0.0:
        return MAX_CHUNK_STEPS
    return int(min(MAX_CHUNK_STEPS, max(1.0, CHUNK_SECONDS / seconds_per_step)))


#: name of the thread that runs a costly compiled call (the CLI looks for it on Ctrl-C)
WORKER_THREAD_NAME = "stokesfil-step"


def _call_in_worker(fn, *args):
    """fn(*args) in a daemon thread while this (main) thread waits in short, interruptible
    joins: a KeyboardInterrupt arrives here at once; the worker finishes its call and ends."""
    box: dict = {}

    def target() -> None:
        try:
            box["value"] = fn(*args)
        except BaseException as exc:  # handed to the caller
            box["error"] = exc

    worker = threading.Thread(target=target, daemon=True, name=WORKER_THREAD_NAME)
    worker.start()
    while worker.is_alive():
        worker.join(0.05)
    if "error" in box:
        raise box["error"]
    return box["value"]


def _with_threads(threads: int, fn, *args):
    """fn(*args) with numba's thread count set to ``threads`` in this thread (numba's count
    is per thread; 0: leave it) for a threaded mobility product."""
    if threads:
        numba.set_num_threads(threads)
    return fn(*args)


@njit(cache=True, inline="always")
def next_step_size(h, h_try, factor, last):
    """The step after an accepted step h_try (h: the step planned before it); a step cut
    short to land on the stop time does not shrink the next one."""
    if not last:
        return h_try * factor
    return max(h, h_try * factor)


@njit(cache=True, nogil=True, inline="always")
def trial_switch(system, work, method_work, alpha, t, y, h, tols, y_out, stats, g):
    """One step of size h from y, then the switch functions at its end (event location).

    Every trial from y uses the A of the crossing step (frozen, not re-formed: for a method
    that forms A at every step start that is A(y) itself), so g(tau) is one smooth function
    of tau and the root search converges to round-off; only the LU is redone per trial.
    """
    freeze_jacobian(method_work, True)
    native_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats)
    freeze_jacobian(method_work, False)
    stats[EVENT_STEPS] += 1
    problem.switch_functions(system, alpha, y_out, g)


@njit(cache=True, nogil=True, inline="always")
def illinois_root(system, work, method_work, alpha, t_prev, y_prev, tols, stats,
                  k, g_lo, g_hi, h, t_scale, y_trial, g_trial):
    """Root of tau -> g_k(step(y_prev, tau)) on (0, h], with g(0) = g_lo < 0 <= g_hi = g(h),
    by the Illinois variant of regula falsi.

    Returns tau with |g| at round-off, or the bracket end when the bracket width reaches
    round-off of the time.
    """
    lo, hi = 0.0, h
    best_tau, best_g = hi, g_hi
    side = 0
    width_tol = 4.0 * np.finfo(np.float64).eps * max(t_scale, 1.0)
    for _ in range(100):
        if hi - lo <= width_tol or best_g == 0.0 or abs(best_g) < 1e-15:
            break
        tau = hi - g_hi * (hi - lo) / (g_hi - g_lo)
        if not (lo < tau < hi):
            tau = 0.5 * (lo + hi)
        trial_switch(system, work, method_work, alpha, t_prev, y_prev, tau, tols,
                     y_trial, stats, g_trial)
        g = g_trial[k]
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
    return best_tau


@njit(cache=True, nogil=True, inline="always")
def locate_event(system, work, method_work, alpha, t_prev, y_prev, h_taken, tols,
                 stats, y, g_new, g_prev, g_trial, y_trial, flips):
    """The earliest switch crossing in the step from (t_prev, y_prev) of size h_taken that
    ended in y with switch functions g_new (some >= 0). Leaves the event state in y and
    marks in flips (int64 (F,), 1 = flip) the switches that flip there; returns the
    crossing's offset tau from t_prev.

    The switch the secant puts first is searched; only a switch that is still beyond its
    target (by more than round-off) at that root can have crossed earlier, and is searched
    next: switches crossing together (an in-phase pair) need one search, not one each. At
    the event every switch within round-off of its target flips, and so does one that
    crossed in this step and reaches its target within EVENT_WINDOW of the event (an
    in-phase pair's second switch would otherwise be an event of its own a round-off time
    later, with its own root search and restart).
    """
    nsw = g_new.shape[0]
    problem.switch_functions(system, alpha, y_prev, g_prev)
    best_k = -1
    best_frac = np.inf
    for k in range(nsw):
        if g_new[k] >= 0.0:
            frac = g_prev[k] / (g_prev[k] - g_new[k])
            if frac < best_frac:
                best_frac, best_k = frac, k
    hi_tau, g_hi = h_taken, g_new[best_k]
    t_scale = abs(t_prev + h_taken)
    while True:
        best_tau = illinois_root(system, work, method_work, alpha, t_prev, y_prev,
                                 tols, stats, best_k, g_prev[best_k], g_hi, hi_tau, t_scale,
                                 y_trial, g_trial)
        trial_switch(system, work, method_work, alpha, t_prev, y_prev, best_tau,
                     tols, y, stats, g_trial)
        earlier = -1
        for k in range(nsw):
            if g_new[k] >= 0.0 and k != best_k and g_trial[k] > EVENT_TOGETHER:
                earlier = k
                break
        if earlier < 0:
            break
        best_k = earlier
        hi_tau, g_hi = best_tau, g_trial[best_k]
    window = EVENT_WINDOW * max(1.0, abs(t_prev + best_tau))
    for k in range(nsw):
        slack = 0.0
        if g_new[k] >= 0.0:
            slack = max((g_new[k] - g_prev[k]) / h_taken, 0.0) * window
        flips[k] = 1 if (g_trial[k] >= -max(EVENT_TOGETHER, slack) or k == best_k) else 0
    return best_tau


@njit(cache=True, nogil=True, inline="always")
def record_sample(samples_t, samples_y, samples_alpha, n_samples, t, y, alpha):
    """Append (t, y, alpha) to the sample buffers (the caller checked there is room); every
    compiled loop's way of recording (the native driver's and the compiled peers')."""
    ns = n_samples[0]
    samples_t[ns] = t
    copy_row(samples_y, ns, y)
    copy_row(samples_alpha, ns, alpha)
    n_samples[0] = ns + 1


@njit(cache=True, nogil=True, inline="always")
def flip_and_log(alpha, k, t, events_t, events_switch, events_alpha, n_events):
    """Flip switch k (alpha_k -> -alpha_k) at time t and append the event to the event
    buffers (the caller checked there is room)."""
    alpha[k] = -alpha[k]
    i = n_events[0]
    events_t[i] = t
    events_switch[i] = k
    events_alpha[i] = alpha[k]
    n_events[0] = i + 1


@njit(cache=True, nogil=True, inline="always")
def hermite(y0, f0, y1, f1, h, theta, out):
    """out (n,) <- the cubic Hermite interpolant at t0 + theta h of the step of size h from
    (y0, f0 = y'(t0)) to (y1, f1 = y'(t0 + h)), 0 <= theta <= 1 (error O(h^4))."""
    t2 = theta * theta
    t3 = t2 * theta
    w_y0 = 2.0 * t3 - 3.0 * t2 + 1.0
    w_y1 = 3.0 * t2 - 2.0 * t3
    w_f0 = h * (t3 - 2.0 * t2 + theta)
    w_f1 = h * (t3 - t2)
    for i in range(out.shape[0]):
        out[i] = w_y0 * y0[i] + w_y1 * y1[i] + w_f0 * f0[i] + w_f1 * f1[i]


#: event_state field: 1 when derivs[0] (sample_step) holds y'(t) of the current state
DERIV_VALID = 3
N_EVENT_STATE = 4


@njit(cache=True)
def _sample_dense_output(system, work, method_work, alpha, t_prev, y_prev, t, y, s, row,
                         derivs, event_state, stats, have_ends):
    """row <- the method's continuous extension of its step at s (t_prev < s < t)."""
    step_dense_output(method_work, s - t_prev, row)
    return have_ends


@njit(cache=True)
def _sample_hermite(system, work, method_work, alpha, t_prev, y_prev, t, y, s, row,
                    derivs, event_state, stats, have_ends):
    """row <- the cubic Hermite interpolant of the step at s (t_prev < s < t), with the
    end derivatives in derivs (formed here unless have_ends; the start's is reused when
    event_state[DERIV_VALID]); returns True (the ends are formed)."""
    if not have_ends:
        if event_state[DERIV_VALID] == 0.0:
            problem.rhs(system, work, alpha, y_prev, derivs[0])
            stats[SAMPLE_RHS_EVALS] += 1
        problem.rhs(system, work, alpha, y, derivs[1])
        stats[SAMPLE_RHS_EVALS] += 1
    hermite(y_prev, derivs[0], y, derivs[1], t - t_prev, (s - t_prev) / (t - t_prev), row)
    return True


def sample_inside_step(system, work, method_work, alpha, t_prev, y_prev, t, y, s, row,
                       derivs, event_state, stats, have_ends):
    """A sample at s inside the step (row, the new have_ends): from the method's continuous
    extension when it has one, else from the cubic Hermite interpolant. Compiled callers
    get only the branch of their method (the overload below picks it by the scratch type):
    a BDF loop compiles no Hermite sampling and its RHS calls."""
    sample = _sample_dense_output if has_dense_output(method_work) else _sample_hermite
    return sample(system, work, method_work, alpha, t_prev, y_prev, t, y, s, row, derivs,
                  event_state, stats, have_ends)


@overload(sample_inside_step, strict=False)
def _sample_inside_step(system, work, method_work, alpha, t_prev, y_prev, t, y, s, row,
                        derivs, event_state, stats, have_ends):
    sample = (_sample_dense_output if method_has_dense_output(method_work)
              else _sample_hermite)
    return direct_implementation(
        sample, lambda system, work, method_work, alpha, t_prev, y_prev, t, y, s, row, derivs,
        event_state, stats, have_ends: sample(system, work, method_work, alpha, t_prev, y_prev,
                                              t, y, s, row, derivs, event_state, stats,
                                              have_ends))


@njit(cache=True, nogil=True, inline="always")
def sample_step(system, work, method_work, alpha, t_prev, y_prev, t, y, t_end, sample_dt,
                tiny, samples_t, samples_y, samples_alpha, n_samples, derivs, event_state,
                stats):
    """Record the samples at the multiples k sample_dt in (t_prev, t] (to tiny) of the step
    from (t_prev, y_prev) to (t, y), taken with the mode alpha; n_samples[1] is the next k.

    A multiple within tiny of t takes the state y; one inside the step the method's
    continuous extension (:func:`.native.step_dense_output`) or, for a method without one,
    the cubic Hermite interpolant :func:`hermite` of the step's ends, with the derivatives
    y' = F(y, alpha) there (derivs (2, n): [start, end]; the end's carries to the next step
    as its start, event_state[DERIV_VALID], so a run whose steps each hold a sample
    evaluates one RHS per step for it, counted in stats[SAMPLE_RHS_EVALS]). Sample times
    past t_end (round-off of k sample_dt) are recorded as t_end. The caller checked that
    the buffers have room for every multiple in the step.
    """
    k = n_samples[1]
    s = k * sample_dt
    have_ends = False
    while s <= t + tiny:
        ns = n_samples[0]
        row = samples_y[ns]
        if s >= t - tiny:
            for i in range(y.shape[0]):
                row[i] = y[i]
        else:
            have_ends = sample_inside_step(system, work, method_work, alpha, t_prev, y_prev,
                                           t, y, s, row, derivs, event_state, stats,
                                           have_ends)
        samples_t[ns] = min(s, t_end)
        copy_row(samples_alpha, ns, alpha)
        n_samples[0] = ns + 1
        k += 1
        s = k * sample_dt
    n_samples[1] = k
    if have_ends:
        for i in range(y.shape[0]):
            derivs[0, i] = derivs[1, i]
        event_state[DERIV_VALID] = 1.0
    else:
        event_state[DERIV_VALID] = 0.0  # derivs[0] is of an earlier state


@njit(cache=True, nogil=True)
def run_segment(system, work, method_work, alpha, t, y, t_end, h, adaptive, tols,
                error_order, chunk_steps, stats, y_prev, y_new, g_new, sample_dt, samples_t,
                samples_y, samples_alpha, n_samples, h_min, strain_bound, step_end_events,
                events_t, events_switch, events_alpha, n_events, max_events, scratch,
                flips, event_state):
    """Advance y (in place) from t towards t_end, switch events included.

    Returns (status, t, h, h_taken): DONE at t_end, CHUNK after chunk_steps steps,
    EVENTS_DONE once max_events (> 0) switch events are logged, BUFFER_FULL when the
    sample or event buffers need to grow (before a step, so nothing is lost), DIVERGED /
    STEP_UNDERFLOW on failure (y_new then holds the refused state, h_taken its step).
    Samples are taken at every multiple of sample_dt (:func:`sample_step`: from the step
    that holds it, inside a step by the method's continuous extension or a cubic Hermite
    interpolant) and at every event (the state there, with the new alpha); a multiple in a
    step that crosses a switch is taken from the part of the step before the event. The
    caller records t = 0 and t_end. At a switch event (g_k >= 0 after a step) the
    crossing is located inside the step (:func:`locate_event`; with step_end_events, the
    paper's policy, at the step end), the switches flip, the event and a sample are logged
    (events_* buffers, n_events[0] of them), A and any multistep history are dropped (A
    depends on alpha, and the RHS is discontinuous there) and integration restarts from
    the event.

    event_state (4,) carries between calls: [post_event_h, after_event, grid_stop,
    DERIV_VALID (sample_step)]. post_event_h is the first step accepted after the last
    event (0: none yet): the beat right after a switch is much faster than just before it,
    so that step starts the next restart instead of the pre-switch step, which the
    controller would reject several times. grid_stop > 0: a fixed-step run returns to its
    grid there after an event.
    scratch (5, n): y_trial, two g rows, the two derivative rows of sample_step;
    flips (F,) int64.
    """
    n_taken = 0
    h_taken = 0.0
    uses_jacobian = method_work.jacobian_state.shape[0] > 0 and method_work.amat.shape[0] > 0
    tiny = 1e-12 * max(1.0, abs(t_end))
    expo = -1.0 / (error_order + 1.0)
    hold = keeps_lu(method_work)  # holding h only pays when the LU can be kept
    nsw = g_new.shape[0]
    y_trial = scratch[0]
    g_prev = scratch[1, :nsw]
    g_trial = scratch[2, :nsw]
    derivs = scratch[3:5]
    while True:
        grid_stop = event_state[2]
        t_stop = min(grid_stop, t_end) if grid_stop > 0.0 else t_end
        if t >= t_stop - tiny:
            if grid_stop > 0.0 and t_stop < t_end:
                event_state[2] = 0.0  # back on the grid
                t = t_stop
                continue
            return DONE, t_end, h, h_taken
        if n_taken >= chunk_steps:
            return CHUNK, t, h, h_taken
        h_try = h
        last = False
        if t + h_try >= t_stop - tiny:
            h_try = t_stop - t
            last = True
        # room for the samples of this step (its multiples of sample_dt and an event)
        if (n_events[0] + nsw > events_t.shape[0]
                or n_samples[0] + int(h_try / sample_dt) + 3 > samples_t.shape[0]):
            return BUFFER_FULL, t, h, h_taken
        if not adaptive and uses_jacobian:
            drop_jacobian(method_work)  # no error estimate to catch a stale A: form it anew
        err = native_step(system, work, method_work, alpha, t, y, h_try, tols, y_new,
                          stats)
        ok = problem.admissible(system, y_new, strain_bound)
        fac = 1.0
        if adaptive:
            if not ok or not (err <= 1.0):
                stats[REJECTED] += 1
                # (a one-step method that reused A drops it: a stale A may be why)
                h = h_try * after_reject(method_work, ok,
                                         factor_after_reject(err, expo, ok))
                if h < h_min:
                    return STEP_UNDERFLOW, t, h, h_try
                continue
            fac = factor_after_accept(err, expo, hold)
        elif not ok:
            return DIVERGED, t, h, h_try
        h_before = h
        if adaptive:
            h = next_step_size(h_before, h_try, fac, last)
        stats[STEPS] += 1
        n_taken += 1
        for i in range(y.shape[0]):
            y_prev[i] = y[i]
            y[i] = y_new[i]
        t_prev = t
        h_taken = h_try
        t = t_stop if last else t + h_try
        if event_state[1] != 0.0:  # the first step after an event
            event_state[0] = h_try
            event_state[1] = 0.0
        problem.switch_functions(system, alpha, y, g_new)
        crossed = False
        for k in range(nsw):
            if g_new[k] >= 0.0:
                crossed = True
        if crossed:
            # a multistep method's history is still that before this step: event location
            # re-steps from y_prev with it, and the run restarts after the flip
            if step_end_events:
                for k in range(nsw):
                    flips[k] = 1 if g_new[k] >= 0.0 else 0
            else:
                tau = locate_event(system, work, method_work, alpha, t_prev,
                                   y_prev, h_taken, tols, stats, y, g_new, g_prev, g_trial,
                                   y_trial, flips)
                stats[STEPS] += 1
                if not adaptive and tau < h_taken:
                    event_state[2] = t_prev + h_taken
                t = t_prev + tau
            # the multiples up to the event, from the step before it (the old alpha)
            sample_step(system, work, method_work, alpha, t_prev, y_prev, t, y, t_end,
                        sample_dt, tiny, samples_t, samples_y, samples_alpha, n_samples,
                        derivs, event_state, stats)
            event_state[DERIV_VALID] = 0.0  # alpha flips: y' changes
            for k in range(nsw):
                if flips[k] != 0:
                    flip_and_log(alpha, k, t, events_t, events_switch, events_alpha,
                                 n_events)
            record_sample(samples_t, samples_y, samples_alpha, n_samples, t, y, alpha)
            drop_jacobian(method_work)  # A depends on alpha (the base moment)
            restart_history(method_work)  # and a multistep history spans the discontinuity
            if adaptive:
                event_state[1] = 1.0
                if event_state[0] > 0.0:
                    h = min(h, event_state[0])
            if max_events > 0 and n_events[0] >= max_events:
                return EVENTS_DONE, t, h, h_taken
            continue
        # before after_accept: BDF's continuous extension is of the step as taken (at its
        # order, which after_accept may change)
        sample_step(system, work, method_work, alpha, t_prev, y_prev, t, y, t_end,
                    sample_dt, tiny, samples_t, samples_y, samples_alpha, n_samples, derivs,
                    event_state, stats)
        if adaptive:
            h = next_step_size(h_before, h_try,
                               after_accept(method_work, tols, fac), last)


def integrate_native(scene, method, settings: dict, *, y0=None, alpha0=None,
                     progress: bool = False, stop_after_events: int | None = None,
                     on_start=None, on_running=None) -> RunResult:
    """Run a native method on a scene with resolved ``settings`` (see :func:`stokesfil.integrate`).

    scene : anything with ``system()`` and ``initial_state()`` (a filament Scene, an
    oscillator scene); its system must be a registered problem (:mod:`stokesfil.problem`).
    """
    info = method.info
    system, y, alpha = start_state(scene, y0, alpha0, settings["max_strain"])
    t_end, h, policy = settings["T"], settings["dt"], settings["events"]
    adaptive = settings["adaptive"]
    strain_bound = settings["max_strain"]
    max_steps = settings["max_steps"]
    work = problem.make_work(system)
    method_work = method.make_workspace(y.size, problem.jacobian_blocks(system, y.size))
    tols = np.array([settings.get("rtol", 0.0), settings.get("atol", 0.0)])
    stats = np.zeros(N_STATS, dtype=np.int64)
    n, n_switch = y.size, alpha.size
    y_prev, y_new = np.empty(n), np.empty(n)
    g_new = np.empty(n_switch)
    # y_trial and two rows of switch functions for the search, two of sample derivatives
    scratch = np.empty((5, n))
    flips = np.zeros(n_switch, dtype=np.int64)
    event_state = np.zeros(N_EVENT_STATE)  # post_event_h, after_event, grid_stop, deriv
    rec = Recorder(n, n_switch, t_end, settings["sample_dt"])
    rec.add(0.0, y, alpha)
    rec.count[1] = 1
    events = EventLog()
    step_estimate = step_seconds_estimate(n, method.n_stages, method.needs_jacobian)
    cost_warnings = check_step_count(info, system, alpha, y, settings, step_estimate)
    if progress:
        for text in cost_warnings:
            print(f"stokesfil: warning: {text}", file=sys.stderr)
    chunk = chunk_steps_for(step_estimate)
    threads = getattr(getattr(system, "coupling", None), "threads", 0)
    if step_estimate > THREAD_STEP_SECONDS:
        def call(fn, *args):
            return _call_in_worker(_with_threads, threads, fn, *args)
    else:
        def call(fn, *args):
            return _with_threads(threads, fn, *args)
    h_min = 1e-14 * max(1.0, t_end)
    max_events = 0 if stop_after_events is None else int(stop_after_events)
    t = 0.0
    if on_start is not None:
        on_start()

    def segment_args():
        return (system, work, method_work, alpha, t, y, t_end, h, adaptive, tols,
                float(info.error_order or info.order), chunk, stats, y_prev, y_new, g_new,
                settings["sample_dt"], rec.t, rec.y, rec.alpha, rec.count, h_min,
                strain_bound, policy == "step-end", events.t_buf, events.switch_buf,
                events.alpha_buf, events.count, max_events, scratch, flips, event_state)

    # the first run of a method on a kind of problem compiles its loop (tens of seconds):
    # say so; the compile (or the load from the disk cache) is timed apart from the run
    if progress and _numba_cache.cache_is_cold(run_segment, segment_args()):
        print(f"stokesfil: compiling {info.name} for {type(system).__name__} (first run "
              f"of this method on this kind of problem; cached on disk after that)...",
              file=sys.stderr)
    compile_seconds = call(_numba_cache.load_compiled, run_segment, segment_args())
    bar = progress_bar(progress, t_end, info.name)
    wall0 = time.perf_counter()
    try:
        while True:
            steps_before = stats[STEPS]
            chunk_start = time.perf_counter()
            status, t, h_next, h_taken = call(run_segment, *segment_args())
            if adaptive:
                h = h_next
            if on_running is not None:  # the compiled code is loaded and running
                on_running()
                on_running = None
            if bar is not None:
                bar.update(t - bar.n)
            if status in (DONE, EVENTS_DONE):
                break
            if status == CHUNK:
                # size the next chunk from the time this one took
                taken = stats[STEPS] - steps_before
                if taken > 0:
                    chunk = chunk_steps_for((time.perf_counter() - chunk_start) / taken)
                if stats[STEPS] > max_steps:
                    raise IntegrationError(
                        f"{info.name} stopped after {stats[STEPS]} steps at t={t:.6g} "
                        f"(max_steps={max_steps})"
                    )
                continue
            if status == BUFFER_FULL:  # (run_segment checks the events first)
                if events.count[0] + n_switch > events.t_buf.size:
                    events.grow()
                else:
                    rec.grow()
                continue
            raise divergence_error(info, system, alpha, y_new, t, stats[STEPS], h_taken,
                                   status, strain_bound)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    if status == DONE:
        rec.add_end(t_end, y, alpha)
    return finish(scene, info.name, settings, rec, events,
                  dict(zip(STAT_NAMES, map(int, stats), strict=True)), wall, t, y, alpha,
                  compile_seconds)


def check_step_count(info, system, alpha, y, settings: dict, step_seconds: float) -> list[str]:
    """Refuse a run whose step count is known in advance to exceed max_steps: a fixed step
    with T / dt > max_steps, or an explicit method whose spectral stability estimate at the
    start (:func:`~stokesfil.integrators.spectral.spectral_dt_limit`) needs more steps than
    that. The message gives the estimate and what it would cost.

    Returns the warnings of a run that may start but whose own estimates say it is costly
    (more than :data:`COST_WARNING_SECONDS` by the step estimate) or a fixed step above the
    spectral stability limit (it will diverge): the CLI prints them before the first step.
    """
    t_end, max_steps = settings["T"], settings["max_steps"]
    warnings: list[str] = []
    if not settings["adaptive"]:
        steps = t_end / settings["dt"]
        if steps > max_steps:
            raise ParameterError(
                f"{info.name} at dt={settings['dt']:g} takes {steps:.3g} steps to T={t_end:g}, "
                f"more than max_steps={max_steps:g} (about {steps * step_seconds / 3600:.3g} h)"
            )
        if steps * step_seconds > COST_WARNING_SECONDS:
            warnings.append(f"{info.name} at dt={settings['dt']:g} takes {steps:.3g} steps to "
                            f"T={t_end:g}: about {_duration(steps * step_seconds)} by the "
                            f"step estimate")
    if y.size > SPECTRAL_CHECK_MAX_UNKNOWNS:
        return warnings
    from .spectral import spectral_dt_limit

    try:
        limit = spectral_dt_limit(system, alpha, y, info)
    except Exception:  # defined for filament systems; other problems skip the check
        return warnings
    if not limit:
        return warnings
    steps = t_end / limit
    if steps > max_steps:
        raise ParameterError(
            f"{info.name} is stable here only for dt <= {limit:.3g} (spectral estimate at "
            f"t=0), so T={t_end:g} takes at least {steps:.3g} steps, more than max_steps="
            f"{max_steps:g} (about {steps * step_seconds / 3600:.3g} h): use an implicit "
            f"method (stokesfil integrators), a shorter T, or a softer scene"
        )
    if settings["adaptive"] and steps * step_seconds > COST_WARNING_SECONDS:
        warnings.append(f"{info.name} is stable here only for dt <= {limit:.3g} (spectral "
                        f"estimate at t=0): at least {steps:.3g} steps to T={t_end:g}, about "
                        f"{_duration(steps * step_seconds)}; an implicit method is cheaper")
    if not settings["adaptive"] and settings["dt"] > limit:
        warnings.append(f"{info.name} at dt={settings['dt']:g} is above its spectral stability "
                        f"limit dt <= {limit:.3g} at t=0: the run is likely to diverge")
    return warnings


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def divergence_error(info, system, alpha, y_bad, t, steps, h, status,
                     strain_bound: float) -> IntegrationError:
    """The error a failed run raises: method, dt, time, step, why, and the stability estimate.

    y_bad is the state the failed step produced.
    """
    if status == STEP_UNDERFLOW:
        if not problem.functions_of(system).admissible(system, y_bad, strain_bound):
            # the state itself is becoming impossible (filaments meeting, say), not the step
            return IntegrationError(
                f"{info.name} stopped at t={t:.6g} (step {steps}): "
                f"{problem.failure_reason(system, y_bad, strain_bound)} (every step from "
                f"there was refused, down to dt={h:.3g})"
            )
        return IntegrationError(
            f"{info.name} failed at t={t:.6g} (step {steps}): step size fell below {h:.3g} "
            f"without meeting the tolerance"
        )
    hint = ""
    try:
        from .spectral import spectral_dt_limit

        # advice only, so only where it is cheap (minutes of LAPACK at n = 4000)
        limit = (spectral_dt_limit(system, alpha, None, info)
                 if y_bad.size <= SPECTRAL_CHECK_MAX_UNKNOWNS else None)
        if limit:
            hint = f"; spectral estimate of the stable limit at t=0: dt <= {limit:.3g}"
    except Exception:  # the estimate is advice only (and defined for filament systems)
        pass
    why = problem.failure_reason(system, y_bad, strain_bound)
    return IntegrationError(
        f"{info.name} diverged at t={t:.6g} (step {steps}) with dt={h:.3g}: {why}{hint}"
    )
