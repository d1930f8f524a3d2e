"""SUNDIALS CVODE with the compiled RHS, Jacobian and switch functions and its own root
finding, driven by a compiled loop: no Python between two steps, nor at a switch.

The peers ``cvode-compiled`` (BDF) and ``cvode-adams-compiled`` (Adams-Moulton, Newton
iteration on the same dense Jacobian) call the SUNDIALS 7 C library that scikit-sundae
ships, through ctypes (:mod:`.sundials` finds and loads them):

* the linear solver is dense: SUNDIALS' own LU below :data:`.sundials.LAPACK_FROM`
  unknowns, its LAPACK one (a blocked LU) from there on, as the ``cvode`` peer chooses;
* the problem's entry points are those of :mod:`.compiled_abi`; three small numba
  ``cfunc`` adapters give them the SUNDIALS callback signatures (``CVRhsFn``,
  ``CVLsJacFn``, ``CVRootFn``): each reads the N_Vector's data pointer and passes the
  mode alpha, which CVODE hands over as its user data. The dense SUNMatrix is column-major,
  as the Jacobian entry point writes it;
* the time loop is an ``njit`` function that calls ``CVode`` in ``CV_ONE_STEP`` mode, takes
  the samples inside each step from CVODE's interpolant (``CVodeGetDky``), checks each step
  end as the native driver does (``admissible``), and at a root (``CV_ROOT_RETURN``, switch
  functions with direction +1) flips every switch that CVODE reports plus any other within
  :data:`~.peers.EVENT_SLACK` of its target, logs the events and restarts CVODE there
  (``CVodeReInit``: the RHS is discontinuous across a switch, so no history crosses it).
  The loop returns to Python every :data:`RETURN_STEPS` steps (where a signal, Ctrl-C or
  SIGTERM, is handled and the progress bar moved), when the event buffer needs to grow, and
  at the end.

This is the same solver, options and event rule as the ``cvode`` peer (scikit-sundae with
Python callbacks), so both take the same steps and make the same RHS and Jacobian calls;
only the cost of each call differs. Work counts come from CVODE's own counters, summed over
the stretches between switches (``CVodeReInit`` zeroes them): ``steps`` (CVodeGetNumSteps),
``rejected_steps`` (error-test plus nonlinear-convergence failures), ``rhs_evals``,
``jacobian_evals``, ``lu_decompositions`` (linear-solver setups: each forms and factors
I - gamma J), ``event_function_evals`` (CVodeGetNumGEvals, plus one per root for the flip).

Compile cost: the entry points of a new scene (cached per process by the system's
parameters: they hold the system as a constant, which numba cannot cache on disk); the loop
once per problem type, cached on disk as the native driver is.
"""

from __future__ import annotations

import inspect
import time
from functools import lru_cache
from typing import Any

import numpy as np
from numba import cfunc, njit, typeof, types

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below
from .. import problem as problem_contract
from ..errors import IntegrationError, ParameterError
from . import sundials
from .base import STAT_NAMES
from .compiled_abi import ENTRY_PROTOTYPE, compiled_problem_for
from .driver import flip_and_log, record_sample
from .peers import EVENT_SLACK, require_located_events
from .result import EventLog, Recorder, finish, progress_bar, start_state

CV_ADAMS, CV_BDF = 1, 2
CV_NORMAL, CV_ONE_STEP = 1, 2
CV_SUCCESS, CV_TSTOP_RETURN, CV_ROOT_RETURN = 0, 1, 2
#: what CVODE's negative return flags mean (cvode.h)
CV_FLAGS = {-1: "CV_TOO_MUCH_WORK", -2: "CV_TOO_MUCH_ACC", -3: "CV_ERR_FAILURE (error test "
            "failed repeatedly or with |h| = hmin)", -4: "CV_CONV_FAILURE (Newton iteration "
            "failed repeatedly)", -5: "CV_LINIT_FAIL", -6: "CV_LSETUP_FAIL", -7:
            "CV_LSOLVE_FAIL", -8: "CV_RHSFUNC_FAIL", -9: "CV_FIRST_RHSFUNC_ERR", -10:
            "CV_REPTD_RHSFUNC_ERR (the RHS was not finite repeatedly)", -11:
            "CV_UNREC_RHSFUNC_ERR", -12: "CV_RTFUNC_FAIL", -27: "CV_TOO_CLOSE"}
#: the libraries' options, as the ``cvode`` peer sets them through scikit-sundae
MAX_NONLIN_ITERS, MAX_CONV_FAILS, MAX_NUM_STEPS = 3, 10, 100_000
MAX_ORDER = {CV_BDF: 5, CV_ADAMS: 12}
#: the loop's return codes (negative: a CVODE flag)
DONE, CHUNK, EVENTS_FULL, STOPPED, DIVERGED, TOO_MANY_STEPS = range(6)
#: counters read from CVODE after each stretch (CVodeGet*), in this order
COUNTER_NAMES = tuple(name for name, _ in sundials.COUNTERS)
N_COUNTERS = len(COUNTER_NAMES)
#: steps between returns to Python: the progress bar moves there, and a signal that came
#: during the compiled loop is handled there (Python runs its handlers only between
#: bytecodes, so a whole run in one call would end only at T)
RETURN_STEPS = 2000

#: the SUNDIALS callback signatures, every pointer as an address
_RHS_SIG = types.intc(types.float64, types.uintp, types.uintp, types.uintp)
_JAC_SIG = types.intc(types.float64, types.uintp, types.uintp, types.uintp, types.uintp,
                      types.uintp, types.uintp, types.uintp)
_ROOT_SIG = types.intc(types.float64, types.uintp, types.uintp, types.uintp)


def _callbacks(compiled) -> tuple[Any, Any, Any]:
    """cfuncs with CVODE's signatures (CVRhsFn, CVLsJacFn, CVRootFn) around the entry points
    of a :class:`~.compiled_abi.CompiledProblem`; the user data is the address of alpha.
    Compiled once per problem and kept with it (they hold its addresses as constants, so
    numba cannot cache them on disk: 60-70 ms a run when they were compiled at every run)."""
    return compiled.adapter("cvode", _compile_callbacks)


def _compile_callbacks(compiled) -> tuple[Any, Any, Any]:
    api = sundials.api()
    data = api.N_VGetArrayPointer
    matrix_data = api.SUNDenseMatrix_Data
    rhs_entry, jac_entry, switch_entry = (ENTRY_PROTOTYPE(a) for a in (
        compiled.rhs_address, compiled.jac_address, compiled.switch_address))

    @cfunc(_RHS_SIG, nopython=True)
    def cv_rhs(t, y_vec, ydot_vec, alpha_address):
        return rhs_entry(t, data(y_vec), alpha_address, data(ydot_vec))

    @cfunc(_JAC_SIG, nopython=True)
    def cv_jac(t, y_vec, f_vec, jac_matrix, alpha_address, tmp1, tmp2, tmp3):
        return jac_entry(t, data(y_vec), alpha_address, matrix_data(jac_matrix))

    @cfunc(_ROOT_SIG, nopython=True)
    def cv_root(t, y_vec, g_address, alpha_address):
        return switch_entry(t, data(y_vec), alpha_address, g_address)

    return cv_rhs, cv_jac, cv_root


@lru_cache(maxsize=1)
def _library() -> tuple:
    """The SUNDIALS functions the compiled loop calls, as one tuple of ctypes functions
    (:func:`_run`'s first argument): CVode, CVodeGetDky, CVodeReInit, CVodeGetRootInfo,
    CVodeSetStopTime and the counter getters (COUNTER_NAMES order)."""
    api = sundials.api()
    getters = tuple(getattr(api, getter) for _, getter in sundials.COUNTERS)
    return (api.CVode, api.CVodeGetDky, api.CVodeReInit, api.CVodeGetRootInfo,
            api.CVodeSetStopTime, getters)


# The loop takes the library's functions as an argument, not as globals: numba then reads
# their addresses at each call instead of freezing them into the code, so the compiled loop
# is cached on disk like the native driver (frozen addresses would compile it anew in every
# process, some 4 s).

@njit(cache=True)
def _add_counters(getters, mem, buffer, totals):
    """totals += CVODE's counters of the current stretch (read into buffer)."""
    get0, get1, get2, get3, get4, get5, get6 = getters
    get0(mem, buffer[0:].ctypes.data)
    get1(mem, buffer[1:].ctypes.data)
    get2(mem, buffer[2:].ctypes.data)
    get3(mem, buffer[3:].ctypes.data)
    get4(mem, buffer[4:].ctypes.data)
    get5(mem, buffer[5:].ctypes.data)
    get6(mem, buffer[6:].ctypes.data)
    for i in range(totals.shape[0]):
        totals[i] += buffer[i]


@njit(cache=True)
def _run(library, mem, y_vec, y, alpha, system, g, roots, state, t_end, sample_dt,
         strain_bound, max_steps, stop_after_events, chunk_steps, rec_t, rec_y, rec_alpha,
         rec_count, ev_t, ev_switch, ev_alpha, ev_count, counters, buffer, y_sample,
         sample_vec):
    """Step CVODE from state[0] (time) to t_end; returns a code (module constants) and
    leaves the time reached in state[0]. library : :func:`_library`; state: [t, t of the
    last step end, steps taken, 1 when CVODE was just (re)initialised]. The samples and
    events are appended to the given buffers in place; the caller gives room for every
    sample left and for F events. y_vec and sample_vec are N_Vectors over y and y_sample."""
    cvode, get_dky, reinit, root_info, stop_time, getters = library
    n_switch = alpha.shape[0]
    t_ret = np.zeros(1)
    tiny = 1e-9 * sample_dt
    taken = 0
    while True:
        if ev_count[0] + n_switch > ev_t.shape[0]:
            return EVENTS_FULL
        if chunk_steps > 0 and taken >= chunk_steps:
            return CHUNK
        # on the first call after an (re)init, tout scales CVODE's first-step estimate:
        # the next sample time, as the cvode peer's output times give it
        t_out = t_end
        if state[3] != 0.0:
            t_out = min((np.floor((state[0] + tiny) / sample_dt) + 1.0) * sample_dt, t_end)
            state[3] = 0.0
        flag = cvode(mem, t_out, y_vec, t_ret.ctypes.data, CV_ONE_STEP)
        if flag < 0:
            return flag
        taken += 1
        state[2] += 1
        t_now = t_ret[0]
        if state[2] > max_steps:
            state[0] = t_now
            return TOO_MANY_STEPS
        if not problem_contract.admissible(system, y, strain_bound):
            state[0] = t_now
            return DIVERGED
        # samples in (t_last, t_now], the multiples of sample_dt (the peers' rule), from
        # CVODE's interpolant; one at t_now itself is y
        first = int(np.floor((state[1] + tiny) / sample_dt)) + 1
        last = int(np.floor((t_now + tiny) / sample_dt))
        for k in range(first, last + 1):
            ts = min(k * sample_dt, t_now)
            if ts < t_now:
                get_dky(mem, ts, 0, sample_vec)
                record_sample(rec_t, rec_y, rec_alpha, rec_count, ts, y_sample, alpha)
            else:
                record_sample(rec_t, rec_y, rec_alpha, rec_count, t_now, y, alpha)
        state[1] = t_now
        state[0] = t_now
        if flag == CV_ROOT_RETURN:
            root_info(mem, roots.ctypes.data)
            problem_contract.switch_functions(system, alpha, y, g)
            counters[N_COUNTERS] += 1  # that evaluation of g
            for k in range(n_switch):
                if roots[k] != 0 or g[k] >= -EVENT_SLACK:
                    flip_and_log(alpha, k, t_now, ev_t, ev_switch, ev_alpha, ev_count)
            record_sample(rec_t, rec_y, rec_alpha, rec_count, t_now, y, alpha)
            _add_counters(getters, mem, buffer, counters)
            reinit(mem, t_now, y_vec)
            stop_time(mem, t_end)
            state[3] = 1.0
            if stop_after_events > 0 and ev_count[0] >= stop_after_events:
                return STOPPED
        elif flag == CV_TSTOP_RETURN or t_now >= t_end:
            return DONE


#: the names of _run's arguments, in order
_RUN_PARAMETERS = tuple(inspect.signature(_run.py_func).parameters)


class _Solver:
    """One CVODE instance on a compiled problem (its SUNDIALS objects, freed by close)."""

    def __init__(self, compiled, method: int, settings: dict[str, Any], y: np.ndarray,
                 alpha: np.ndarray):
        api = self.api = sundials.api()
        n, n_switch = compiled.n_unknowns, compiled.n_switches
        self.callbacks = _callbacks(compiled)
        self.y, self.alpha = y, alpha  # CVODE's state vector wraps y; user data is alpha
        self.y_sample = np.zeros(n)  # interpolated samples (CVodeGetDky) land here
        ctx = np.zeros(1, dtype=np.uintp)
        sundials.check(api.SUNContext_Create(0, ctx.ctypes.data), "SUNContext_Create")
        self.ctx = int(ctx[0])
        api.SUNContext_ClearErrHandlers(self.ctx)  # failures come back as flags
        self.y_vec = api.N_VMake_Serial(n, y.ctypes.data, self.ctx)
        self.sample_vec = api.N_VMake_Serial(n, self.y_sample.ctypes.data, self.ctx)
        self.matrix = api.SUNDenseMatrix(n, n, self.ctx)
        dense = api.SUNLinSol_LapackDense if sundials.uses_lapack(n) else api.SUNLinSol_Dense
        self.solver = dense(self.y_vec, self.matrix, self.ctx)
        self.mem = api.CVodeCreate(method, self.ctx)
        if not (self.y_vec and self.sample_vec and self.matrix and self.solver and self.mem):
            self.close()
            raise IntegrationError("SUNDIALS could not allocate the CVODE solver")
        cv_rhs, cv_jac, cv_root = self.callbacks
        self.directions = np.ones(n_switch, dtype=np.intc)
        mem = self.mem
        for flag, what in (
            (api.CVodeInit(mem, cv_rhs.address, 0.0, self.y_vec), "CVodeInit"),
            (api.CVodeSStolerances(mem, settings["rtol"], settings["atol"]),
             "CVodeSStolerances"),
            (api.CVodeSetLinearSolver(mem, self.solver, self.matrix), "CVodeSetLinearSolver"),
            (api.CVodeSetJacFn(mem, cv_jac.address), "CVodeSetJacFn"),
            (api.CVodeSetUserData(mem, alpha.ctypes.data), "CVodeSetUserData"),
            (api.CVodeSetMaxNonlinIters(mem, MAX_NONLIN_ITERS), "CVodeSetMaxNonlinIters"),
            (api.CVodeSetMaxConvFails(mem, MAX_CONV_FAILS), "CVodeSetMaxConvFails"),
            (api.CVodeRootInit(mem, n_switch, cv_root.address), "CVodeRootInit"),
            (api.CVodeSetRootDirection(mem, self.directions.ctypes.data),
             "CVodeSetRootDirection"),
            (api.CVodeSetInitStep(mem, settings["dt"] or 0.0), "CVodeSetInitStep"),
            (api.CVodeSetMaxOrd(mem, MAX_ORDER[method]), "CVodeSetMaxOrd"),
            (api.CVodeSetMaxNumSteps(mem, MAX_NUM_STEPS), "CVodeSetMaxNumSteps"),
            (api.CVodeSetStopTime(mem, settings["T"]), "CVodeSetStopTime"),
        ):
            if flag < 0:
                self.close()
                sundials.check(flag, what)

    def close(self) -> None:
        api = self.api
        if getattr(self, "mem", 0):
            handle = np.array([self.mem], dtype=np.uintp)
            api.CVodeFree(handle.ctypes.data)
            self.mem = 0
        for attr, free in (("solver", api.SUNLinSolFree), ("matrix", api.SUNMatDestroy),
                           ("y_vec", api.N_VDestroy), ("sample_vec", api.N_VDestroy)):
            if getattr(self, attr, 0):
                free(getattr(self, attr))
                setattr(self, attr, 0)
        if getattr(self, "ctx", 0):
            handle = np.array([self.ctx], dtype=np.uintp)
            api.SUNContext_Free(handle.ctypes.data)
            self.ctx = 0


def integrate_cvode_compiled(scene, method, settings: dict[str, Any], *, y0=None, alpha0=None,
                             progress: bool = False, stop_after_events: int | None = None,
                             on_start=None, on_running=None):
    """Integrate a scene with compiled CVODE (module docstring); same result type as the
    other peers. method : the registered peer (``cvode-compiled``, ``cvode-adams-compiled``);
    settings : resolved by :func:`stokesfil.integrate` (events must be "located")."""
    name = method.info.name
    if not sundials.available():
        raise ParameterError(sundials.MISSING.format(name=name))
    require_located_events(name, settings, "CVODE locates the switch with its root finder")
    lmm = CV_ADAMS if "adams" in name else CV_BDF
    system, y, alpha = start_state(scene, y0, alpha0, settings["max_strain"])
    y = np.ascontiguousarray(y, dtype=float)
    alpha = np.ascontiguousarray(alpha, dtype=float)
    compile0 = time.perf_counter()
    compiled = compiled_problem_for(system, y.size, alpha.size)
    library = _library()
    t_end, sample_dt = settings["T"], settings["sample_dt"]
    rec = Recorder(y.size, alpha.size, t_end, sample_dt)
    rec.add(0.0, y, alpha)
    events = EventLog()
    n_grid = int(np.ceil(t_end / sample_dt)) + 2
    g = np.zeros(alpha.size)
    roots = np.zeros(alpha.size, dtype=np.intc)
    state = np.array([0.0, 0.0, 0.0, 1.0])  # t, t of the last step end, steps, fresh
    counters = np.zeros(N_COUNTERS + 1, dtype=np.int64)  # + the loop's own g evaluations
    buffer = np.zeros(N_COUNTERS, dtype=np.int64)
    stop = int(stop_after_events or 0)
    chunk = RETURN_STEPS
    solver = _Solver(compiled, lmm, settings, y, alpha)
    bar = None
    try:
        def loop_args() -> tuple:
            """_run's arguments, the sample buffers grown first to hold every sample left."""
            while rec.t.size < n_grid + events.t_buf.size + 2:
                rec.grow()
            return (library, solver.mem, solver.y_vec, y, alpha, system, g, roots, state,
                    t_end, sample_dt, settings["max_strain"], settings["max_steps"], stop,
                    chunk, rec.t, rec.y, rec.alpha, rec.count, events.t_buf,
                    events.switch_buf, events.alpha_buf, events.count, counters, buffer,
                    solver.y_sample, solver.sample_vec)

        _compile_loop(loop_args())
        compile_seconds = time.perf_counter() - compile0
        if on_start is not None:
            on_start()
        if on_running is not None:
            on_running()
        bar = progress_bar(progress, t_end, name)
        wall0 = time.perf_counter()
        while True:
            code = _run(*loop_args())
            if bar is not None:
                bar.update(state[0] - bar.n)
            if code == EVENTS_FULL:
                events.grow()
            elif code != CHUNK:
                break
        wall = time.perf_counter() - wall0
        _add_counters(library[-1], solver.mem, buffer, counters)
    finally:
        if bar is not None:
            bar.close()
        solver.close()
    t = float(state[0])
    if code < 0:
        raise IntegrationError(f"{name} failed at t={t:.6g}: CVODE returned "
                               f"{CV_FLAGS.get(int(code), f'flag {int(code)}')}")
    if code == DIVERGED:
        why = problem_contract.failure_reason(system, y, settings["max_strain"])
        raise IntegrationError(f"{name} diverged at t={t:.6g}: {why}")
    if code == TOO_MANY_STEPS:
        raise IntegrationError(f"{name} stopped after {int(state[2])} steps at t={t:.6g} "
                               f"(max_steps={settings['max_steps']})")
    if code == DONE:  # the run reached T: its state there is the last sample
        rec.add_end(t, y, alpha)
    totals = dict(zip(COUNTER_NAMES, (int(c) for c in counters[:N_COUNTERS]), strict=True))
    stats: dict[str, Any] = {key: 0 for key in STAT_NAMES}
    stats.update(
        steps=totals["steps"], rejected_steps=totals["error_test_fails"]
        + totals["convergence_fails"], rhs_evals=totals["rhs_evals"],
        jacobian_evals=totals["jacobian_evals"],
        lu_decompositions=totals["lu_decompositions"], event_location_steps=0,
        event_function_evals=totals["g_evals"] + int(counters[N_COUNTERS]),
    )
    return finish(scene, name, settings, rec, events, stats, wall, t, y, alpha,
                  compile_seconds)


def _compile_loop(args: tuple) -> None:
    """Compile (or load from the cache) the loop for the types of its arguments ``args``
    without running it (so the run's wall time leaves the compile out)."""
    _run.compile(tuple(typeof(a) for a in args))
    named = dict(zip(_RUN_PARAMETERS, args, strict=True))
    getters = named["library"][-1]
    _add_counters.compile((typeof(getters), typeof(named["mem"]), typeof(named["buffer"]),
                           typeof(named["counters"])))
