"""LSODA (ODEPACK's Adams/BDF switching method) with the compiled RHS, through numbalsoda,
driven by a compiled loop: the peer ``lsoda-compiled``.

numbalsoda (an optional extra: ``pip install numbalsoda``; it ships no wheel and its build
needs a Fortran compiler, e.g. Debian's ``gfortran``) wraps a C++ translation of LSODA in a
function ``lsoda(rhs_address, y0, t_eval, data, rtol, atol, mxstep)`` callable from numba.
The RHS is the problem's compiled entry point (:mod:`.compiled_abi`) behind a ``cfunc``
adapter with numbalsoda's signature ``void f(double t, double *y, double *ydot, double
*data)``: ``data`` holds the mode alpha and, after it, the adapter's count of RHS calls.

What numbalsoda does not do, and how this peer does it:

* it takes no Jacobian: LSODA forms its own by finite differences (n extra RHS each), so
  the Jacobian entry point is not used, and the counts include those RHS calls;
* each call is a fresh start (order 1, in its nonstiff Adams mode, LSODA's own initial
  step) and returns the solution only at the times asked for (no dense output);
* it locates no events. The loop integrates chunks of the sample grid (one call per
  chunk) and evaluates the switch functions at every sample; at the first sample where some
  g_k >= 0 the switch lies between it and the sample before, and is located by bisection
  on time, each trial a fresh call from the earlier sample's state, to
  :data:`EVENT_TIME_TOL`. The state at the upper end of the final bracket is the event
  state; every switch with g >= -EVENT_SLACK there flips (the peers' rule) and the next
  chunk restarts from it. A chunk is 1.25 times the last stretch between switches (at
  least :data:`MIN_CHUNK` samples), doubled while no switch falls in it, so little is
  integrated past a switch and thrown away.

Work counts: ``rhs_evals`` (counted by the adapter, every call including the
finite-difference Jacobians and the bisection), ``event_location_steps`` (the bisection's
calls), ``event_function_evals``; LSODA's steps, Jacobians and LUs are not reported by
numbalsoda (None).
"""

from __future__ import annotations

import importlib.util
import time
from functools import lru_cache
from typing import Any

import numpy as np
from numba import carray, cfunc, njit, typeof, types

from .. import problem as problem_contract
from ..errors import IntegrationError, ParameterError
from .base import STAT_NAMES
from .compiled_abi import ENTRY_POINTER_PROTOTYPE, compiled_problem_for
from .driver import flip_and_log, record_sample
from .peers import EVENT_SLACK, require_located_events
from .result import EventLog, Recorder, finish, start_state

#: switch times are located to this (absolute, units of T)
EVENT_TIME_TOL = 1e-10
#: fewest samples integrated per call
MIN_CHUNK = 8
#: most steps LSODA may take between two output times
MXSTEP = 100_000
MISSING = ("integrator {name} needs numbalsoda, which has no wheel and builds only with a "
           "Fortran compiler: apt-get install gfortran; pip install numbalsoda")
#: the loop's return codes
DONE, EVENTS_FULL, STOPPED, DIVERGED, FAILED, CHUNK = range(6)

_LSODA_SIG = types.void(types.float64, types.CPointer(types.float64),
                        types.CPointer(types.float64), types.CPointer(types.float64))


def available() -> bool:
    """True when numbalsoda is installed (importing it loads its compiled library)."""
    return importlib.util.find_spec("numbalsoda") is not None


def _adapter(compiled):
    """numbalsoda's RHS signature around the problem's entry point; data = [alpha, count].
    Compiled once per problem and kept with it, as the CVODE callbacks are."""
    return compiled.adapter("lsoda", _compile_adapter)


def _compile_adapter(compiled):
    rhs_entry = ENTRY_POINTER_PROTOTYPE(compiled.rhs_address)
    n_switch = compiled.n_switches

    @cfunc(_LSODA_SIG, nopython=True)
    def lsoda_rhs(t, y_ptr, ydot_ptr, data_ptr):
        data = carray(data_ptr, (n_switch + 1,))
        data[n_switch] += 1.0
        rhs_entry(t, y_ptr, data_ptr, ydot_ptr)

    return lsoda_rhs


@lru_cache(maxsize=1)
def _time_loop():
    from numbalsoda import lsoda  # an optional extra, loaded on first use

    @njit
    def solve(rhs_address, y0, times, data, rtol, atol):
        return lsoda(rhs_address, y0, times, data, rtol, atol, MXSTEP)

    @njit
    def run(rhs_address, system, y, alpha_data, g, t_end, sample_dt, rtol, atol,
            strain_bound, stop_after_events, rec_t, rec_y, rec_alpha, rec_count, ev_t,
            ev_switch, ev_alpha, ev_count, state, counters):
        """From state[0] towards t_end, one chunk of the sample grid per call (CHUNK: call
        again; Python handles a signal between calls). state: [t, last stretch length, t of
        the last switch, chunk length in samples (0: not set)]; y (n,) is the state,
        alpha_data (F + 1,) = [alpha, RHS count]; counters: [bisection calls, g evals]."""
        n_switch = g.shape[0]
        alpha = alpha_data[:n_switch]
        tiny = 1e-9 * sample_dt
        if state[3] <= 0.0:
            state[3] = max(MIN_CHUNK, int(1.25 * state[1] / sample_dt))
        chunk = int(state[3])
        if state[0] < t_end - tiny:
            if ev_count[0] + n_switch > ev_t.shape[0]:
                return EVENTS_FULL
            t0 = state[0]
            first = int(np.floor((t0 + tiny) / sample_dt)) + 1
            last_grid = int(np.floor((t_end + tiny) / sample_dt))
            off_grid_end = 1 if last_grid * sample_dt < t_end - tiny else 0
            m = min(chunk, last_grid - first + 1 + off_grid_end)
            times = np.empty(m + 1)
            times[0] = t0
            for i in range(m):
                times[i + 1] = (first + i) * sample_dt if first + i <= last_grid else t_end
            usol, ok = solve(rhs_address, y, times, alpha_data, rtol, atol)
            if not ok:
                return FAILED
            crossed = -1
            for i in range(1, m + 1):
                problem_contract.switch_functions(system, alpha, usol[i], g)
                counters[1] += 1
                if not problem_contract.admissible(system, usol[i], strain_bound):
                    y[:] = usol[i]
                    state[0] = times[i]
                    return DIVERGED
                if np.max(g) >= 0.0:
                    crossed = i
                    break
                if first + i - 1 <= last_grid:  # the samples are the grid's (the peers')
                    record_sample(rec_t, rec_y, rec_alpha, rec_count, times[i], usol[i],
                                  alpha)
                if times[i] >= t_end - tiny:
                    break
            if crossed < 0:
                last = min(m, i)
                y[:] = usol[last]
                state[0] = times[last]
                state[3] = 2 * chunk
                return CHUNK
            # bisection in (lo, hi]: g < 0 at lo, some g >= 0 at hi
            lo = times[crossed - 1]
            hi = times[crossed]
            y_lo = usol[crossed - 1].copy()
            y_hi = usol[crossed].copy()
            pair = np.empty(2)
            while hi - lo > EVENT_TIME_TOL:
                mid = 0.5 * (lo + hi)
                pair[0] = lo
                pair[1] = mid
                u, ok = solve(rhs_address, y_lo, pair, alpha_data, rtol, atol)
                counters[0] += 1
                if not ok:
                    return FAILED
                problem_contract.switch_functions(system, alpha, u[1], g)
                counters[1] += 1
                if np.max(g) >= 0.0:
                    hi = mid
                    y_hi[:] = u[1]
                else:
                    lo = mid
                    y_lo[:] = u[1]
            problem_contract.switch_functions(system, alpha, y_hi, g)
            counters[1] += 1
            for k in range(n_switch):
                if g[k] >= -EVENT_SLACK:
                    flip_and_log(alpha, k, hi, ev_t, ev_switch, ev_alpha, ev_count)
            record_sample(rec_t, rec_y, rec_alpha, rec_count, hi, y_hi, alpha)
            state[1] = hi - state[2]  # this stretch's length
            state[2] = hi
            state[0] = hi
            y[:] = y_hi
            state[3] = max(MIN_CHUNK, int(1.25 * state[1] / sample_dt))
            if stop_after_events > 0 and ev_count[0] >= stop_after_events:
                return STOPPED
            return CHUNK
        return DONE

    return run


def integrate_lsoda_compiled(scene, method, settings: dict[str, Any], *, y0=None, alpha0=None,
                             progress: bool = False, stop_after_events: int | None = None,
                             on_start=None, on_running=None):
    """Integrate a scene with compiled LSODA (module docstring); same result type as the
    other peers (progress is not shown). The compiled loop returns after each chunk of the
    sample grid, so a signal (Ctrl-C, SIGTERM) ends the run within a chunk."""
    name = method.info.name
    if not available():
        raise ParameterError(MISSING.format(name=name))
    require_located_events(name, settings, "switches are located by bisection")
    system, y, alpha = start_state(scene, y0, alpha0, settings["max_strain"])
    y = np.ascontiguousarray(y, dtype=float)
    alpha_data = np.append(np.asarray(alpha, dtype=float), 0.0)
    compile0 = time.perf_counter()
    compiled = compiled_problem_for(system, y.size, alpha.size)
    adapter = _adapter(compiled)
    run = _time_loop()
    t_end, sample_dt = settings["T"], settings["sample_dt"]
    rec = Recorder(y.size, alpha.size, t_end, sample_dt)
    rec.add(0.0, y, alpha_data[:-1])
    events = EventLog()
    n_grid = int(np.ceil(t_end / sample_dt)) + 2
    g = np.zeros(alpha.size)
    state = np.zeros(4)
    counters = np.zeros(2, dtype=np.int64)
    stop = int(stop_after_events or 0)

    def call():
        while rec.t.size < n_grid + events.t_buf.size + 2:
            rec.grow()
        return run(adapter.address, system, y, alpha_data, g, t_end, sample_dt,
                   settings["rtol"], settings["atol"], settings["max_strain"], stop, rec.t,
                   rec.y, rec.alpha, rec.count, events.t_buf, events.switch_buf,
                   events.alpha_buf, events.count, state, counters)

    args = (adapter.address, system, y, alpha_data, g, t_end, sample_dt, settings["rtol"],
            settings["atol"], settings["max_strain"], stop, rec.t, rec.y, rec.alpha,
            rec.count, events.t_buf, events.switch_buf, events.alpha_buf, events.count,
            state, counters)
    run.compile(tuple(typeof(a) for a in args))  # before the clock starts
    compile_seconds = time.perf_counter() - compile0
    if on_start is not None:
        on_start()
    if on_running is not None:
        on_running()
    wall0 = time.perf_counter()
    while True:
        code = call()
        if code == EVENTS_FULL:
            events.grow()
        elif code != CHUNK:
            break
    wall = time.perf_counter() - wall0
    t = float(state[0])
    alpha = alpha_data[:-1].copy()
    if code == FAILED:
        raise IntegrationError(f"{name} failed after t={t:.6g}: numbalsoda's LSODA did not "
                               f"reach its next output time (mxstep={MXSTEP} or an error)")
    if code == DIVERGED:
        why = problem_contract.failure_reason(system, y, settings["max_strain"])
        raise IntegrationError(f"{name} diverged at t={t:.6g}: {why}")
    if code == DONE:  # the run reached T: its state there is the last sample
        rec.add_end(t, y, alpha)
    stats: dict[str, Any] = {key: 0 for key in STAT_NAMES}
    stats.update(steps=None, rejected_steps=None, rhs_evals=int(alpha_data[-1]),
                 jacobian_evals=None, lu_decompositions=None,
                 event_location_steps=int(counters[0]),
                 event_function_evals=int(counters[1]))
    return finish(scene, name, settings, rec, events, stats, wall, t, y, alpha,
                  compile_seconds)
