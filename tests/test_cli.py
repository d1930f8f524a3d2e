"""The command line: ``stokesfil run`` outputs, one-line errors with exit code 2, and
``stokesfil integrators``."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from clihelpers import run_cli

from stokesfil import observables as obs
from stokesfil.cli import _BackgroundImport, _warm_figures
from stokesfil.integrators.registry import METHODS
from stokesfil.integrators.result import DEFAULTS
from stokesfil.model.scene import single_scene

SUMMARY_KEYS = {"omega", "sperm_number", "Q", "length_error_max", "steps", "rhs_evals",
                "wall_seconds", "integrator", "dt"}




def test_run_times_the_compile_apart_and_keeps_the_state_at_t(tmp_path, capsys):
    """The summary line and summary.json give the compile (or cache load) and the
    integration apart, both inside the command's wall time; --sample-dt longer than T
    still records the state at T."""
    code = run_cli(["run", "--T", "0.1", "--sample-dt", "5", "--quiet", "--no-figures",
                    "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads((tmp_path / "summary.json").read_text())
    compile_s, integrate_s = summary["compile_seconds"], summary["wall_seconds"]
    assert compile_s >= 0.0 and integrate_s >= 0.0
    assert compile_s + integrate_s <= summary["wall_seconds_total"]
    line = captured.out.splitlines()[0]
    assert re.match(rf"bdf: T=0.1 in {integrate_s:.2f} s \(\+ {compile_s:.2f} s compile or "
                    r"cache load\), \d+ steps", line), line
    with np.load(tmp_path / "trajectory.npz") as traj:
        np.testing.assert_array_equal(traj["t"], [0.0, 0.1])


def test_short_single_run_writes_outputs(tmp_path, capsys):
    code = run_cli(["run", "--T", "0.5", "--quiet", "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    # T = 0.5 holds no full beat: omega is NaN, and the run says why (not silently)
    assert re.fullmatch(r"note: filament 1: omega not measured: .*too short for M_b = 1 .*"
                        r"try --T [0-9.]+\n", captured.err), captured.err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert summary["omega"] == [None] and "too short" in summary["omega_notes"][0]
    assert SUMMARY_KEYS <= set(summary)
    assert isinstance(summary["omega"], list) and len(summary["omega"]) == 1
    assert isinstance(summary["sperm_number"], list) and len(summary["sperm_number"]) == 1
    assert summary["Q"] is None  # one filament
    assert summary["integrator"] == DEFAULTS["integrator"]  # the default
    assert isinstance(summary["steps"], int) and summary["steps"] > 0
    assert summary["rhs_evals"] >= summary["steps"]
    assert summary["wall_seconds"] >= 0.0
    assert 0.0 <= summary["length_error_max"] < 0.05  # inextensible to a few % at K = 5000
    assert (tmp_path / "beat.png").stat().st_size > 1000
    with np.load(tmp_path / "trajectory.npz") as traj:
        t, y = traj["t"], traj["y"]
        assert t[0] == 0.0 and t[-1] == pytest.approx(0.5)
        assert np.all(np.diff(t) >= 0)
        assert y.shape == (t.size, 2 * 20)
        assert np.all(np.isfinite(y))
        # T = 0.5 passes the first switch (t ~ 0.38): one event recorded, alpha -> -1
        np.testing.assert_array_equal(traj["event_alpha"], [-1.0])
    assert DEFAULTS["integrator"] in captured.out


def test_short_pair_run_gives_numeric_q(tmp_path, capsys):
    # M_b = 3 beats with period ~0.05 T, so both filaments switch in [T*, T] and Q is
    # measured (a shorter run reports Q as not measured: test_fresh_machine.py)
    code = run_cli(["run", "--filaments", "2", "--Mb", "3", "--T", "0.3", "--Tstar", "0.1",
                    "--quiet", "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert isinstance(summary["Q"], float) and -1.0 <= summary["Q"] <= 1.0
    assert len(summary["omega"]) == 2
    with np.load(tmp_path / "trajectory.npz") as traj:
        assert traj["y"].shape[1] == 2 * 2 * 20
        assert traj["alpha"].shape[1] == 2


BAD_INPUTS = [
    (["--N", "1"], r"\bN\b"),
    (["--eps", "-1"], r"\beps\b"),
    (["--K", "0"], r"\bK\b"),
    (["--dt", "0"], r"\bdt\b"),
    (["--theta", "2"], r"\btheta\b"),
    (["--theta-left", "0.5", "--theta-right", "0.1"], r"theta-left.*theta-right"),
    (["--filaments", "2", "--d", "0.3"], r"\bd\b"),
    (["--Mb", "nan"], r"\bMb\b"),
]


@pytest.mark.parametrize("flags, pattern", BAD_INPUTS, ids=[" ".join(f) for f, _ in BAD_INPUTS])
def test_bad_input_exits_2_with_one_line(flags, pattern, tmp_path, capsys):
    out = tmp_path / "out"
    code = run_cli(["run", *flags, "--T", "0.5", "--quiet", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    assert re.search(pattern, lines[0]), lines[0]
    assert not (out / "summary.json").exists()


def test_diverging_run_exits_2_with_time_and_step(tmp_path, capsys):
    """Forward Euler at dt = 3e-5, about twice its stability limit (~1.54e-5), blows up
    within a few dozen steps: one line with the time and step, summary status failed."""
    out = tmp_path / "out"
    code = run_cli(["run", "--integrator", "euler", "--dt", "3e-5", "--T", "0.5", "--quiet",
                    "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    match = re.search(r"\bt=([0-9.eE+-]+).*\bstep (\d+)", lines[0])
    assert match, lines[0]
    t_fail, step = float(match.group(1)), int(match.group(2))
    assert 0.0 < t_fail < 0.5 and step >= 1
    assert t_fail == pytest.approx(step * 3e-5, rel=1e-5)  # t printed to 6 digits
    assert "nan" not in lines[0].lower()
    # the run started, so its directory says it failed, and why; no result files
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"] == lines[0].split("error: ", 1)[1]
    assert summary["files"] == ["summary.json"]
    assert not (out / "trajectory.npz").exists()
    assert math.isfinite(t_fail)


def test_integrators_lists_every_method(capsys):
    assert run_cli(["integrators"]) == 0
    listed = {line.split()[0] for line in capsys.readouterr().out.splitlines()[1:] if line}
    assert set(METHODS) <= listed
    assert {"euler", "rk4", "semi-implicit", "ros2", "ros34pw2", "scipy-bdf", "scipy-radau",
            "scipy-lsoda", "cvode", "bdf"} <= listed


def test_the_figure_warm_up_runs_after_the_imports_and_never_fails_a_run():
    """``stokesfil run`` imports matplotlib and warms the figures' first-draw costs in a
    thread while its loop runs: ``then`` runs after the imports, its error is left to the
    outputs (which redo the work), and after a failed import it does not run. The warm-up
    itself (a tiny figure, one RHS call as the beat figure's rates make it) runs."""
    calls = []
    for modules, then in ((("json",), lambda: calls.append("ran")),
                          (("json",), lambda: 1 / 0),
                          (("stokesfil_no_such_module",), lambda: calls.append("after"))):
        background = _BackgroundImport(modules, then=then)
        background.start()
        background.join()
    assert calls == ["ran"]
    scene = single_scene(base_moment=2.0)
    _warm_figures(scene)
    obs.load_rate_kernel(scene)
