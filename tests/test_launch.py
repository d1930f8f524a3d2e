"""The suite passes however it is launched: the tests that signal a child process (marked
``signals``) run here in a pytest launched as a background job is, with SIGINT and SIGHUP
inherited as ignored (what ``cmd &`` in a non-interactive shell, ``nohup`` and many CI runners
give a job). A session that runs this test leaves them out of its own run
(tests/conftest.py), so each runs once; run their files alone and they run directly."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import conftest  # tests/conftest.py: its pre-compile helpers
import pytest

REPO = Path(__file__).resolve().parents[1]


def ignore_sigint_and_sighup() -> None:
    """``preexec_fn``: the dispositions of a background job started by ``nohup cmd &``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)


def test_the_signal_tests_pass_with_sigint_inherited_as_ignored():
    """A pytest whose SIGINT and SIGHUP are ignored from birth runs every ``signals`` test
    (each starts its child with the dispositions of a terminal) and they all pass: the
    summary line counts passed and deselected tests only, so none selected was skipped."""
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_XDIST_WORKER"}
    # the files that hold signals tests (another module's own skip, e.g. for an optional
    # extra that is not installed, would show in the summary although none of its tests
    # is selected)
    files = sorted(str(p.relative_to(REPO)) for p in (REPO / "tests").glob("test_*.py")
                   if "pytest.mark.signals" in p.read_text())
    assert files, "no test is marked signals"
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-m", "signals", "-n", "0", "-p", "no:cacheprovider",
         "-q", *files], cwd=REPO, env=env, stdin=subprocess.DEVNULL, capture_output=True,
        text=True, timeout=900, preexec_fn=ignore_sigint_and_sighup)
    report = proc.stdout[-3000:] + proc.stderr[-2000:]
    assert proc.returncode == 0, report
    summary = proc.stdout.strip().splitlines()[-1]
    outcomes = dict((word, int(n)) for n, word in re.findall(r"(\d+) (\w+)", summary))
    assert set(outcomes) == {"passed", "deselected"}, report
    assert outcomes["passed"] >= 5, report  # Ctrl-C (3), SIGTERM and SIGHUP of a run


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGHUP])
def test_a_child_started_for_signalling_gets_the_default_disposition(signum):
    """The helper the signal tests start their children with undoes an inherited
    SIG_IGN: the child reports SIG_DFL although its parent ignored the signal."""
    # Python replaces a default SIGINT by its KeyboardInterrupt handler, an ignored one not
    probe = (f"import signal; h = signal.getsignal({int(signum)}); "
             "print(h == signal.SIG_DFL or h is signal.default_int_handler)")
    script = ("import signal, subprocess, sys\n"
              "sys.path.insert(0, 'tests')\n"
              "from clihelpers import default_signal_dispositions\n"
              f"signal.signal({int(signum)}, signal.SIG_IGN)\n"
              f"plain = subprocess.run([sys.executable, '-c', {probe!r}], capture_output=True,"
              " text=True).stdout.strip()\n"
              f"reset = subprocess.run([sys.executable, '-c', {probe!r}], capture_output=True,"
              " text=True, preexec_fn=default_signal_dispositions).stdout.strip()\n"
              "print(plain, reset)\n")
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["False", "True"], proc.stdout


def test_the_pre_compile_is_awaited_once_stopped_at_an_early_end_and_a_failure_is_said(capsys):
    """tests/conftest.py: the controller waits for the pre-compile processes when the first
    worker has collected (a second call finds nothing to wait for); a session that ends
    before that kills them without calling it a failure; a process that failed is reported
    with its stderr."""
    class Config:
        stash = pytest.Stash()

    config = Config()
    config.stash[conftest._PREWARM_KEY] = [conftest.start_prewarm("pass"),
                                     conftest.start_prewarm("import sys; sys.exit('boom')")]
    conftest._finish_prewarm(config)
    assert config.stash[conftest._PREWARM_KEY] == []
    err = capsys.readouterr().err
    assert "pre-compiling failed" in err and "boom" in err
    conftest._finish_prewarm(config)  # nothing left to wait for
    slow = conftest.start_prewarm("import time; time.sleep(60)")
    config.stash[conftest._PREWARM_KEY] = [slow]
    conftest._finish_prewarm(config, abandon=True)
    assert slow.returncode == -signal.SIGKILL
    assert capsys.readouterr().err == ""
