"""Hardening (issue 9): each case a new user hit, reproduced exactly, with its new behaviour.

Impossible scenes are refused at the start or stopped when they become impossible; outputs
are never stale, mixed or truncated; bad input and unwritable files give one line and exit
2; long runs can be interrupted; help, omega and the beat figure say what they show.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from clihelpers import alive, default_signal_dispositions, descendants, one_error_line, run_cli

from stokesfil.cli import join_negative_values, main
from stokesfil.errors import IntegrationError, ParameterError
from stokesfil.integrators import integrate
from stokesfil.integrators.driver import (
    CHUNK_SECONDS,
    MAX_CHUNK_STEPS,
    chunk_steps_for,
    step_seconds_estimate,
)
from stokesfil.integrators.registry import METHODS
from stokesfil.integrators.result import DEFAULTS
from stokesfil.model.scene import Filament, Scene, load_scene_file, pair_scene, single_scene
from stokesfil.model.system import CONTACT_GAP_EPS, failure_reason, system_admissible
from stokesfil.output import RunDirectory, atomic_path

REPO = Path(__file__).resolve().parents[1]
#: a read-only place even for root (CI runs as root, for whom chmod 555 is writable)
UNWRITABLE = Path("/sys/stokesfil-test")






def subprocess_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# --- impossible scenes -----------------------------------------------------------------

CROSSING_TOML = """
[[filament]]
x = 0.0
tilt = 1.3
theta_left = -1.5
theta_right = 1.5

[[filament]]
x = 0.5
tilt = -1.3
alpha = -1
theta_left = -1.5
theta_right = 1.5
"""

BELOW_WALL_TOML = """
[[filament]]
tilt = 1.2
curvature = 1.0
theta_left = -1.5
theta_right = 1.5
"""

#: two filaments leaning towards each other, each driven towards the other: they meet
COLLIDING_TOML = """
[[filament]]
x = 0.0
Mb = 3.0
tilt = 0.1
alpha = 1
theta_left = -1.5
theta_right = 1.5

[[filament]]
x = 0.45
Mb = 3.0
tilt = -0.1
alpha = -1
theta_left = -1.5
theta_right = 1.5
"""


def test_crossing_filaments_are_refused_at_the_start(tmp_path, capsys):
    """Bases at x = 0 and 0.5, tilts +-1.3, targets +-1.5: they start through each other."""
    scene = write(tmp_path / "cross.toml", CROSSING_TOML)
    out = tmp_path / "out"
    assert run_cli(["run", "--scene", str(scene), "--quiet", "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert re.search(r"impossible start: filaments 1 and 2 touch or cross", line), line
    assert not out.exists() or not any(out.iterdir())  # refused input touches nothing


def test_nodes_below_the_wall_are_refused_at_the_start(tmp_path, capsys):
    """Tilt 1.2 with curvature 1.0 bends the arc through z = 0."""
    scene = write(tmp_path / "below.toml", BELOW_WALL_TOML)
    assert run_cli(["run", "--scene", str(scene), "--quiet", "--out",
                    str(tmp_path / "out")]) == 2
    line = one_error_line(capsys)
    match = re.search(r"node (\d+) of filament 1 is below the wall \(z = (-[0-9.e-]+)", line)
    assert match, line
    y0, _ = load_scene_file(scene)[0].initial_state()
    z = y0[1::2]
    assert int(match.group(1)) == int(np.argmax(z < 0)) + 1  # the first node below
    assert float(match.group(2)) == pytest.approx(z[z < 0][0], rel=2e-3)


def test_free_space_start_may_go_below_z0():
    """Without a wall there is nothing to be below: the same start is admissible."""
    fil = Filament(tilt=1.2, curvature=1.0, theta_left=-1.5, theta_right=1.5)
    scene = Scene(filaments=(fil,), wall=False)
    y0, _ = scene.initial_state()
    assert y0[1::2].min() < 0
    assert system_admissible(scene.system(), y0, 0.05)


@pytest.mark.parametrize("method", ["ros34pw2", "scipy-bdf"])
def test_colliding_filaments_stop_with_when_and_where(method, tmp_path):
    """The run stops once the filaments come within CONTACT_GAP_EPS eps, saying when (t,
    step) and where (filaments, segments, position); never passes them through."""
    scene, _ = load_scene_file(write(tmp_path / "c.toml", COLLIDING_TOML))
    with pytest.raises(IntegrationError) as info:
        integrate(scene, method, 2.0)
    msg = str(info.value)
    gap = CONTACT_GAP_EPS * scene.regularization
    match = re.search(r"\bt=([0-9.]+).*filaments 1 and 2 touch or cross: segment \d+ of "
                      r"filament 1 and segment \d+ of filament 2 are ([0-9.e-]+) apart "
                      r"\(< 0\.1 eps = ([0-9.e-]+)\) near \(x, z\) = \(", msg)
    assert match, msg
    assert 0.1 < float(match.group(1)) < 2.0
    assert float(match.group(2)) <= gap * 1.0001 and float(match.group(3)) == pytest.approx(gap)


def test_paper_pair_at_the_smallest_separation_is_not_stopped():
    """The closest pair of the paper's range (d = 0.41, dphi(0) = 0.49, M_b = 1) comes
    within 0.2 eps (nodes 0.0101 apart near t = 19.2), above the contact bound: it runs."""
    scene = pair_scene(0.41, 0.49, 1.0)
    result = integrate(scene, "ros34pw2", 20.0)
    assert result.t_end == pytest.approx(20.0)
    nodes = [np.concatenate([np.broadcast_to([f.base_x, 0.0], (result.t.size, 1, 2)),
                             result.y.reshape(result.t.size, 2, 20, 2)[:, k]], axis=1)
             for k, f in enumerate(scene.filaments)]
    closest = np.linalg.norm(nodes[0][:, :, None] - nodes[1][:, None], axis=-1).min()
    assert CONTACT_GAP_EPS * scene.regularization < closest < 0.25 * scene.regularization


def test_node_crossing_the_wall_during_a_run_stops_it():
    """rk4 past its stability limit (strain bound lifted) pushes node 2 through z = 0 within
    three steps; the error names the node, its height and the time."""
    scene = single_scene(1.0, theta_left=-1.4, theta_right=1.4)
    with pytest.raises(IntegrationError) as info:
        integrate(scene, "rk4", 1.0, dt=5e-5, max_strain=10.0)
    msg = str(info.value)
    assert re.search(r"rk4 diverged at t=[0-9.e-]+ \(step \d+\).*node \d+ of filament 1 is "
                     r"below the wall \(z = -[0-9.e-]+ at x = ", msg), msg


def test_failure_reason_names_the_geometry():
    scene = pair_scene(0.7, 0.0)
    system = scene.system()
    y, _ = scene.initial_state()
    assert system_admissible(system, y, 0.05)
    below = y.copy()
    below[2 * 5 + 1] = -1e-3  # node 6 of filament 1 (strain bound lifted: it is stretched)
    assert not system_admissible(system, below, 100.0)
    assert failure_reason(system, below, 100.0).startswith(
        "node 6 of filament 1 is below the wall (z = -0.001")
    # filament 2's free nodes laid next to filament 1's, half the contact gap away (its base
    # segment is then stretched: the strain bound is lifted to reach the geometry check)
    touching = y.reshape(2, 20, 2).copy()
    touching[1] = touching[0] + [0.5 * CONTACT_GAP_EPS * scene.regularization, 0.0]
    touching = touching.ravel()
    assert not system_admissible(system, touching, 100.0)
    assert re.match(r"filaments 1 and 2 touch or cross: segment \d+ of filament 1 and segment "
                    r"\d+ of filament 2 are 0\.0025 apart \(< 0\.1 eps = 0\.005\)",
                    failure_reason(system, touching, 100.0))


# --- TOML keys and types ----------------------------------------------------------------

@pytest.mark.parametrize("text, pattern", [
    ('[scene]\nwall = "false"\n', r"\[scene\] wall must be true or false .*got 'false'"),
    ("[scene]\nN = 20.5\n", r"\[scene\] N must be an integer, got 20\.5"),
    ("[scene]\nK = true\n", r"\[scene\] K must be a number, got True"),
    ('[[filament]]\nMb = "2"\n', r"\[\[filament\]\] 1 Mb must be a number, got '2'"),
    ("[[filament]]\nalpha = 1.0\n", r"alpha must be an integer"),
    ("[run]\nT = 20\nfoo = 1\n", r"unknown key 'foo' in \[run\]; allowed: T, Tstar, "
                                 r"integrator, dt"),
    ('[run]\nintegrator = 3\n', r"\[run\] integrator must be a string"),
    ("[[filaments]]\nx = 0.0\n", r"unknown table or key 'filaments' .*allowed: \[scene\], "
                                 r"\[\[filament\]\], \[run\]"),
    ("[filament]\nx = 0.0\n", r"\[\[filament\]\] tables .*single \[filament\] table"),
    ("T = 20\n", r"unknown table or key 'T'"),
    ("[scene]\nwalls = true\n", r"unknown key 'walls' in \[scene\]; allowed: N, K, eps, wall"),
])
def test_scene_file_keys_and_types_are_checked(text, pattern, tmp_path, capsys):
    scene = write(tmp_path / "s.toml", text)
    assert run_cli(["run", "--scene", str(scene), "--quiet", "--out",
                    str(tmp_path / "o")]) == 2
    line = one_error_line(capsys)
    assert re.search(pattern, line), line


def test_scene_file_booleans_are_honoured(tmp_path):
    scene, run = load_scene_file(write(tmp_path / "s.toml",
                                       "[scene]\nwall = false\n[[filament]]\n[run]\nT = 2\n"))
    assert scene.wall is False and run == {"T": 2}


# --- options that would do nothing ---------------------------------------------------------

def test_rtol_with_euler_is_refused(tmp_path, capsys):
    assert run_cli(["run", "--integrator", "euler", "--rtol", "1e-6", "--quiet", "--out",
                    str(tmp_path)]) == 2
    line = one_error_line(capsys)
    assert "rtol does nothing for euler: it has no error estimate" in line


def test_tolerances_with_a_constant_step_are_refused():
    with pytest.raises(ParameterError, match="rtol does nothing for ros2: it runs at a "
                                             "constant step"):
        integrate(single_scene(), "ros2", 0.1, dt=1e-3, adaptive=False, rtol=1e-6)


def test_peers_honour_max_steps():
    with pytest.raises(IntegrationError, match=r"scipy-bdf stopped after 6 steps .*"
                                               r"max_steps=5"):
        integrate(single_scene(), "scipy-bdf", 1.0, max_steps=5)


def test_peers_honour_max_strain():
    """A peer stops at the strain bound like the driver (here: a bound below the ~1e-4
    strain of a resolved beat at K = 5000)."""
    with pytest.raises(IntegrationError, match=r"segment strain reached .*max_strain=1e-06"):
        integrate(single_scene(), "scipy-bdf", 1.0, max_strain=1e-6)


def test_adaptive_with_a_peer_is_refused():
    with pytest.raises(ParameterError, match="adaptive applies to native methods only"):
        integrate(single_scene(), "scipy-bdf", 0.1, adaptive=False)


# --- output that is stale, overwritten or corrupt --------------------------------------

def test_failed_run_marks_the_directory_and_removes_the_earlier_outputs(tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli(["run", "--T", "0.5", "--quiet", "--out", str(out)]) == 0
    first = json.loads((out / "summary.json").read_text())
    assert first["status"] == "ok"
    assert first["files"] == ["summary.json", "trajectory.npz", "beat.png"]
    capsys.readouterr()
    # the same directory, a run that diverges (forward Euler at twice its stable step)
    assert run_cli(["run", "--integrator", "euler", "--dt", "3e-5", "--T", "0.5", "--quiet",
                    "--out", str(out)]) == 2
    line = one_error_line(capsys)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"] in line
    assert summary["integrator"] == "euler" and summary["T"] == 0.5
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]


def test_no_figures_writes_the_data_only_and_removes_earlier_figures(tmp_path):
    out = tmp_path / "out"
    assert run_cli(["run", "--filaments", "2", "--T", "0.2", "--quiet", "--out",
                    str(out)]) == 0
    assert (out / "pair.png").is_file()
    assert run_cli(["run", "--filaments", "2", "--T", "0.2", "--quiet", "--no-figures",
                    "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "trajectory.npz"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["files"] == ["summary.json",
                                                              "trajectory.npz"]


def test_rerun_replaces_every_output_and_refused_input_touches_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli(["run", "--filaments", "2", "--T", "0.3", "--quiet", "--out",
                    str(out)]) == 0
    extra = out / "pair_extra.png"
    extra.write_bytes(b"from an earlier run")
    summary = json.loads((out / "summary.json").read_text())
    summary["files"].append("pair_extra.png")  # an output an earlier version listed
    (out / "summary.json").write_text(json.dumps(summary))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert run_cli(["run", "--eps", "1e-300", "--quiet", "--out", str(out)]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # refused: untouched
    capsys.readouterr()
    assert run_cli(["run", "--T", "0.3", "--quiet", "--out", str(out)]) == 0
    assert (f"(replaced an earlier run's beat.png, pair.png, pair_extra.png, summary.json, "
            f"trajectory.npz in {out})") in capsys.readouterr().out  # said, not silent
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and len(summary["scene"]["filaments"]) == 1
    assert not extra.exists()  # the earlier run's own output went with it
    with np.load(out / "trajectory.npz") as traj:
        assert traj["y"].shape[1] == 2 * 20  # the new, single-filament trajectory


def test_atomic_path_keeps_the_old_file_when_the_write_fails(tmp_path):
    target = tmp_path / "trajectory.npz"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half a file")
        raise RuntimeError("killed mid-write")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.npz"]


def test_failure_while_writing_leaves_no_partial_result(tmp_path, monkeypatch, capsys):
    """The beat figure fails after trajectory.npz was written: the summary says failed and
    the new trajectory goes too (no set that mixes two runs or lacks a file)."""
    import stokesfil.plotting

    out = tmp_path / "out"
    assert run_cli(["run", "--T", "0.3", "--quiet", "--out", str(out)]) == 0

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device", str(out / "beat.png"))

    capsys.readouterr()
    monkeypatch.setattr(stokesfil.plotting, "beat_figure", broken)
    assert run_cli(["run", "--T", "0.3", "--quiet", "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert line.endswith("beat.png: No space left on device")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "No space left" in summary["error"]
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]


def test_outputs_written_side_by_side_are_listed_in_order_and_a_failed_child_is_redone(
        tmp_path):
    """write_all: the first job here, the others in forked children (with two cores or
    more); a job that fails in its child is written again here, and an error there is
    raised; the files are listed in the jobs' order either way."""
    parent = os.getpid()

    def writes_pid(path):
        path.write_text(str(os.getpid()))

    def fails_in_a_child(path):
        if os.getpid() != parent:
            raise OSError("only in the child")
        path.write_text(str(os.getpid()))

    run_dir = RunDirectory(tmp_path / "out").check()
    run_dir.begin({})
    run_dir.write_all([("a.txt", writes_pid), ("b.txt", writes_pid),
                       ("c.txt", fails_in_a_child)])
    assert run_dir.files == ["a.txt", "b.txt", "c.txt"]
    pids = {n: int((tmp_path / "out" / n).read_text()) for n in run_dir.files}
    assert pids["a.txt"] == parent and pids["c.txt"] == parent
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        os.cpu_count()
    forks = sys.platform.startswith("linux") and cores > 1
    assert (pids["b.txt"] != parent) == forks
    assert not [p for p in (tmp_path / "out").iterdir() if ".partial-" in p.name]

    def always_fails(path):
        raise OSError(28, "No space left on device", str(path))

    with pytest.raises(OSError, match="No space left"):
        run_dir.write_all([("d.txt", writes_pid), ("e.txt", always_fails)])
    assert run_dir.files[-2:] == ["d.txt", "e.txt"]  # listed, so fail() removes d.txt


def test_work_meanwhile_runs_here_after_the_children_start_and_its_error_kills_them(
        tmp_path):
    """write_all(meanwhile=...): it runs in this process once the children are forked and
    before the jobs written here (the run's summary while its figures are drawn); when it
    raises, the error reaches the caller and no child is left running."""
    order = []

    def slow_child(path):
        time.sleep(600)  # killed at once: a write_all that waited would stall the test
        path.write_text("late")

    def here(path):
        order.append("here")
        path.write_text("x")

    run_dir = RunDirectory(tmp_path / "out").check()
    run_dir.begin({})
    run_dir.write_all([("a.txt", here), ("b.txt", lambda p: p.write_text("y"))],
                      meanwhile=lambda: order.append("meanwhile"))
    assert order == ["meanwhile", "here"]
    assert (tmp_path / "out" / "b.txt").read_text() == "y"

    def broken():
        raise RuntimeError("summary failed")

    def living_children() -> set[int]:
        return {pid for pid in descendants(os.getpid()) if alive(pid)}

    before = living_children()
    with pytest.raises(RuntimeError, match="summary failed"):
        run_dir.write_all([("c.txt", here), ("d.txt", slow_child)], meanwhile=broken)
    assert living_children() <= before
    assert not (tmp_path / "out" / "d.txt").exists()


KILL_DURING_WRITE = """
import os, signal, sys
import stokesfil.plotting
def killed(result, path, t_from=None):
    open(path, "wb").write(b"\\x89PNG half")
    os.kill(os.getpid(), signal.SIGKILL)
stokesfil.plotting.beat_figure = killed
from stokesfil.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_kill_during_the_write_phase_leaves_a_marked_directory(tmp_path):
    """SIGKILL while beat.png is written, into a directory with an earlier run: the summary
    says running (not the earlier ok), the earlier beat.png is gone, no truncated file
    carries an output's name, and the next run clears the partial file."""
    out = tmp_path / "out"
    assert run_cli(["run", "--T", "0.3", "--quiet", "--out", str(out)]) == 0
    proc = subprocess.run([sys.executable, "-c", KILL_DURING_WRITE, "run", "--T", "0.3",
                           "--quiet", "--out", str(out)], env=subprocess_env(),
                          capture_output=True, timeout=600)
    assert proc.returncode == -signal.SIGKILL
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "running"
    names = sorted(p.name for p in out.iterdir())
    assert "beat.png" not in names
    # the figure is drawn in a forked child, and written again here when the child dies:
    # each attempt leaves its partial file
    partial = [n for n in names if ".partial-" in n]
    assert 1 <= len(partial) <= 2 and all(n.endswith(".png") for n in partial)
    with np.load(out / "trajectory.npz") as traj:  # complete (renamed into place whole)
        assert traj["t"][-1] == pytest.approx(0.3)
    assert run_cli(["run", "--T", "0.3", "--quiet", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["beat.png", "summary.json",
                                                     "trajectory.npz"]


def test_run_directory_checks_before_any_work(tmp_path):
    file = write(tmp_path / "f", "x")
    with pytest.raises(ParameterError, match="is a file; it must name a directory"):
        RunDirectory(file).check()
    with pytest.raises(ParameterError, match="cannot create the directory"):
        RunDirectory(file / "sub").check()


# --- one line, exit 2, instead of a traceback --------------------------------------------

def _bad_scene_inputs(tmp_path: Path) -> dict[str, list[str]]:
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(b"[scene]\nN = 20  # caf\xe9\n")
    return {"dir": ["--scene", str(tmp_path)], "latin1": ["--scene", str(latin1)]}


@pytest.mark.parametrize("case, flags, pattern", [
    ("out is a file", ["--out", "{file}"], r"--out .* is a file; it must name a directory"),
    ("out read-only", ["--out", str(UNWRITABLE / "run")], r"--out .*cannot create the "
                                                          r"directory \(Operation not permitted"),
    ("scene is a directory", ["{dir}"], r"scene file .* is a directory, not a TOML file"),
    ("scene not UTF-8", ["{latin1}"], r"scene file .*latin1\.toml is not UTF-8 text"),
    ("eps 1e-300", ["--eps", "1e-300"], r"eps must be in \[0\.05 ds, 1\] = \[0\.0025, 1\] "
                                        r"for N = 20 .*got 1e-300"),
    ("eps 1e-10 T 1", ["--eps", "1e-10", "--T", "1"], r"eps must be in \[0\.05 ds, 1\]"),
    ("T 1e306", ["--T", "1e306"], r"\bT must be in \(0, 1e\+06\], got 1e\+306"),
    ("sample-dt 1e-320", ["--sample-dt", "1e-320"], r"sample_dt must be >= T / 1e\+07"),
    ("negative dt", ["--dt", "-1e-5"], r"\bdt must be in \[1e-12, 1\), got -1e-05"),
    ("negative Mb", ["--Mb", "-2e0"], r"\bMb must be in \[0, inf\), got -2\.0"),
])
def test_bad_run_input_is_one_line_and_exit_2(case, flags, pattern, tmp_path, capsys):
    file = write(tmp_path / "file", "not a directory")
    scene_inputs = _bad_scene_inputs(tmp_path)
    argv = []
    for flag in flags:
        if flag in ("{dir}", "{latin1}"):
            argv += scene_inputs[flag[1:-1]]
        else:
            argv.append(flag.format(file=file))
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    assert run_cli(["run", *argv, "--quiet"]) == 2
    line = one_error_line(capsys)
    assert re.search(pattern, line), line


def test_verify_out_naming_a_file_is_one_line(tmp_path, capsys):
    file = write(tmp_path / "file", "x")
    assert run_cli(["verify", "--quick", "--only", "kernel_no_slip", "--out", str(file)]) == 2
    one_error_line(capsys)


def test_os_error_in_any_subcommand_is_one_line(monkeypatch, capsys):
    """The CLI boundary turns an OSError from any handler into one line and exit 2."""
    def handler(_):
        raise PermissionError(13, "Permission denied", "/somewhere/report.md")

    monkeypatch.setattr("stokesfil.cli.cmd_integrators", handler)
    assert run_cli(["integrators"]) == 2
    assert one_error_line(capsys) == ("stokesfil: error: /somewhere/report.md: "
                                      "Permission denied")


def test_negative_numbers_reach_the_range_check():
    assert join_negative_values(["run", "--dt", "-1e-5", "--T", "2"]) == [
        "run", "--dt=-1e-5", "--T", "2"]
    assert join_negative_values(["run", "--quiet", "--T", "-3"]) == ["run", "--quiet",
                                                                       "--T=-3"]
    assert join_negative_values(["run", "--out", "-x"]) == ["run", "--out", "-x"]
    # sweep grids: a range or a list that starts with a negative number
    assert join_negative_values(["sweep", "--dphi0", "-0.5:0.5:0.25", "--quiet"]) == [
        "sweep", "--dphi0=-0.5:0.5:0.25", "--quiet"]
    assert join_negative_values(["sweep", "--dphi0", "-0.5,0.49"]) == ["sweep",
                                                                    "--dphi0=-0.5,0.49"]
    assert join_negative_values(["sweep", "--dphi0", "-0.5:x"]) == ["sweep", "--dphi0",
                                                                 "-0.5:x"]


# --- runs that cannot be stopped or never end --------------------------------------------

def test_chunks_are_bounded_in_cost():
    """The first chunk is sized from the step-cost estimate: at N = 2000 (n = 4000) an
    Euler chunk is a handful of steps, a Jacobian method one step (run in a worker thread);
    at N = 20 the chunk stays large (no Python overhead in the loop)."""
    euler_2000 = step_seconds_estimate(4000, 1, False)
    assert euler_2000 == pytest.approx(2e-9 * 4000 ** 2)
    assert chunk_steps_for(euler_2000) * euler_2000 <= CHUNK_SECONDS
    assert chunk_steps_for(step_seconds_estimate(4000, 6, True)) == 1
    assert chunk_steps_for(step_seconds_estimate(40, 1, False)) > 50_000
    assert chunk_steps_for(0.0) == MAX_CHUNK_STEPS


@pytest.mark.parametrize("flags", [
    # the default method (bdf) at N = 2000: its first step forms a 4000 x 4000 Jacobian,
    # about a minute of compiled work, run in a worker thread while the main thread waits
    ["--N", "2000", "--T", "1"],
    # forward Euler in chunks of ~0.25 s (at N = 200 it is stable below dt = 3.6e-9; at
    # N = 2000 only below ~4e-13, so it cannot run there at all); 3.3e7 steps, about 1000 s
    # on a fast CPU (AMD Zen 5, where 3.3e4 of them end before the signal comes): the run
    # cannot end before the signal on any CPU, so no race decides the test
    ["--N", "200", "--integrator", "euler", "--dt", "3e-9", "--T", "0.1"],
], ids=["default-N2000", "euler-N200"])
@pytest.mark.signals
def test_ctrl_c_is_honoured_in_long_compiled_work(flags, tmp_path):
    """SIGINT once the progress bar shows: exit 130, one line, summary status interrupted.
    The child starts with the signals at their defaults (a background job inherits SIGINT
    as ignored: tests/test_launch.py runs this test so). The 120 s timeout only guards
    against a hang."""
    out = tmp_path / "out"
    method = (flags[flags.index("--integrator") + 1] if "--integrator" in flags
              else DEFAULTS["integrator"])
    proc = subprocess.Popen([sys.executable, "-m", "stokesfil", "run", *flags, "--out",
                             str(out)], env=subprocess_env(), stderr=subprocess.PIPE,
                            stdout=subprocess.PIPE, preexec_fn=default_signal_dispositions)
    seen = b""
    while method.encode() not in seen:  # the progress bar is up: the loop is running
        chunk = proc.stderr.read1(4096)
        assert chunk, seen.decode(errors="replace")
        seen += chunk
    time.sleep(1.0)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        stdout, stderr = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:  # say what the process had printed (a compile?)
        proc.kill()
        stdout, stderr = proc.communicate()
        pytest.fail("no exit 120 s after SIGINT; stderr: "
                    + (seen + stderr).decode(errors="replace")[-2000:])
    waited = time.monotonic() - sent
    assert proc.returncode == 130, (seen + stderr).decode(errors="replace")
    assert stderr.decode().rstrip().endswith("stokesfil: interrupted")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["scene"]["n_segments"] == int(flags[flags.index("--N") + 1])
    assert math.isfinite(waited)


def test_spectral_estimate_refuses_a_run_that_would_never_end(tmp_path, capsys):
    """euler at K = 5e7: stable only for dt <= ~1.5e-9, 1.3e10 steps to T = 20."""
    assert run_cli(["run", "--integrator", "euler", "--K", "5e7", "--quiet", "--out",
                    str(tmp_path)]) == 2
    line = one_error_line(capsys)
    match = re.search(r"euler is stable here only for dt <= ([0-9.e-]+) \(spectral estimate "
                      r"at t=0\), so T=20 takes at least ([0-9.e+]+) steps, more than "
                      r"max_steps=5e\+07", line)
    assert match, line
    assert 1e-9 < float(match.group(1)) < 3e-9
    assert float(match.group(2)) == pytest.approx(20 / float(match.group(1)), rel=1e-2)


def test_fixed_step_count_beyond_max_steps_is_refused():
    with pytest.raises(ParameterError, match=r"euler at dt=1e-09 takes 2e\+07 steps to "
                                             r"T=0\.02, more than max_steps=1e\+06"):
        integrate(single_scene(), "euler", 0.02, dt=1e-9, max_steps=1_000_000)


# --- honest output and help ----------------------------------------------------------------

def test_omega_too_short_run_says_so_and_suggests_a_T(tmp_path, capsys):
    assert run_cli(["run", "--T", "0.5", "--quiet", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    match = re.search(r"omega not measured: no left switch in the whole run, 2 needed in "
                      r"\[T\*, T\] = \[0\.375, 0\.5\]; T = 0\.5 is too short for M_b = 1 "
                      r"\(beat period about ([0-9.]+) T\): try --T ([0-9.]+)", err)
    assert match, err
    period, suggested = float(match.group(1)), float(match.group(2))
    assert suggested == pytest.approx(3 * period / 0.25, rel=1e-2)


def test_omega_window_before_tstar_is_said(tmp_path, capsys):
    """M_b = 1, T = 4, T* = 3.9: fewer than two left switches after T*, so omega comes from
    the last full period, which starts before T*; the summary and stderr say so."""
    assert run_cli(["run", "--T", "4", "--Tstar", "3.9", "--quiet", "--out",
                    str(tmp_path)]) == 0
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "summary.json").read_text())
    a, b = summary["omega_window"][0]
    assert a < 3.9 and summary["omega"][0] == pytest.approx(1.0 / (b - a))
    assert f"omega is measured over [{a:.4g}, {b:.4g}], which starts before T* = 3.9" in err
    assert summary["omega_notes"][0] in err


def test_run_help_states_units_and_real_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for phrase in ("T = l^4 mu / B", "M_b in B / l", "default 0.75 T",
                   "pair base separation in l", "Stokeslet regularization in l"):
        assert phrase in text, phrase
    for name, m in METHODS.items():
        info = m.info
        if info.default_dt is not None:
            assert re.search(rf"{re.escape(name)}[^;)]* {info.default_dt:g}\b", text), name
        if info.default_rtol is not None:
            assert re.search(rf"{re.escape(name)}[^;)]* {info.default_rtol:g}\b", text), name
    assert "default 15" not in text


def test_version_and_python_dash_m():
    from stokesfil import __version__

    for argv in (["-m", "stokesfil", "--version"],):
        proc = subprocess.run([sys.executable, *argv], env=subprocess_env(),
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0 and proc.stdout.strip() == f"stokesfil {__version__}"
    proc = subprocess.run([sys.executable, "-m", "stokesfil", "run", "--N", "1"],
                          env=subprocess_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and proc.stderr.strip().startswith("stokesfil: error: N ")


def test_leave_runs_the_exit_functions_flushes_and_keeps_the_exit_code(tmp_path):
    """Commands and pool workers exit without the interpreter's teardown (cli.leave,
    executors._exit_at_once) but lose nothing: a buffered write to a pipe, what an exit
    function prints, the exit code, and the workers' results."""
    code = ("import atexit, sys\n"
            "from stokesfil.cli import leave\n"
            "atexit.register(lambda: print('exit function ran'))\n"
            "sys.stdout.write('buffered, no newline')\n"
            "leave(3)\n"
            "print('not reached')\n")
    proc = subprocess.run([sys.executable, "-c", code], env=subprocess_env(),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3, proc.stderr
    assert proc.stdout == "buffered, no newlineexit function ran\n"
    script = tmp_path / "pool_probe.py"
    script.write_text(
        "from stokesfil.sweep.executors import LocalPool\n"
        "if __name__ == '__main__':\n"
        "    pool = LocalPool(2)\n"
        "    futures = [pool.submit(dict, {'i': i}, '1') for i in range(6)]\n"
        "    print(sorted(pool.outcome(f)['results']['i'] for f in futures))\n"
        "    workers = list(pool._pool._processes.values())\n"
        "    pool.close()\n"
        "    print(sorted(w.exitcode for w in workers))\n")
    proc = subprocess.run([sys.executable, str(script)], env=subprocess_env(),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    results, exitcodes = proc.stdout.splitlines()
    assert results == "[0, 1, 2, 3, 4, 5]"
    assert set(eval(exitcodes)) == {0}  # every worker ended, and ended normally


def test_license_and_citation_match_the_project():
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert project["license"] == {"text": "BSD-3-Clause"}
    license_text = (REPO / "LICENSE").read_text()
    assert "Redistribution and use in source and binary forms" in license_text
    assert "Neither the name of the copyright holder" in license_text  # the third clause
    citation = (REPO / "CITATION.cff").read_text()
    assert "cff-version: 1.2.0" in citation
    assert "10.1017/jfm.2017.816" in citation
    assert re.search(r"^title: .*stokesfil", citation, re.M)
    assert f"version: {project['version']}" in citation
    assert "license: BSD-3-Clause" in citation
    for author in ("Guo", "Fauci", "Shelley", "Kanso"):
        assert f"family-names: {author}" in citation


def test_base_angle_rate_comes_from_the_model_velocities():
    """dtheta_b/dt from the RHS at the samples agrees with a fine finite difference away
    from switches, and gives the same post-switch peak on 1e-3 samples in every beat (1523
    rad/T at M_b = 2), where np.gradient on those samples reads about 1210."""
    from stokesfil import observables as obs

    fine = integrate(single_scene(2.0), "ros34pw2", 0.5, rtol=1e-9, sample_dt=1e-5)
    rate = obs.base_angle_rates(fine)[:, 0]
    theta = obs.base_angles(fine)[:, 0]
    smooth = (fine.t > 0.05) & (fine.t < fine.event_t[0] - 0.02)
    np.testing.assert_allclose(rate[smooth], np.gradient(theta, fine.t)[smooth], rtol=2e-3,
                               atol=1e-3)
    coarse = integrate(single_scene(2.0), "ros34pw2", 1.0, sample_dt=1e-3)
    model = obs.base_angle_rates(coarse)[:, 0]
    gradient = np.gradient(obs.base_angles(coarse)[:, 0], coarse.t)
    model_peaks, gradient_peaks = [], []
    for t_event in coarse.event_t[2:]:  # past the start-up transient
        after = (coarse.t >= t_event - 1e-12) & (coarse.t < t_event + 0.02)
        model_peaks.append(np.abs(model[after]).max())
        gradient_peaks.append(np.abs(gradient[after]).max())
    fine_peak = np.abs(rate[fine.t >= fine.event_t[2] - 1e-12]).max()
    np.testing.assert_allclose(model_peaks, fine_peak, rtol=2e-3)
    assert max(gradient_peaks) < 0.9 * fine_peak


def test_beat_figure_labels(tmp_path):
    from stokesfil.plotting.beat import _switch_label, beats_label

    result = integrate(single_scene(2.0), "ros34pw2", 2.0)
    ts = result.event_t[result.event_alpha > 0]
    assert beats_label(result, 0, ts[-2], ts[-1]) == f"beat {ts.size - 1} of {ts.size - 1}"
    assert beats_label(result, 0, ts[-4], result.t_end) == (
        f"beats {ts.size - 3}-{ts.size - 1} of {ts.size - 1}")
    assert _switch_label(single_scene().filaments[0]) == "Theta = 0.15 pi"
    tilted = single_scene(theta_left=0.1 * math.pi, theta_right=0.4 * math.pi)
    assert _switch_label(tilted.filaments[0]) == "theta_L, theta_R = 0.1 pi, 0.4 pi"


def test_cold_compile_cache_is_announced(tmp_path, monkeypatch, capsys):
    import stokesfil._numba_cache as cache

    monkeypatch.setattr(cache, "cache_is_cold", lambda dispatcher, args: True)
    assert run_cli(["run", "--T", "0.2", "--out", str(tmp_path)]) == 0
    assert "compiling bdf for PlanarSystem (first run of this method" in capsys.readouterr().err


def test_cold_cache_detection(tmp_path):
    """A fresh cache directory is cold for a cached kernel and these arguments' types; this
    checkout's is warm once the kernel ran with them, and still cold for other types."""
    code = ("import numpy as np\n"
            "from stokesfil._numba_cache import cache_is_cold\n"
            "from stokesfil.integrators.base import scaled_error_norm as f\n"
            "x = np.ones(3)\n"
            "print(cache_is_cold(f, (x, x, x, x)), cache_is_cold(f, (x, x, x, x[::2])))")
    cold = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=subprocess_env(XDG_CACHE_HOME=str(tmp_path)), timeout=300)
    assert cold.stdout.split() == ["True", "True"], cold.stderr
    from stokesfil.integrators.base import scaled_error_norm

    x = np.ones(3)
    scaled_error_norm(x, x, x, x)  # compiled and cached here for C-contiguous arrays
    warm = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=subprocess_env(), timeout=300)
    assert warm.stdout.split() == ["False", "True"], warm.stderr


def test_read_only_home_warns_once_about_the_compile_cache():
    env = subprocess_env(HOME=str(UNWRITABLE), XDG_CACHE_HOME=str(UNWRITABLE / "cache"))
    proc = subprocess.run([sys.executable, "-c", "import stokesfil.model.system, "
                           "stokesfil.integrators.driver"], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "compile cache" in ln]
    assert len(lines) == 1, proc.stderr
    assert "NUMBA_CACHE_DIR" in lines[0] and str(UNWRITABLE) in lines[0]


def test_readme_outputs_are_ignored_by_git():
    """git status stays clean after the README commands: every directory they write is in
    .gitignore (default run and report directories, --out runs/a, caches)."""
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    paths = ["stokesfil-run/summary.json", "stokesfil-reports/verification.md",
             "runs/a/beat.png", "stokesfil.egg-info/PKG-INFO", ".pytest_cache/x",
             ".hypothesis/x", ".benchmarks/x", "tests/__pycache__/x.pyc",
             "stokesfil-converge/report.md", "sweep-figures/q.png", "pairs.sqlite"]
    proc = subprocess.run(["git", "check-ignore", *paths], cwd=REPO, capture_output=True,
                          text=True)
    assert sorted(proc.stdout.split()) == sorted(paths)
