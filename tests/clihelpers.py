"""Helpers the CLI tests share: run a command in this process, read its one error line,
start a child process that a test will signal."""

from __future__ import annotations

import signal
import sqlite3
from pathlib import Path

import pytest

from stokesfil.cli import main
from stokesfil.integrators.registry import EXTRA_IMPORTS

#: the signals the CLI ends its work on; a child that a test signals gets them at default
HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def default_signal_dispositions() -> None:
    """``preexec_fn`` of a child process that a test will signal: the dispositions the
    child would have in a terminal, whatever this process inherited. A job started in the
    background by a non-interactive shell (a CI runner, ``cmd &``, ``nohup``) inherits
    SIGINT (and under nohup SIGHUP) as ignored, and an ignored disposition is inherited
    again by every child: Python then installs no KeyboardInterrupt handler at all."""
    for signum in HANDLED_SIGNALS:
        signal.signal(signum, signal.SIG_DFL)


def run_cli(argv: list[str]) -> int:
    """``stokesfil ARGV`` in this process; its exit code (argparse's exits included)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def one_error_line(capsys) -> str:
    """The single stderr line of a refused command (fails on a traceback or more lines)."""
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(("stokesfil: error: ", "stokesfil sweep: error: ")), lines[0]
    return lines[0]


def skip_without_extra(requires: str | None) -> None:
    """Skip the test when the optional extra a method requires (``info.requires``, pip
    install 'stokesfil[...]') is not installed."""
    if requires:
        pytest.importorskip(EXTRA_IMPORTS.get(requires, requires))


class CountedCalls:
    """A compiled loop (a numba dispatcher) that counts its calls in ``calls``; compiling
    it ahead of a run (``compile``) is passed through uncounted."""

    def __init__(self, dispatcher):
        self.dispatcher = dispatcher
        self.calls = 0

    def compile(self, signature):
        return self.dispatcher.compile(signature)

    def __call__(self, *args):
        self.calls += 1
        return self.dispatcher(*args)


# ------------------------------------------------- processes and stores read from /proc

def process_parents() -> dict[int, int]:
    """Every process id of this machine with its parent's (Linux: /proc)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            found[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    return found


def descendants(pid: int) -> set[int]:
    """Process ids whose parent chain reaches pid (from /proc)."""
    parents = process_parents()
    found, frontier = set(), {pid}
    while frontier:
        frontier = {c for c, p in parents.items() if p in frontier} - found
        found |= frontier
    return found


def alive(pid: int) -> bool:
    """pid exists and is not a zombie (Linux: /proc)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def row_count(path: Path) -> int:
    """Rows of a sweep store, read-only (0 while it does not exist or cannot be read)."""
    if not path.exists():
        return 0
    try:
        conn = sqlite3.connect(f"{path.as_uri()}?mode=ro", uri=True)
        try:
            return conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        finally:
            conn.close()
    except sqlite3.Error:
        return 0
