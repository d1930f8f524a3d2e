"""Run outputs that never look like a finished run they are not.

A run directory (``stokesfil run --out DIR``) holds ``summary.json`` and the files it lists
(``trajectory.npz``, ``beat.png``, ...). :class:`RunDirectory` writes them so that:

* every file goes to a temporary name in the same directory and is renamed into place
  (``os.replace``, atomic on POSIX): a killed run leaves the old file or the new one, never a
  truncated one;
* when the run starts (every input check passed) the outputs of an earlier run there are
  removed and ``summary.json`` says ``"status": "running"``; it is written again **last**,
  after every other file, with ``"status": "ok"``. A run killed at any point leaves
  ``"running"``, never an earlier run's ``"ok"`` next to files of two runs;
* a run that fails writes ``"status": "failed"`` (``"interrupted"`` for Ctrl-C,
  ``"terminated"`` for SIGTERM and SIGHUP, with ``"signal"``) with the error;
* the ``"running"`` summary records the process (``pid``, ``host``, its start time): a
  run killed without a word (SIGKILL, a crash, a reboot) leaves ``"running"``, and a rerun
  into the directory says that run is gone (:meth:`RunDirectory.earlier_run`), or refuses
  while it still runs on this host.

Input refused before the run starts (exit 2) touches nothing.
"""

from __future__ import annotations

import datetime
import json
import os
import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .errors import ParameterError
from .jsonio import write_json
from .signals import (
    ALIVE,
    GONE,
    Terminated,
    ending_signals_blocked,
    process_identity,
    process_state,
    signal_name,
)

SUMMARY = "summary.json"
STATUS_RUNNING, STATUS_OK, STATUS_FAILED, STATUS_INTERRUPTED, STATUS_TERMINATED = (
    "running", "ok", "failed", "interrupted", "terminated")
#: files any run writes, removed with an earlier run's outputs even if its summary is lost
RUN_FILES = (SUMMARY, "trajectory.npz", "beat.png")
_PARTIAL = ".partial-"


#: directories :func:`make_directory` created in this process, newest last
_CREATED: list[Path] = []


def make_directory(path: str | Path) -> Path:
    """``mkdir -p path``, remembering each directory it creates, so that a command refused
    after checking its outputs (and before writing one) can leave nothing behind
    (:func:`remove_unused_directories`). OSError as mkdir raises it."""
    path = Path(path)
    missing = []
    for parent in (path, *path.parents):
        if parent.exists():
            break
        missing.append(parent)
    path.mkdir(parents=True, exist_ok=True)
    _CREATED.extend(reversed(missing))
    return path


def remove_unused_directories() -> None:
    """Remove the directories :func:`make_directory` created that are still empty (the
    command that made them was refused before it wrote anything), deepest first."""
    while _CREATED:
        path = _CREATED.pop()
        try:
            path.rmdir()  # only an empty directory goes
        except OSError:
            pass


@contextmanager
def atomic_path(final: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``final`` (same suffix, so writers that read it still
    work); rename it to ``final`` when the block ends, remove it if the block raises."""
    final = Path(final)
    tmp = final.with_name(f".{final.stem}{_PARTIAL}{os.getpid()}{final.suffix}")
    try:
        yield tmp
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()


def _fork_writer(final: Path, writer: Callable[[Path], Any]) -> int | None:
    """Fork a child that writes ``final`` atomically and exits 0, or 1 on any error (which
    the parent reproduces by writing the file itself); the child's pid, None if fork fails."""
    try:
        pid = os.fork()
    except OSError:
        return None
    if pid:
        return pid
    code = 1
    try:
        with atomic_path(final) as tmp:
            writer(tmp)
        code = 0
    except BaseException:  # noqa: S110 - the parent writes the file again and raises
        pass
    finally:
        os._exit(code)


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


class RunDirectory:
    """The output directory of one run (module docstring).

    ``check()`` before any work (ParameterError, one line, for a path that is a file or
    cannot be created or written); ``begin(info)`` when the run starts; ``write(name, fn)``
    for each output, ``fn(path)`` writing it; then ``finish(summary)`` or ``fail(exc)``.
    """

    def __init__(self, path: str | Path, option: str = "--out"):
        self.path = Path(path)
        self.option = option
        self.begun = False
        self.files: list[str] = []
        self.info: dict[str, Any] = {}
        self.replaced: list[str] = []  # names of an earlier run's files that begin() removed
        #: what check() found of an earlier run left "running" here (None: no such run)
        self.earlier_note: str | None = None

    def check(self) -> RunDirectory:
        where = f"{self.option} {self.path}"
        if self.path.exists() and not self.path.is_dir():
            raise ParameterError(f"{where} is a file; it must name a directory")
        try:
            make_directory(self.path)
        except OSError as exc:
            raise ParameterError(f"{where}: cannot create the directory ({exc.strerror})"
                                 ) from None
        probe = self.path / f".write-test{_PARTIAL}{os.getpid()}"
        try:
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            raise ParameterError(f"{where} is not writable ({exc.strerror})") from None
        self.earlier_note = self.earlier_run()
        return self

    def read_summary(self) -> dict[str, Any] | None:
        """The summary.json here as a dict, None if there is none or it is not one."""
        try:
            record = json.loads((self.path / SUMMARY).read_text())
        except (OSError, ValueError):
            return None
        return record if isinstance(record, dict) else None

    def earlier_run(self) -> str | None:
        """A sentence about an earlier run that left ``"running"`` here and is gone (killed
        without a word) or cannot be checked (another host, no process recorded); None when
        there is no such run. ParameterError (one line) while that run's process is alive
        on this host: two runs would write the same files."""
        record = self.read_summary()
        if record is None or record.get("status") != STATUS_RUNNING:
            return None
        state, why = process_state(record)
        started = record.get("started", "at an unrecorded time")
        where = f"{self.option} {self.path}"
        if state == ALIVE and record.get("pid") == os.getpid():  # Python API, same process
            return (f"the earlier run in {self.path} (started {started}) was left running by "
                    f"this process and never finished; its outputs are replaced")
        if state == ALIVE:
            raise ParameterError(f"{where} is being written by a run that is still running "
                                 f"({why}, started {started}): wait for it, stop it, or give "
                                 f"another {self.option}")
        if state == GONE:
            return (f"the earlier run in {self.path} (started {started}) is gone: {why}, and "
                    f"it never finished (killed, crashed or its machine restarted); its "
                    f"outputs are replaced")
        return (f"the earlier run in {self.path} (started {started}) is marked running but "
                f"cannot be checked: {why}; its outputs are replaced")

    def earlier_outputs(self) -> list[Path]:
        """Files of an earlier run here: the standard names, those its summary lists, and
        temporary files a killed write left behind. Nothing else is touched."""
        names = set(RUN_FILES)
        try:
            listed = (self.read_summary() or {}).get("files", [])
            names.update(n for n in listed if isinstance(n, str) and Path(n).name == n)
        except TypeError:  # files is not a list
            pass
        found = [self.path / n for n in sorted(names) if (self.path / n).is_file()]
        found += sorted(p for p in self.path.glob(f".*{_PARTIAL}*") if p.is_file())
        return found

    def _summary(self, status: str, **fields: Any) -> None:
        record = {"status": status, **self.info, **fields, "files": [SUMMARY, *self.files]}
        with atomic_path(self.path / SUMMARY) as tmp:
            write_json(tmp, record, indent=2)

    def begin(self, info: dict[str, Any]) -> None:
        """The run starts: remove an earlier run's outputs, mark the directory running.
        ``begun`` is set before the running summary is written: a signal that arrived
        between the two once left "running" behind (fail() rewrites the summary only once
        begun); the ending signals also wait while the earlier outputs are removed."""
        with ending_signals_blocked():
            self.info = {"command": ["stokesfil", *sys.argv[1:]], "started": _now(),
                         **process_identity(), **info}
            earlier = self.earlier_outputs()  # before the summary that lists them goes
            self.begun = True
            self._summary(STATUS_RUNNING)  # first: the old "ok" goes at once
            for old in earlier:
                if old.name != SUMMARY:
                    old.unlink()
            self.replaced = [p.name for p in earlier]

    def write(self, name: str, writer: Callable[[Path], Any]) -> Path:
        """Write one output atomically: writer(temporary path), then rename to name."""
        final = self.path / name
        with atomic_path(final) as tmp:
            writer(tmp)
        self.files.append(name)
        return final

    def write_all(self, jobs: list[tuple[str, Callable[[Path], Any]]],
                  meanwhile: Callable[[], Any] | None = None) -> list[Path]:
        """Write several outputs at once, as :meth:`write` would one after the other: on
        Linux with more than one core free, each job but the first runs in a
        forked child (drawing a figure is CPU-bound Python; a child inherits the modules
        this process imported), at most one child per core, and the rest here. A child
        that fails, and every job where forking is not possible, is written here, so an
        error is raised as :meth:`write` raises it. ``meanwhile`` runs here once the
        children are started, before the jobs written here (work the outputs do not need,
        such as the run's summary). Children still running when this process is
        interrupted, or when ``meanwhile`` raises, are killed."""
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
            (os.cpu_count() or 1)
        children: dict[int, tuple[str, Callable[[Path], Any]]] = {}
        here = list(jobs)
        try:
            # Linux only: on macOS a forked child of a process that has loaded system
            # frameworks may crash (why multiprocessing spawns there)
            if sys.platform.startswith("linux") and cores > 1:
                for name, writer in jobs[1:][:cores]:
                    pid = _fork_writer(self.path / name, writer)
                    if pid is None:  # fork refused (no memory, process limit): write here
                        break
                    children[pid] = (name, writer)
                    here.remove((name, writer))
            if meanwhile is not None:
                meanwhile()
            for name, writer in here:
                with atomic_path(self.path / name) as tmp:
                    writer(tmp)
            while children:
                pid = next(iter(children))
                _, status = os.waitpid(pid, 0)  # only our children: others are not ours
                name, writer = children.pop(pid)
                if os.waitstatus_to_exitcode(status) != 0:
                    with atomic_path(self.path / name) as tmp:  # its error is raised here
                        writer(tmp)
        finally:
            for pid in children:
                try:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                except OSError:
                    pass
            # listed even after an error, so that fail() removes what was written
            self.files.extend(name for name, _ in jobs)
        return [self.path / name for name, _ in jobs]

    def finish(self, summary: dict[str, Any]) -> Path:
        """Last: summary.json with status ok and the list of files written."""
        self._summary(STATUS_OK, **summary, finished=_now())
        return self.path / SUMMARY

    def fail(self, exc: BaseException) -> Path | None:
        """summary.json with status failed (interrupted for Ctrl-C, terminated for SIGTERM
        and SIGHUP) and the error; the files of the failed run written so far are removed
        (none of them is a result)."""
        if not self.begun:
            return None
        for name in self.files:
            (self.path / name).unlink(missing_ok=True)
        self.files = []
        fields: dict[str, Any] = {}
        if isinstance(exc, Terminated):
            status, error = STATUS_TERMINATED, f"terminated by {signal_name(exc)}"
            fields["signal"] = signal_name(exc)
        elif isinstance(exc, KeyboardInterrupt):
            status, error = STATUS_INTERRUPTED, "interrupted (Ctrl-C / SIGINT)"
            fields["signal"] = signal_name(exc)
        else:
            status, error = STATUS_FAILED, str(exc) or repr(exc)
        self._summary(status, error=error, **fields, finished=_now())
        return self.path / SUMMARY
