"""The signals that end a command, and the process a run directory records.

Ctrl-C (SIGINT), ``kill`` / ``timeout`` / a batch scheduler (SIGTERM) and a terminal that
went away (SIGHUP) all end a command the same orderly way: Python raises
``KeyboardInterrupt`` for SIGINT, and :func:`install` makes SIGTERM and SIGHUP raise
:class:`Terminated`, a subclass of it that carries the signal. Every path that honours
Ctrl-C honours them too: a compiled loop returns to Python between chunks (or runs in a
worker thread while the main thread waits in short joins), the sweep kills its pool, a run
directory is marked (``interrupted`` for SIGINT, ``terminated`` for the others) and the
command exits with 128 + the signal number (130, 143, 129), as a shell reports a command
that the signal ended.

A signal the parent process ignores (``nohup`` ignores SIGHUP, a background job inherits
SIGINT ignored) stays ignored: the launcher asked for that.

:func:`process_identity` and :func:`process_state` let a run directory say whether the
process that marked it ``running`` is still alive: by its process id, its start time (a
reused process id is another process) and the host.
"""

from __future__ import annotations

import os
import signal
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

#: the signals that end a command as Ctrl-C does (SIGINT is Python's own)
ENDING_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: the exit codes of a command one of them ended (128 + the signal number)
SIGNAL_EXIT_CODES = tuple(128 + int(s) for s in ENDING_SIGNALS)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived: the command ends as after Ctrl-C. ``signum``: the signal."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated(signum)


def install() -> None:
    """Make SIGTERM and SIGHUP raise :class:`Terminated` in the main thread (call it from
    the main thread), unless the process inherited them ignored."""
    for signum in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(signum) is not signal.SIG_IGN:
            signal.signal(signum, _raise_terminated)


@contextmanager
def ending_signals_blocked() -> Iterator[None]:
    """Block the ending signals in this thread for the block (one that arrives meanwhile is
    delivered when it ends). A process started inside inherits the mask, so a signal sent
    to the whole process group while it starts stays pending in it until it has chosen to
    ignore it (:func:`ignore_in_worker`); multiprocessing's resource tracker, which ignores
    SIGINT and SIGTERM itself, keeps SIGHUP blocked for good."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, ENDING_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def ignore_in_worker() -> None:
    """In a sweep's pool worker (started inside :func:`ending_signals_blocked`): ignore every
    ending signal, then unblock them. They are the parent's to handle (a batch scheduler or
    a hung-up terminal signals the whole process group): the parent kills its workers, and a
    worker that died of the signal first would be recorded as a failed run."""
    for signum in ENDING_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, ENDING_SIGNALS)


def signal_of(exc: KeyboardInterrupt) -> int:
    """The signal that raised ``exc``: its own for :class:`Terminated`, else SIGINT."""
    return getattr(exc, "signum", int(signal.SIGINT))


def signal_name(exc: KeyboardInterrupt) -> str:
    """'SIGINT', 'SIGTERM' or 'SIGHUP'."""
    return signal.Signals(signal_of(exc)).name


def exit_code(exc: KeyboardInterrupt) -> int:
    """128 + the signal number: 130 (SIGINT), 143 (SIGTERM), 129 (SIGHUP)."""
    return 128 + signal_of(exc)


def ending_line(exc: KeyboardInterrupt) -> str:
    """The command's last line: 'interrupted' (Ctrl-C) or 'terminated by SIGTERM'."""
    if isinstance(exc, Terminated):
        return f"terminated by {signal_name(exc)}"
    return "interrupted"


def _start_ticks(pid: int) -> int | None:
    """The start time of process ``pid`` in clock ticks after boot (Linux /proc), or None
    where it cannot be read."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read()
    except OSError:
        return None
    # the command name (field 2) may hold spaces and parentheses: fields follow the last ')'
    fields = stat[stat.rfind(b")") + 2:].split()
    try:
        return int(fields[19])  # field 22 of the whole line
    except (IndexError, ValueError):
        return None


def process_identity() -> dict[str, Any]:
    """What a run directory records about this process: ``pid``, ``host`` and, on Linux,
    ``pid_start`` (its start in clock ticks after boot)."""
    identity: dict[str, Any] = {"pid": os.getpid(), "host": socket.gethostname()}
    ticks = _start_ticks(os.getpid())
    if ticks is not None:
        identity["pid_start"] = ticks
    return identity


#: :func:`process_state` answers
ALIVE, GONE, UNKNOWN = "alive", "gone", "unknown"


def process_state(record: dict[str, Any]) -> tuple[str, str]:
    """Whether the process a record's :func:`process_identity` fields name is alive:
    (:data:`ALIVE` | :data:`GONE` | :data:`UNKNOWN`, why, in words)."""
    pid, host = record.get("pid"), record.get("host")
    if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
        return UNKNOWN, "no process id is recorded"
    if not isinstance(host, str):
        return UNKNOWN, f"pid {pid} is recorded without its host"
    if host != socket.gethostname():
        return UNKNOWN, (f"it ran as pid {pid} on host {host}, which cannot be checked from "
                         f"{socket.gethostname()}")
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return GONE, f"pid {pid} on {host} no longer exists"
    except PermissionError:
        pass  # alive, another user's
    except OSError as exc:
        return UNKNOWN, f"pid {pid} on {host} cannot be checked ({exc.strerror})"
    recorded = record.get("pid_start")
    ticks = _start_ticks(pid)
    if isinstance(recorded, int) and ticks is not None and ticks != recorded:
        return GONE, f"pid {pid} on {host} is now another process"
    if ticks is not None and _is_zombie(pid):
        return GONE, f"pid {pid} on {host} has exited"
    return ALIVE, f"pid {pid} on {host} is still running"


def _is_zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read()
    except OSError:
        return False
    return stat[stat.rfind(b")") + 2:][:1] in (b"Z", b"X")
