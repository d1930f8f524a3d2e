"""Executors: where the runs of a sweep are computed. The parent always writes the store.

:class:`LocalPool` is a process pool over this machine's cores. On Linux its workers are
forked from the parent once the parent has loaded (or compiled) the kernels of the sweep's
runs: each starts as a copy with the modules imported and the compiled code in memory, so a
worker costs no interpreter start, no imports and no cache load (about a second each, which
a sweep of short runs paid once per worker and once more in the parent). The parent forks
them before it starts any thread of its own (the progress bar comes after), with one BLAS
thread and without numba's threading layer (a sweep of threaded kernels spawns instead:
a forked child of a process that runs GNU OpenMP threads cannot use them). Elsewhere, and
with threaded kernels, the workers are spawned (a fresh interpreter each, which loads the
kernels itself). Its workers die with the parent: on Linux each asks the kernel for SIGKILL
when its parent dies (``prctl(PR_SET_PDEATHSIG)``), and on every platform a watchdog thread
exits the worker once its parent process is gone, so killing a sweep with SIGKILL leaves no
orphans. They start with SIGINT, SIGTERM and SIGHUP blocked and then ignore them (a forked
worker drops the parent's handlers of them): those are the parent's to handle (it kills its
workers and exits 128 + the signal), also when the signal goes to the whole process group.

:class:`DaskExecutor` sends the same calls to a ``distributed.Client`` (a running cluster,
``--scheduler tcp://HOST:PORT``). :class:`InlineExecutor` runs in this process
(``--workers 0``). All return :func:`execute_point` outcomes.
"""

from __future__ import annotations

import atexit
import concurrent.futures as cf
import ctypes
import gc
import multiprocessing
import os
import re
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterable
from multiprocessing import resource_tracker
from typing import Any

from ..exiting import exit_now
from ..signals import ending_signals_blocked, ignore_in_worker

PR_SET_PDEATHSIG = 1
#: how often a worker's watchdog checks that its parent is alive (seconds)
WATCHDOG_SECONDS = 0.5


def one_line(exc: BaseException) -> str:
    """An exception as one line: its type and first message line."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def execute_point(run: Callable[[dict], dict], params: dict[str, Any],
                  model_version: str) -> dict[str, Any]:
    """Run one point in a worker; never raises (a failure is an outcome with its error)."""
    from ..jsonio import jsonable

    start = time.perf_counter()
    try:
        results = jsonable(run(dict(params)))
        status, error = "ok", None
    except Exception as exc:  # a failed run is recorded, it does not stop the sweep
        results, status, error = {}, "failed", one_line(exc)
    return {"status": status, "error": error, "results": results,
            "wall_seconds": time.perf_counter() - start, "model_version": model_version,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}


def _start_worker(parent_pid: int, warm_fn=None, warm_params=None) -> None:
    """Worker initializer: exit when the parent dies, single-threaded BLAS, the ending
    signals ignored (a forked worker would otherwise run the parent's handlers of them),
    then, in a spawned worker, load (or compile) the kernels of the sweep's runs once, so
    the first run a worker takes is not slowed by it (:meth:`LocalPool.warm`)."""
    _die_with_parent(parent_pid)
    atexit.register(_exit_at_once)
    if warm_fn is not None:
        try:
            warm_fn(warm_params)
        except Exception:  # noqa: S110 - the runs themselves record what fails
            pass


def _exit_at_once() -> None:
    """A worker's last exit function: :func:`stokesfil.exiting.exit_now` (each worker would
    otherwise pay the interpreter's teardown at the end of every sweep, before the pool's
    shutdown returns). It runs after multiprocessing has flushed the worker's result queue;
    the exit functions registered after it (by the modules the runs imported) run before
    it, as atexit calls them last-in, first-out."""
    exit_now(0)


def _die_with_parent(parent_pid: int) -> None:
    """Exit when the parent dies, single-threaded BLAS."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watchdog() -> None:
        while True:
            time.sleep(WATCHDOG_SECONDS)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watchdog, name="stokesfil-parent-watchdog", daemon=True).start()
    ignore_in_worker()  # Ctrl-C, SIGTERM and SIGHUP are the parent's to handle
    try:
        from ..blas import limit_blas_threads

        limit_blas_threads(1)  # one run per core: BLAS threads would only contend
    except Exception:
        pass


def threading_layer_started() -> bool:
    """True once numba's threading layer (the threads of ``parallel=True`` kernels) runs in
    this process."""
    parallel = sys.modules.get("numba.np.ufunc.parallel")
    return bool(getattr(parallel, "_is_initialized", False))


def start_method() -> str:
    """How :class:`LocalPool` starts its workers now: ``fork`` on Linux unless numba's
    threading layer runs in this process, else ``spawn`` (module docstring)."""
    if sys.platform.startswith("linux") and not threading_layer_started():
        return "fork"
    return "spawn"


class LocalPool:
    """A pool of ``workers`` processes (default: the machine's cores)."""

    name = "process pool"

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or os.cpu_count() or 1)
        self._pool: cf.ProcessPoolExecutor | None = None
        self._warm: tuple[Any, Any] = (None, None)

    def _executor(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            method = start_method()
            # a forked worker has the parent's kernels already (warm): nothing to load
            warm = self._warm if method == "spawn" else (None, None)
            with ending_signals_blocked():  # the tracker unblocks SIGINT and SIGTERM here
                resource_tracker.ensure_running()
            self._pool = cf.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context(method),
                initializer=_start_worker, initargs=(os.getpid(), *warm))
        return self._pool

    def submit(self, run, params, model_version):
        """Submit one run; the workers the pool starts for it start with the ending signals
        blocked (:func:`stokesfil.signals.ending_signals_blocked`), until they ignore them."""
        with ending_signals_blocked():
            return self._executor().submit(execute_point, run, params, model_version)

    def wait_any(self, futures: Iterable) -> set:
        done, _ = cf.wait(list(futures), return_when=cf.FIRST_COMPLETED)
        return done

    def outcome(self, future) -> dict[str, Any]:
        """The outcome of a finished future; a dead worker is a failed run, and the pool is
        replaced so the sweep goes on."""
        try:
            return future.result()
        except cf.process.BrokenProcessPool as exc:
            self.close(kill=True)
            return {"status": "failed", "error": f"worker process died ({one_line(exc)})",
                    "results": {}, "wall_seconds": None}

    def warm(self, warm_fn, params) -> None:
        """Load (or compile) the kernels of runs with ``params`` once. Forked workers
        (:func:`start_method`): here, in the parent, before the workers start, and they
        inherit them (a cold cache compiles once, on one core). Spawned workers: each warms
        itself when it starts (:func:`_start_worker`), all at once, nothing here. Call
        before the first submit; a warm-up that raises is left to the runs to report."""
        self._warm = (warm_fn, params)
        if self._pool is None and start_method() == "fork":
            try:
                warm_fn(params)
            except Exception:  # noqa: S110 - the runs themselves record what fails
                pass

    def close(self, kill: bool = False) -> None:
        """Shut the pool down; ``kill`` first SIGKILLs its workers (Ctrl-C, a dead worker).
        Either way the pool is joined and its queues released before this returns: the
        interrupted CLI leaves with ``os._exit``, and queues left to their finalizers would
        make multiprocessing's resource tracker warn about leaked semaphores."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if kill:
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.kill()
        pool.shutdown(wait=True, cancel_futures=True)
        for queue in (getattr(pool, "_call_queue", None), getattr(pool, "_result_queue", None)):
            if queue is not None:
                queue.close()
                queue.join_thread()
        del pool
        gc.collect()  # the SemLocks unregister from the resource tracker as they are freed


class _Call:
    """A deferred call (hashable by identity, like a future)."""

    def __init__(self, run, params, model_version):
        self.run, self.params, self.model_version = run, params, model_version


class InlineExecutor:
    """Runs each point in this process when it is waited for (``--workers 0``: debugging,
    tests, and machines where starting processes costs more than the runs)."""

    name = "this process"
    workers = 1

    def submit(self, run, params, model_version):
        return _Call(run, params, model_version)

    def wait_any(self, futures: Iterable) -> set:
        return {next(iter(futures))}

    def outcome(self, future) -> dict[str, Any]:
        return execute_point(future.run, future.params, future.model_version)

    def warm(self, warm_fn, params) -> None:
        """This process is the worker: its first run loads (or compiles) the kernels."""

    def close(self, kill: bool = False) -> None:
        """Nothing to release."""


class DaskExecutor:
    """Runs on a ``distributed.Client``; results come back to the calling process."""

    name = "dask"

    def __init__(self, client):
        self.client = client
        self.workers = max(1, sum(client.nthreads().values()))
        self._in_flight: set = set()  # submitted, outcome not yet taken

    def submit(self, run, params, model_version):
        future = self.client.submit(execute_point, run, params, model_version, pure=False)
        self._in_flight.add(future)
        return future

    def wait_any(self, futures: Iterable) -> set:
        from distributed import wait

        done, _ = wait(list(futures), return_when="FIRST_COMPLETED")
        return set(done)

    def outcome(self, future) -> dict[str, Any]:
        self._in_flight.discard(future)
        try:
            return future.result()
        except Exception as exc:  # a lost worker or a cancelled task
            return {"status": "failed", "error": f"dask task failed ({one_line(exc)})",
                    "results": {}, "wall_seconds": None}

    def warm(self, warm_fn, params) -> None:
        """Load (or compile, on a machine that has no cache yet) the kernels on every worker
        once, before the runs."""
        if warm_fn is not None:
            self.client.run(warm_fn, params)

    def close(self, kill: bool = False) -> None:
        """The client belongs to the caller: leave it open. ``kill`` (Ctrl-C, SIGTERM,
        SIGHUP) cancels the runs this sweep submitted that have not come back, so that the
        cluster does not compute them for nobody (a task already running on a worker
        thread finishes there, as dask cannot stop a thread; its result is dropped)."""
        futures, self._in_flight = list(self._in_flight), set()
        if kill and futures:
            try:
                self.client.cancel(futures, force=True)
            except Exception:  # noqa: S110 - a client that lost its scheduler: nothing runs
                pass


#: the address schemes of a dask scheduler (its web dashboard is http://, not one of them)
SCHEDULER_SCHEMES = ("tcp", "tls", "ucx", "ws", "wss")
_ADDRESS = re.compile(r"(?P<scheme>[a-z]+)://(?P<host>\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+)"
                      r":(?P<port>[0-9]+)")


def check_scheduler_address(address: str) -> str:
    """``address`` if it reads SCHEME://HOST:PORT with a scheme of
    :data:`SCHEDULER_SCHEMES` and a port in 1..65535, else a one-line ParameterError (checked
    before any work, and before dask parses it: its own errors are tracebacks)."""
    from ..errors import ParameterError

    form = f"SCHEME://HOST:PORT with SCHEME one of {', '.join(SCHEDULER_SCHEMES)}, e.g. " \
           f"tcp://127.0.0.1:8786"
    match = _ADDRESS.fullmatch(address.strip())
    if match is None:
        raise ParameterError(f"--scheduler must be {form}, got {address!r}")
    if match["scheme"] not in SCHEDULER_SCHEMES:
        hint = " (http is the dashboard; the scheduler listens on tcp)" if \
            match["scheme"].startswith("http") else ""
        raise ParameterError(f"--scheduler must be {form}, got {address!r}{hint}")
    if not 1 <= int(match["port"]) <= 65535:
        raise ParameterError(f"--scheduler port must be in [1, 65535], got {address!r}")
    return address.strip()


def connect(address: str):
    """A ``distributed.Client`` of the scheduler at ``address`` (one-line ParameterError for
    a malformed address, when dask.distributed is missing or the scheduler does not answer
    within 10 s)."""
    from ..errors import ParameterError

    address = check_scheduler_address(address)
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("--scheduler needs dask.distributed: pip install "
                             "'stokesfil[sweep]'") from None
    try:
        return Client(address, timeout=10)
    except (OSError, ValueError, TypeError) as exc:  # TimeoutError is an OSError
        raise ParameterError(f"--scheduler {address}: cannot connect ({one_line(exc)})") \
            from None
