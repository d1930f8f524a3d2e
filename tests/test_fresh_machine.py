"""A new user on another machine (issue 19): bad inputs, kills and an installed package.

Each case a user hit on a fresh 2-core machine, reproduced, with its new behaviour: one
line and exit 2 before any work (never a traceback, never input silently ignored), stores
whose problems are named for what they are, grids counted before they are expanded, one
writer per store, and a wheel that carries the verification suite.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from clihelpers import default_signal_dispositions, one_error_line, run_cli

from stokesfil.errors import ParameterError
from stokesfil.model.scene import Filament, load_scene_file, scene_from_json, scene_to_json
from stokesfil.sweep import Grid, Store, StoreError
from stokesfil.sweep.executors import check_scheduler_address
from stokesfil.sweep.grid import DEFAULT_MAX_RUNS, key_of
from stokesfil.sweep.store import check_writable

REPO = Path(__file__).resolve().parents[1]
#: a place nobody can write, root included (CI runs as root, for whom chmod is no barrier)
UNWRITABLE = Path("/sys/stokesfil-test")
#: the smallest pair runs a sweep can compute (nothing in this file computes one to the end)
TINY = ["--N", "6", "--T", "0.05", "--Tstar", "0.01"]






def refused(argv: list[str], pattern: str, capsys) -> str:
    """Run the command; it must exit 2 with one line matching ``pattern``."""
    import re

    code = run_cli(argv)
    line = one_error_line(capsys)
    assert code == 2, line
    assert re.search(pattern, line), line
    return line


def immutable(path: Path) -> None:
    """Make ``path`` unwritable for root too (chattr +i); skip where the file system has no
    such attribute (the writability logic is also tested without it, below)."""
    if shutil.which("chattr") is None or subprocess.run(
            ["chattr", "+i", str(path)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not available on this file system")


def mutable(path: Path) -> None:
    subprocess.run(["chattr", "-i", str(path)], capture_output=True)


# --- the dask scheduler address -----------------------------------------------------------

@pytest.mark.parametrize("address, pattern", [
    ("not-a-url", r"--scheduler must be SCHEME://HOST:PORT .*got 'not-a-url'"),
    ("http://127.0.0.1:8786", r"got 'http://127\.0\.0\.1:8786' \(http is the dashboard"),
    ("tcp://127.0.0.1:notaport", r"--scheduler must be SCHEME://HOST:PORT .*notaport"),
    ("tcp://127.0.0.1:70000", r"--scheduler port must be in \[1, 65535\]"),
])
@pytest.mark.parametrize("command", ["sweep", "converge"])
def test_bad_scheduler_address_is_one_line_before_any_work(command, address, pattern,
                                                           tmp_path, capsys):
    if command == "sweep":
        argv = ["sweep", "--Mb", "1", *TINY, "--store", str(tmp_path / "s.sqlite")]
    else:
        argv = ["study", "converge", "--param", "N", "--values", "6,8,10", "--T", "0.05",
                "--out", str(tmp_path / "c")]
    refused(argv + ["--scheduler", address], pattern, capsys)
    assert not (tmp_path / "s.sqlite").exists() and not (tmp_path / "c").exists()


def test_good_scheduler_addresses_pass_the_check():
    for address in ("tcp://127.0.0.1:8786", "tls://scheduler.example:8786",
                    "tcp://[::1]:8786"):
        assert check_scheduler_address(address) == address


def test_workers_with_a_scheduler_is_refused_not_ignored(tmp_path, capsys):
    refused(["sweep", "--Mb", "1", *TINY, "--store", str(tmp_path / "s.sqlite"),
             "--scheduler", "tcp://127.0.0.1:8786", "--workers", "2"],
            r"--workers sets the local pool; with --scheduler .* give one of them", capsys)
    assert not (tmp_path / "s.sqlite").exists()


# --- stores that cannot be written or read ------------------------------------------------

def test_immutable_store_is_refused_before_any_run(tmp_path, capsys):
    path = tmp_path / "s.sqlite"
    Store(path).close()
    immutable(path)
    try:
        refused(["sweep", "--Mb", "1", *TINY, "--store", str(path), "--workers", "0",
                 "--quiet"], r"cannot write store .*s\.sqlite: .*read-only or immutable",
                capsys)
        with Store(path, readonly=True) as store:  # a good store, still readable
            assert store.count() == 0
    finally:
        mutable(path)


def test_new_store_in_an_unwritable_directory_is_refused_before_any_run(tmp_path, capsys):
    directory = tmp_path / "locked"
    directory.mkdir()
    immutable(directory)
    try:
        refused(["sweep", "--Mb", "1", *TINY, "--store", str(directory / "s.sqlite")],
                r"cannot write store .*: its directory .* is not writable", capsys)
    finally:
        mutable(directory)
    refused(["sweep", "--Mb", "1", *TINY, "--store", str(UNWRITABLE / "s.sqlite")],
            r"cannot write store .*: directory .* does not exist", capsys)


def test_check_writable_does_not_trust_mode_bits(tmp_path, monkeypatch):
    """The check opens the file for writing (as SQLite will): a file that refuses that is
    unwritable whatever its mode bits say (root ignores them)."""
    path = tmp_path / "s.sqlite"
    Store(path).close()
    assert check_writable(path) == path
    real_open = Path.open

    def refusing_open(self, mode="r", *args, **kwargs):
        if self == path and "+" in mode:
            raise PermissionError(13, "Permission denied", str(self))
        return real_open(self, mode, *args, **kwargs)

    monkeypatch.setattr(Path, "open", refusing_open)
    with pytest.raises(StoreError, match="cannot write store .*Permission denied"):
        check_writable(path)


def test_good_store_in_a_read_only_directory_is_read_not_called_corrupt(tmp_path, capsys):
    directory = tmp_path / "shipped"
    directory.mkdir()
    path = directory / "s.sqlite"
    with Store(path) as store:
        store.conn.execute("PRAGMA journal_mode=WAL")
    immutable(directory)
    try:
        assert run_cli(["sweep", "show", str(path)]) == 0
        assert "the store has no rows" in capsys.readouterr().out
    finally:
        mutable(directory)


def test_another_applications_database_with_a_meta_table_is_named_so(tmp_path):
    path = tmp_path / "other.sqlite"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE meta (id INTEGER, payload BLOB)")
    conn.commit()
    conn.close()
    with pytest.raises(StoreError, match="SQLite file of another application") as info:
        Store(path)
    assert "corrupt" not in str(info.value)


def test_a_second_sweep_on_a_live_store_is_refused(tmp_path, capsys):
    path = tmp_path / "s.sqlite"
    live = Store(path)  # a sweep that is writing it: holds the writer lock
    try:
        refused(["sweep", "--Mb", "1", *TINY, "--store", str(path), "--workers", "0"],
                r"store .* is being written by another sweep that is still running", capsys)
        assert run_cli(["sweep", "show", str(path)]) == 0  # readers never wait
        capsys.readouterr()
    finally:
        live.close()
    with Store(path) as again:  # the lock goes with its holder
        assert again.count() == 0


def test_the_writer_lock_dies_with_a_killed_sweep(tmp_path):
    path = tmp_path / "s.sqlite"
    code = ("import os, signal, sys; from stokesfil.sweep import Store; "
            f"s = Store({str(path)!r}); print('locked', flush=True); "
            "os.kill(os.getpid(), signal.SIGKILL)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.stdout.strip() == "locked" and proc.returncode == -9
    with Store(path) as store:
        assert store.count() == 0


# --- inputs that were misread -------------------------------------------------------------

def test_range_whose_step_misses_the_stop_is_refused(tmp_path, capsys):
    refused(["sweep", "--Mb", "1:2:0.3", *TINY, "--store", str(tmp_path / "s.sqlite"),
             "--dry-run"], r"--Mb: range '1:2:0\.3' does not reach its stop: the step 0\.3 "
                           r"does not divide 2 - 1 .*\(1\.9 or 2\.2\)", capsys)


def test_dry_run_prints_every_axis(tmp_path, capsys):
    code = run_cli(["sweep", "--Mb", "1:1.9:0.3", "--d", "0.7,0.9", *TINY, "--mc", "2",
                    "--store", str(tmp_path / "s.sqlite"), "--dry-run"])
    out = capsys.readouterr().out
    assert code == 0
    assert "Mb: 1, 1.3, 1.6, 1.9 (4 values)" in out
    assert "d: 0.7, 0.9 (2 values)" in out
    assert "K: default (5000)" in out and "eps: default (resolved)" in out
    assert "dphi0: + 2 draws ~ U(-0.5, 0.5) per combination of the others, seed 1" in out
    assert "24 runs in the grid" in out  # 4 x 2 x (the default dphi0 + 2 draws)
    assert not (tmp_path / "s.sqlite").exists()


def test_scene_file_without_filaments_is_refused(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[scene]\nN = 20\n")
    with pytest.raises(ParameterError, match=r"has no \[\[filament\]\] table"):
        load_scene_file(path)


@pytest.mark.parametrize("keys, pattern", [
    ("tilt = 0.2\nphase = 0.3", "gives phase and tilt"),
    ("alpha = -1\nphase = 0.3", "gives phase and alpha"),
    ("theta = 0.3\ntheta_left = -0.2", "gives theta and theta_left/theta_right"),
])
def test_scene_file_filament_with_two_spellings_of_one_thing_is_refused(keys, pattern,
                                                                        tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(f"[[filament]]\n{keys}\n")
    with pytest.raises(ParameterError, match=pattern):
        load_scene_file(path)
    with pytest.raises(ParameterError, match="gives a phase and a tilt or alpha"):
        Filament(phase=0.3, tilt=0.2).validate()


@pytest.mark.parametrize("flags, pattern", [
    (["--kind", "filament", "--Mb", "-1"], r"--Mb must be in \[0, inf\)"),
    (["--kind", "filament", "--eps", "10"], r"--eps must be in \(0, 1\]"),
    (["--kind", "filament", "--eps", "0.001"], r"eps must be in \[0\.05 ds, 1\]"),
    (["--kind", "filament", "--T", "inf"], r"--T must be in \(0, 1e\+06\]"),
    (["--kind", "oscillator-pair", "--T", "inf"], r"--T must be in \(0, 1e\+06\]"),
    (["--kind", "scene", "--scene-json", "notjson"], r"--scene-json: not a scene's JSON"),
    (["--kind", "scene", "--scene-json", '{"filaments": []}'],
     r"a scene needs at least one filament"),
])
def test_sweep_ranges_are_those_of_run(flags, pattern, tmp_path, capsys):
    """One set of parameter checks: a value `stokesfil run` refuses is refused by the grid
    check too, before a store exists, not turned into failed rows."""
    refused(["sweep", *flags, "--store", str(tmp_path / "s.sqlite"), "--dry-run"], pattern,
            capsys)
    assert not (tmp_path / "s.sqlite").exists()


def test_run_refuses_what_the_sweep_refuses(tmp_path, capsys):
    refused(["run", "--eps", "10", "--out", str(tmp_path / "r")], r"eps must be in "
            r"\[0\.05 ds, 1\]", capsys)
    assert not (tmp_path / "r").exists()


def test_undriven_filament_runs_and_says_omega_is_not_measured(tmp_path, capsys):
    """M_b = 0 is a scene of both run and sweep (a passive filament); it never switches,
    and the run says so instead of suggesting a longer T."""
    assert run_cli(["run", "--Mb", "0", "--N", "6", "--T", "0.05", "--quiet", "--out",
                    str(tmp_path / "r")]) == 0
    captured = capsys.readouterr()
    assert "omega = not measured cycles/T" in captured.out
    assert "M_b = 0: an undriven filament never switches" in captured.err
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["omega"] == [None] and summary["sperm_number"] == [None]


@pytest.mark.parametrize("flags, pattern", [
    (["--Mb", "0.6:3.0:0.001", "--d", "0.5:1.1:0.001"],
     r"the grid has 1,443,001 runs \(Mb 2401, d 601\), more than --max-runs 100,000"),
    (["--Mb", "1", "--mc", "100000", "--dphi0", "0.01,0.49"],
     r"the grid has 100,002 runs .*--mc 100000"),
])
def test_huge_grids_are_counted_and_refused_before_expansion(flags, pattern, tmp_path,
                                                             capsys):
    refused(["sweep", *flags, "--store", str(tmp_path / "s.sqlite"), "--dry-run"], pattern,
            capsys)


def test_grid_size_is_counted_without_expanding():
    grid = Grid("filament-pair", {"Mb": tuple(range(1, 1001)), "d": tuple(
        0.5 + 0.001 * i for i in range(601))}, mc=20)
    assert grid.size() == 1000 * 601 * 21
    with pytest.raises(ParameterError, match="more than --max-runs"):
        grid.points()
    assert DEFAULT_MAX_RUNS == 100_000


def test_summary_scene_is_accepted_back_as_a_scene_json():
    """What summary.json records of a scene (``scene``: its fields plus what was derived)
    is accepted as ``--scene-json``; the canonical JSON round-trips."""
    from stokesfil.cli import scene_dict
    from stokesfil.model.scene import pair_scene

    scene = pair_scene(0.7, 0.49, 2.0)
    canonical = scene_to_json(scene)
    assert scene_to_json(scene_from_json(canonical)) == canonical
    recorded = json.loads(json.dumps(scene_dict(scene)))
    assert scene_to_json(scene_from_json(json.dumps(recorded))) == canonical


# --- an installed wheel -------------------------------------------------------------------

@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel ``pip`` builds from a copy of this checkout's sources (no build isolation:
    the installed setuptools, no download). A copy, because setuptools writes ``build/``
    into the directory it builds: in the checkout, two test processes (or two runs) would
    race on it, and a stale ``build/`` from an older tree breaks the build."""
    source = tmp_path_factory.mktemp("source")
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy2(REPO / name, source / name)
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("stokesfil", "verification"):
        shutil.copytree(REPO / name, source / name, ignore=skip)
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                           "--no-build-isolation", "-q", "-w", str(out), str(source)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    (path,) = out.glob("stokesfil-*.whl")
    return path


@pytest.mark.xdist_group("wheel")  # one worker builds the wheel once
def test_wheel_carries_every_module_the_suite_and_the_scenes(wheel):
    """Every module of the checkout is in the wheel (a subpackage left out would still
    import in a test run through an editable install of the same checkout, so the file list
    is what decides), and so are the verification suite and the shipped scenes."""
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {p.relative_to(REPO).as_posix() for p in (REPO / "stokesfil").rglob("*.py")}
    assert modules <= names, sorted(modules - names)
    for data in ("suite.toml", "paper.toml", "README.md"):
        assert f"stokesfil/verification_suite/{data}" in names
    for scene in ("single", "pair-Mb2", "pair-Mb3"):
        assert f"stokesfil/scenes/{scene}.toml" in names
    shipped = zipfile.ZipFile(wheel).read("stokesfil/verification_suite/suite.toml")
    assert shipped == (REPO / "verification" / "suite.toml").read_bytes()


@pytest.mark.xdist_group("wheel")  # one worker builds the wheel once
def test_installed_wheel_verifies_outside_the_checkout(wheel, tmp_path):
    """The wheel installed into a directory of its own, run from a directory that is not a
    checkout: ``verify`` finds its suite (through importlib.resources) and a kernel check
    passes; the shipped scenes load. numba's JIT is off in these processes: a new install
    location compiles every kernel afresh (20 s here), and what is tested is what the wheel
    carries, not the compiler (the compiled kernels pass the same check in the checkout)."""
    target = tmp_path / "site"
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q",
                           "--target", str(target), str(wheel)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR")}
    env["PYTHONPATH"] = str(target)
    env["NUMBA_DISABLE_JIT"] = "1"
    probe = subprocess.run(
        [sys.executable, "-c", "import stokesfil, stokesfil.verification_suite as v; "
         "print(stokesfil.__file__); print(v.__file__)"],
        cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert probe.returncode == 0, probe.stderr
    assert all(line.startswith(str(target)) for line in probe.stdout.split()), probe.stdout
    # every module the CLI loads comes from the wheel, not from an editable install
    where = subprocess.run(
        [sys.executable, "-c", "import sys; from stokesfil.cli import main\n"
         "try: main(['presets'])\nexcept SystemExit: pass\n"
         "print([m.__file__ for n, m in sys.modules.items() if n.startswith('stokesfil') "
         "and getattr(m, '__file__', None) and not m.__file__.startswith("
         f"{str(target)!r})])"], cwd=work, env=env, capture_output=True, text=True,
        timeout=120)
    assert where.returncode == 0 and where.stdout.strip().splitlines()[-1] == "[]", (
        where.stdout + where.stderr)
    proc = subprocess.run(
        [sys.executable, "-m", "stokesfil", "verify", "--quick", "--only", "kernel_no_slip",
         "--out", str(work / "reports")],
        cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((work / "reports" / "verification.json").read_text())
    verdicts = {r["name"]: r["status"] for r in report["checks"]}
    assert verdicts == {"kernel_no_slip": "PASS"}, verdicts
    scenes = subprocess.run(
        [sys.executable, "-c", "from stokesfil.model.scene import load_scene_file; "
         "print(load_scene_file('pair-Mb3')[0].n_filaments)"],
        cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert scenes.stdout.strip() == "2", scenes.stderr


# --- outputs, pipes, notes ----------------------------------------------------------------

@pytest.mark.parametrize("argv, pattern", [
    (["run", "--integrator", "euler", "--rtol", "1e-3", "--out", "{out}/run"],
     r"rtol does nothing for euler"),
    (["verify", "--only", "kernel_no_slip", "--junit", str(UNWRITABLE / "j.xml"), "--out",
      "{out}/verify"], r"--junit .*not a writable directory"),
])
def test_a_refused_command_leaves_no_directory_behind(argv, pattern, tmp_path, capsys):
    refused([a.replace("{out}", str(tmp_path / "new")) for a in argv], pattern, capsys)
    assert not (tmp_path / "new").exists()


def test_output_cut_by_head_ends_quietly(tmp_path):
    """``stokesfil sweep show STORE | head -1``: no BrokenPipeError, no traceback; the exit
    status is 141 (128 + SIGPIPE), as for a command that SIGPIPE ended."""
    path = tmp_path / "s.sqlite"
    with Store(path) as store:
        for i in range(3000):  # more than a pipe buffer of output
            params = {"Mb": 1.0 + i}  # keyed as a store keys it: a valid row
            store.conn.execute(
                "INSERT INTO runs VALUES (?, 'filament', '1', ?, 'ok', NULL, ?, 0.1, '0', "
                "NULL, NULL, NULL, NULL, '2026-01-01')",
                (key_of("filament", "1", params), json.dumps(params),
                 json.dumps({"omega": 0.5})))
    proc = subprocess.run(
        f"{sys.executable} -m stokesfil sweep show {path} --format csv | head -1; "
        "echo status ${PIPESTATUS[0]}", shell=True, executable="/bin/bash",
        capture_output=True, text=True, timeout=120, env={**os.environ,
                                                          "PYTHONPATH": str(REPO)})
    assert proc.stdout.splitlines()[0].startswith("key,kind,status")
    assert proc.stdout.splitlines()[-1] == "status 141"
    assert proc.stderr == "", proc.stderr


def test_show_of_a_kind_the_store_lacks_says_what_it_holds(tmp_path, capsys):
    path = tmp_path / "s.sqlite"
    Store(path).close()
    assert run_cli(["sweep", "show", str(path), "--kind", "filament-pair"]) == 1
    assert "no rows of kind filament-pair" in capsys.readouterr().err


def test_plot_says_which_rows_it_left_out():
    from stokesfil.sweep.figures import left_out_note, setting_of

    def row(T, status="ok", integrator="bdf"):
        return {"kind": "filament-pair", "status": status, "key": str(T), "params": {
            "Mb": 1.0, "d": 0.7, "dphi0": 0.49, "N": 20, "K": 5000.0, "eps": 0.05,
            "wall": True, "T": T, "Tstar": 0.75 * T, "integrator": integrator, "dt": 1e-5,
            "rtol": 1e-4, "atol": 1e-4}}

    main = json.loads(setting_of(row(20.0)["params"]))
    assert left_out_note([row(20.0), row(80.0)], main) is None  # a longer horizon is drawn
    note = left_out_note([row(20.0), row(10.0), row(20.0, "failed"),
                          row(20.0, integrator="ros2")], main)
    assert note.startswith("left out 3 of 4 filament-pair rows: 1 failed; ")
    assert "1 of another setting (N = 20, K = 5000, eps = 0.05, wall, T = 10" in note
    assert "ros2" in note


def test_cost_and_unstable_step_are_announced_before_the_run():
    """A fixed step above the spectral limit (it will diverge) and a run its own estimate
    puts past COST_WARNING_SECONDS are said before the first step."""
    from stokesfil.integrators.driver import COST_WARNING_SECONDS, check_step_count
    from stokesfil.integrators.registry import get
    from stokesfil.model.scene import single_scene

    scene = single_scene(1.0)
    system = scene.system()
    y, alpha = scene.initial_state()
    info = get("euler").info
    base = {"T": 20.0, "max_steps": 50_000_000, "adaptive": False}
    unstable = check_step_count(info, system, alpha, y, {**base, "dt": 1e-4}, 1e-6)
    assert any("above its spectral stability limit" in w for w in unstable), unstable
    assert check_step_count(info, system, alpha, y, {**base, "dt": 1e-5}, 1e-6) == []
    costly = check_step_count(info, system, alpha, y, {**base, "dt": 1e-5},
                              2 * COST_WARNING_SECONDS / 2e6)
    assert any("2e+06 steps to T=20: about 10 min" in w for w in costly), costly


def test_q_of_a_pair_that_does_not_switch_in_the_window_is_not_measured():
    from stokesfil import observables as obs
    from stokesfil.integrators import integrate
    from stokesfil.model.scene import pair_scene

    result = integrate(pair_scene(0.7, 0.49, 1.0, n_segments=6), "ros34pw2", 0.05)
    assert result.event_t.size == 0
    assert obs.measured_q(result, 0.01) is None
    assert "Q not measured: filament 1 does not switch" in obs.q_note(result, 0.01)
    assert obs.summarize(result, 0.01)["Q"] is None


@pytest.mark.signals
def test_ctrl_c_of_a_pool_sweep_leaves_no_resource_warning(tmp_path):
    """SIGINT while the pool computes: exit 130, one line, no traceback, and no "leaked
    semaphore" warning of multiprocessing's resource tracker (the pool is joined and its
    queues released before the CLI leaves). It leaves within 0.15 s here; the 60 s timeout
    only guards against a hang (no timing is asserted)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "stokesfil", "sweep", "--Mb", "3", "--dphi0", "0.1,0.2,0.3",
         "--N", "8", "--T", "200", "--store", str(tmp_path / "s.sqlite"), "--workers", "2"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        preexec_fn=default_signal_dispositions)
    seen = b""
    while b"0/3" not in seen:  # the bar is up: the workers are computing
        chunk = proc.stderr.read1(4096)
        assert chunk, seen.decode(errors="replace")
        seen += chunk
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=60)
    text = (seen + rest).decode(errors="replace")
    assert proc.returncode == 130, text
    assert text.rstrip().endswith("stokesfil: interrupted")
    assert "Traceback" not in text and "leaked" not in text and "Warning" not in text, text


def test_a_runs_summary_json_is_accepted_back_as_its_scene(tmp_path, capsys):
    """``stokesfil run --scene DIR/summary.json`` reruns what that run recorded: the same
    scene (its canonical JSON) and run options; --preset does not apply to it."""
    first = tmp_path / "first"
    assert run_cli(["run", "--filaments", "2", "--Mb", "3", "--d", "0.9", "--dphi0", "0.3",
                    "--N", "8", "--T", "0.05", "--quiet", "--out", str(first)]) == 0
    again = tmp_path / "again"
    assert run_cli(["run", "--scene", str(first / "summary.json"), "--quiet", "--out",
                    str(again)]) == 0
    capsys.readouterr()
    a, b = (json.loads((d / "summary.json").read_text()) for d in (first, again))
    assert a["scene"] == b["scene"]
    assert (a["T"], a["Tstar"], a["integrator"], a["rtol"]) == (
        b["T"], b["Tstar"], b["integrator"], b["rtol"])
    refused(["run", "--scene", str(first / "summary.json"), "--preset", "spheres", "--out",
             str(tmp_path / "x")], r"--preset does not apply to the JSON scene", capsys)
    (tmp_path / "bad.json").write_text("{not json")
    refused(["run", "--scene", str(tmp_path / "bad.json"), "--out", str(tmp_path / "y")],
            r"scene file .*bad\.json is not readable JSON", capsys)


# --- start-up -----------------------------------------------------------------------------

def test_help_and_version_load_no_numba_and_no_study():
    """``stokesfil --help`` / ``--version`` build only the top-level parser: numba,
    matplotlib and the studies stay unimported (start-up was 2 s; now about numpy's import
    time)."""
    code = ("import sys, contextlib, io; from stokesfil.cli import main\n"
            "for argv in (['--help'], ['--version']):\n"
            "    with contextlib.redirect_stdout(io.StringIO()):\n"
            "        try: main(argv)\n"
            "        except SystemExit: pass\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'matplotlib')"
            " or m.startswith('stokesfil.studies')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]", proc.stdout


def test_every_subcommand_builds_and_the_full_parser_lists_them(capsys):
    from stokesfil.cli import SUBCOMMANDS, make_parser

    full = make_parser()
    for name in SUBCOMMANDS:
        parser = make_parser([name])  # only this one built
        with pytest.raises(SystemExit):
            parser.parse_args([name, "--help"])
        assert capsys.readouterr().out.startswith(f"usage: stokesfil {name}")
    with pytest.raises(SystemExit):
        full.parse_args(["--help"])
    out = capsys.readouterr().out
    assert all(name in out for name in SUBCOMMANDS)


def test_every_compiled_module_installs_the_cache_locator_first():
    """A module that defines a cached kernel imports stokesfil._numba_cache (which installs
    the package's cache locator) before numba decorates anything: ``import stokesfil`` no
    longer does it for them."""
    import re

    for path in sorted((REPO / "stokesfil").rglob("*.py")):
        text = path.read_text()
        if path.name != "_numba_cache.py" and re.search(r"@njit\(.*cache=True", text):
            assert "_numba_cache" in text, path


def test_commands_that_integrate_run_blas_on_one_thread(tmp_path):
    """``stokesfil run`` (like every command that integrates) sets OpenBLAS to one thread
    in its process: threaded, the LU of a 160 x 160 iteration matrix took 73 ms instead of
    0.31 ms on the shared 2-core machine (N >= 80 runs 20-30x slower). The count is read
    in that process at exit; ``main()`` called from Python leaves the caller's setting."""
    code = (
        "import atexit, ctypes, re, sys\n"
        "from stokesfil.blas import limit_blas_threads\n"
        "limit_blas_threads(2)\n"
        "def report():\n"
        "    maps = open('/proc/self/maps').read().splitlines()\n"
        "    libs = sorted({l.split()[-1] for l in maps if re.search(r'openblas[^/]*\\.so', "
        "l.split()[-1])})\n"
        "    counts = []\n"
        "    for path in libs:\n"
        "        lib = ctypes.CDLL(path)\n"
        "        for name in ('openblas_get_num_threads', 'scipy_openblas_get_num_threads',"
        " 'scipy_openblas_get_num_threads64_', 'openblas_get_num_threads64_'):\n"
        "            if getattr(lib, name, None) is not None:\n"
        "                counts.append(getattr(lib, name)()); break\n"
        "    print('threads', counts, file=sys.__stdout__, flush=True)\n"
        "atexit.register(report)\n"
        f"sys.argv = ['stokesfil', 'run', '--N', '6', '--T', '0.01', '--quiet', '--out', "
        f"{str(tmp_path / 'r')!r}]\n"
        "from stokesfil.cli import entry\n"
        "entry()\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.returncode == 0, proc.stderr
    line = [x for x in proc.stdout.splitlines() if x.startswith("threads")][-1]
    counts = json.loads(line.split(" ", 1)[1])
    assert counts and all(c == 1 for c in counts), line
