"""SIGTERM and SIGHUP end a run, a sweep and a study as Ctrl-C does (issue 34, cause I):
outputs marked ``terminated``, exit 128 + the signal, stores consistent, no worker left;
a run killed without a word (SIGKILL) is recognised as gone by the next run into its
directory, from the process id and host its summary records.

Every child starts with SIGINT, SIGTERM and SIGHUP at their defaults and in a process group
of its own (what the test runner inherited does not matter), and is signalled only after a
marker shows it started: its ``running`` summary, a committed row, its pool workers. The
runs are long (T = 5000, minutes of work) so the signal always comes first; the timeouts
only guard against a hang.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from clihelpers import (
    alive,
    default_signal_dispositions,
    one_error_line,
    process_parents,
    row_count,
    run_cli,
    skip_without_extra,
)

from stokesfil.integrators import registry
from stokesfil.output import RunDirectory
from stokesfil.signals import (
    GONE,
    UNKNOWN,
    Terminated,
    exit_code,
    process_identity,
    process_state,
)
from stokesfil.sweep.store import Store

REPO = Path(__file__).resolve().parents[1]
#: a guard against a hang, never reached by a working command
HANG_SECONDS = 600
LONG_T = "5000"

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def spawn(args: list[str]) -> subprocess.Popen:
    """``python -m stokesfil ARGS`` from this tree, signals at their defaults, in a process
    group of its own (its id is its pid)."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.Popen([sys.executable, "-m", "stokesfil", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=default_signal_dispositions, process_group=0)


def wait_for(proc: subprocess.Popen, started, what: str) -> None:
    """Poll ``started()`` until true; fail (with the child's output) if the child ends first
    or nothing shows within HANG_SECONDS."""
    deadline = time.monotonic() + HANG_SECONDS
    while not started():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            out, err = proc.communicate()
            pytest.fail(f"no {what} (exit {proc.returncode}): {err.decode()[-2000:]}")
        time.sleep(0.05)


def finish(proc: subprocess.Popen) -> str:
    """Wait for the signalled child; its stderr."""
    try:
        _, err = proc.communicate(timeout=HANG_SECONDS)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        pytest.fail("no exit after the signal: " + err.decode()[-2000:])
    return err.decode()


def summary_status(out: Path) -> str | None:
    try:
        return json.loads((out / "summary.json").read_text()).get("status")
    except (OSError, ValueError):  # not written yet (it is replaced whole: never partial)
        return None


def pool_workers(pid: int) -> set[int]:
    """The multiprocessing workers among pid's children: those seen twice, 0.2 s apart (a
    fork that is about to exec another program, as the start of the resource tracker, is
    not one)."""
    first = _worker_children(pid)
    if not first:
        return first
    time.sleep(0.2)
    return first & _worker_children(pid)


def _worker_children(pid: int) -> set[int]:
    """pid's children that look like pool workers: spawned ones (``spawn_main`` in their
    command line) and forked ones (the parent's own command line; the pool forks on Linux),
    not the resource tracker."""
    workers = set()
    try:
        own = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return workers
    for child, parent in process_parents().items():
        if parent == pid:
            try:
                cmdline = Path(f"/proc/{child}/cmdline").read_bytes()
            except OSError:
                continue
            if b"spawn_main" in cmdline or cmdline == own:
                workers.add(child)
    return workers


def assert_no_orphans(workers: set[int]) -> None:
    assert workers, "the command had started no pool worker"
    deadline = time.monotonic() + 30
    while any(alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in workers), "pool workers outlived the command"


SIGNALS = [pytest.param(signal.SIGTERM, id="SIGTERM"), pytest.param(signal.SIGHUP, id="SIGHUP")]


@pytest.mark.signals
@pytest.mark.parametrize("signum", SIGNALS)
def test_signal_ends_a_run_marked_terminated(signum, tmp_path):
    out = tmp_path / "out"
    proc = spawn(["run", "--T", LONG_T, "--quiet", "--no-figures", "--out", str(out)])
    wait_for(proc, lambda: summary_status(out) == "running", "running summary")
    os.kill(proc.pid, signum)
    err = finish(proc)
    assert proc.returncode == 128 + signum, err
    name = signal.Signals(signum).name
    assert err.rstrip().splitlines()[-1] == f"stokesfil: terminated by {name}"
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["status"], summary["signal"]) == ("terminated", name)
    assert summary["error"] == f"terminated by {name}"
    assert (summary["pid"], summary["host"]) == (proc.pid, socket.gethostname())
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]  # no partial output


#: a run no compiled peer ends within HANG_SECONDS on any CPU (one filament, M_b = 1:
#: about 23 min for CVODE and 50 min for LSODA on a Zen 5 core), samples 1 T apart
COMPILED_PEER_RUN = ["--T", "100000", "--sample-dt", "1", "--quiet", "--no-figures"]


# not marked signals: tests/test_launch.py's rerun of those may skip none, and this one
# skips without the optional extra of its peer (its child's dispositions are set by spawn)
@pytest.mark.parametrize("method", [
    "cvode-compiled",
    # numbalsoda's loop compiles in minutes on a cold cache (tests/test_lsoda_compiled.py)
    pytest.param("lsoda-compiled", marks=pytest.mark.slow)])
def test_a_compiled_peer_ends_at_a_signal_before_its_run_does(method, tmp_path):
    """The compiled peers' loops have no Python in them: they return to it every 2,000
    steps (CVODE) or chunk of the sample grid (LSODA), where the signal is handled. (Before,
    a run without a progress bar was one compiled call, and SIGTERM waited for T: this run
    would have outlasted HANG_SECONDS.)"""
    skip_without_extra(registry.get(method).info.requires)
    out = tmp_path / "out"
    proc = spawn(["run", "--integrator", method, *COMPILED_PEER_RUN, "--out", str(out)])
    wait_for(proc, lambda: summary_status(out) == "running", "running summary")
    time.sleep(0.5)  # into the compiled loop (the summary is written just before it)
    os.kill(proc.pid, signal.SIGTERM)
    err = finish(proc)
    assert proc.returncode == 143, err
    assert err.rstrip().splitlines()[-1] == "stokesfil: terminated by SIGTERM"
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["status"], summary["signal"]) == ("terminated", "SIGTERM")


@pytest.mark.parametrize("signum", SIGNALS)
def test_signal_to_the_process_group_ends_a_sweep_with_its_rows_and_no_workers(signum,
                                                                                tmp_path):
    """A short run (T = 0.2) and a long one on one pool worker; the signal goes to the whole
    group (as a batch scheduler or a hung-up terminal sends it) once the short run's row is
    committed: the sweep exits 128 + signum, the worker is gone, the store holds exactly the
    short run (valid, not recorded as failed) and a resumed sweep would compute only the
    long one."""
    store = tmp_path / "runs.sqlite"
    grid = ["sweep", "--kind", "filament", "--T", f"0.2,{LONG_T}", "--quiet", "--store",
            str(store)]
    proc = spawn([*grid, "--workers", "1"])
    wait_for(proc, lambda: row_count(store) >= 1 and pool_workers(proc.pid),
             "committed row")
    workers = pool_workers(proc.pid)
    os.killpg(proc.pid, signum)
    err = finish(proc)
    assert proc.returncode == 128 + signum, err
    assert err.rstrip().splitlines()[-1] == \
        f"stokesfil: terminated by {signal.Signals(signum).name}"
    assert_no_orphans(workers)
    with Store(store) as db:  # opens for writing: consistent, and no lock left behind
        rows = db.rows()
    assert [(r["status"], r["params"]["T"]) for r in rows] == [("ok", 0.2)]
    dry = subprocess.run([sys.executable, "-m", "stokesfil", *grid, "--dry-run"],
                         capture_output=True, text=True, timeout=HANG_SECONDS,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    assert dry.stdout.splitlines()[-1] == f"2 runs in the grid, 1 in {store}, 1 to run"


@pytest.mark.parametrize("signum", SIGNALS)
def test_signal_ends_a_study_with_a_consistent_store_and_no_workers(signum, tmp_path):
    out = tmp_path / "conv"
    store = out / "converge.sqlite"
    proc = spawn(["study", "converge", "--param", "N", "--values", "10,20,40", "--T",
                  LONG_T, "--workers", "1", "--quiet", "--out", str(out)])
    wait_for(proc, lambda: store.exists() and pool_workers(proc.pid), "study's pool")
    workers = pool_workers(proc.pid)
    os.kill(proc.pid, signum)
    err = finish(proc)
    assert proc.returncode == 128 + signum, err
    assert err.rstrip().splitlines()[-1] == \
        f"stokesfil: terminated by {signal.Signals(signum).name}"
    assert_no_orphans(workers)
    with Store(store) as db:
        assert db.rows() == []  # no run of T = 5000 finished, and none is recorded failed
    assert not (out / "converge.json").exists()


def test_sigkill_leaves_running_and_the_rerun_says_the_run_is_gone(tmp_path, capsys):
    out = tmp_path / "out"
    proc = spawn(["run", "--T", LONG_T, "--quiet", "--no-figures", "--out", str(out)])
    wait_for(proc, lambda: summary_status(out) == "running", "running summary")
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=HANG_SECONDS)
    assert proc.returncode == -signal.SIGKILL
    assert summary_status(out) == "running"
    assert run_cli(["run", "--T", "0.05", "--quiet", "--no-figures", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert (f"note: the earlier run in {out} (started " in err and
            f"is gone: pid {proc.pid} on {socket.gethostname()} no longer exists, and it "
            "never finished" in err), err
    assert summary_status(out) == "ok"


# --- the process a running summary names ------------------------------------------------

def write_running(out: Path, **identity) -> None:
    out.mkdir()
    (out / "summary.json").write_text(json.dumps(
        {"status": "running", "started": "2026-01-01T00:00:00+00:00", **identity}))


def test_a_run_still_alive_on_this_host_is_not_overwritten(tmp_path, capsys):
    """A live process (a child sleeping) with the identity recorded: the rerun is refused
    with one line and touches nothing."""
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    try:
        ticks = int(Path(f"/proc/{sleeper.pid}/stat").read_text().rsplit(")", 1)[1]
                    .split()[19])
        out = tmp_path / "out"
        write_running(out, pid=sleeper.pid, host=socket.gethostname(), pid_start=ticks)
        before = (out / "summary.json").read_text()
        assert run_cli(["run", "--T", "0.05", "--quiet", "--out", str(out)]) == 2
        line = one_error_line(capsys)
        assert line == (f"stokesfil: error: --out {out} is being written by a run that is "
                        f"still running (pid {sleeper.pid} on {socket.gethostname()} is still "
                        "running, started 2026-01-01T00:00:00+00:00): wait for it, stop it, "
                        "or give another --out")
        assert (out / "summary.json").read_text() == before
        # the same pid with another start time is another process: the run is gone
        record = {"pid": sleeper.pid, "host": socket.gethostname(), "pid_start": ticks + 1}
        assert process_state(record) == (
            GONE, f"pid {sleeper.pid} on {socket.gethostname()} is now another process")
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_run_on_another_host_or_without_a_pid_cannot_be_checked(tmp_path):
    out = tmp_path / "a"
    write_running(out, pid=12345, host="elsewhere.invalid")
    note = RunDirectory(out).check().earlier_note
    assert note == (f"the earlier run in {out} (started 2026-01-01T00:00:00+00:00) is marked "
                    "running but cannot be checked: it ran as pid 12345 on host "
                    f"elsewhere.invalid, which cannot be checked from {socket.gethostname()}; "
                    "its outputs are replaced")
    old = tmp_path / "b"
    write_running(old)  # a summary of a version that recorded no host
    assert process_state({}) == (UNKNOWN, "no process id is recorded")
    assert "cannot be checked: no process id is recorded" in RunDirectory(old).check() \
        .earlier_note
    finished = tmp_path / "c"
    finished.mkdir()
    (finished / "summary.json").write_text(json.dumps({"status": "ok", "pid": 1}))
    assert RunDirectory(finished).check().earlier_note is None


def test_identity_and_exit_codes():
    me = process_identity()
    assert (me["pid"], me["host"]) == (os.getpid(), socket.gethostname())
    assert process_state(me)[0] == "alive"
    assert exit_code(KeyboardInterrupt()) == 130
    assert exit_code(Terminated(signal.SIGTERM)) == 143
    assert exit_code(Terminated(signal.SIGHUP)) == 129
    assert isinstance(Terminated(signal.SIGTERM), KeyboardInterrupt)  # every Ctrl-C path


def test_a_signal_the_launcher_ignores_stays_ignored():
    """nohup ignores SIGHUP: install() leaves it so, and makes SIGTERM raise Terminated."""
    code = ("import signal; from stokesfil import signals; signals.install(); "
            "print(signal.getsignal(signal.SIGHUP) is signal.SIG_IGN, "
            "signal.getsignal(signal.SIGTERM) is signals._raise_terminated)")

    def hup_ignored() -> None:
        default_signal_dispositions()
        signal.signal(signal.SIGHUP, signal.SIG_IGN)

    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          preexec_fn=hup_ignored, timeout=HANG_SECONDS,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.stdout.split() == ["True", "True"], proc.stderr


def _sleeps(params: dict) -> dict:
    time.sleep(params["seconds"])
    return {}


def test_a_killed_sweep_cancels_its_runs_on_dask():
    """The signal path closes the executor with kill=True: on dask the runs it submitted
    that have not come back are cancelled, so the cluster does not compute them for
    nobody."""
    distributed = pytest.importorskip("distributed")
    from stokesfil.sweep.executors import DaskExecutor

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        executor = DaskExecutor(client)
        futures = [executor.submit(_sleeps, {"seconds": 1.0}, "1") for _ in range(4)]
        executor.close(kill=True)
        deadline = time.monotonic() + 60  # uncancelled, the four would be done in 4 s
        while any(f.status != "cancelled" for f in futures) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert [f.status for f in futures] == ["cancelled"] * 4
