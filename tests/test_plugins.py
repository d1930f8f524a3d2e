"""A user's own integrator registered from outside the package (stokesfil.integrators.plugins):
the plugin files of tests/plugins/ (Heun's method, order 2, at a fixed step and adaptive; a
mis-weighted Heun that is only first order) in run, verify's convergence_dt, sweep workers.

convergence_dt runs on a coarse filament (N = 8, M_b = 2: its forward-Euler step limit is
about (20 / 8)^4 times the suite's, and so are the fixed steps), where the Python steps of
the plugins are affordable; its criterion is the suite's (|p - 2| <= 0.3 for order 2).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from clihelpers import one_error_line, run_cli

import stokesfil as sf
from stokesfil.errors import ParameterError
from stokesfil.integrators import registry
from stokesfil.model.scene import load_scene_file

PLUGINS = Path(__file__).parent / "plugins"
HEUN = str(PLUGINS / "heun.py")
HEUN_EULER = str(PLUGINS / "heun_euler.py")
BROKEN = str(PLUGINS / "broken_heun.py")
DOP853 = str(PLUGINS / "scipy_dop853.py")


def test_a_plugin_file_registers_its_methods_for_this_process_and_workers():
    assert registry.load_plugin(HEUN) == ["heun"]
    assert registry.get("heun").info.kind == "plugin"
    import os

    assert str(Path(HEUN).resolve()) in os.environ[registry.PLUGINS_ENV]


def test_plugins_listed_in_the_environment_load_on_lookup(monkeypatch):
    monkeypatch.setenv(registry.PLUGINS_ENV, HEUN_EULER)
    assert "heun-euler" not in registry.METHODS
    assert registry.get("heun-euler").info.adaptive


def test_entry_points_register_their_methods(monkeypatch):
    registry.load_plugin(HEUN)
    heun = registry.METHODS.pop("heun")

    class Entry:
        def load(self):
            return heun

    monkeypatch.setattr(registry, "_ENTRY_POINTS_LOADED", [False])
    monkeypatch.setattr("importlib.metadata.entry_points",
                        lambda group: [Entry()] if group == registry.ENTRY_POINT_GROUP else [])
    assert registry.get("heun") is heun


@pytest.mark.parametrize("source, words", [
    ("no_such_plugin_module", "--plugin must be an importable module or a .py file"),
    ("/nonexistent/p.py", "no such file"),
    ("json", "must define STOKESFIL_INTEGRATORS"),
])
def test_bad_plugins_are_one_line_errors(capsys, source, words):
    assert run_cli(["--plugin", source, "integrators"]) == 2
    assert words in one_error_line(capsys)


def test_a_plugin_may_not_take_a_registered_name(tmp_path):
    text = Path(HEUN).read_text().replace('MethodInfo("heun",', 'MethodInfo("bdf",')
    (tmp_path / "clash.py").write_text(text)
    with pytest.raises(ParameterError, match="'bdf' is already registered"):
        registry.load_plugin(str(tmp_path / "clash.py"))


def test_adaptive_plugin_locates_the_switches_of_ros2():
    registry.load_plugin(HEUN_EULER)
    scene = sf.single_scene(2.0, n_segments=8)
    ref = sf.integrate(scene, "ros2", 0.5, rtol=1e-10, stop_after_events=3)
    run = sf.integrate(scene, "heun-euler", 0.5, rtol=1e-8, stop_after_events=3)
    np.testing.assert_allclose(run.event_t, ref.event_t, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(run.event_alpha, ref.event_alpha)
    s = run.stats
    assert s["steps"] > 0 and s["rhs_evals"] == 2 * (s["steps"] + s["rejected_steps"]
                                                     + s["event_location_steps"])
    assert s["lu_decompositions"] is None and s["jacobian_evals"] == 0


def test_run_cli_with_a_plugin(tmp_path):
    out = tmp_path / "run"
    assert run_cli(["run", "--plugin", HEUN_EULER, "--integrator", "heun-euler", "--rtol", "1e-6",
                    "--Mb", "2", "--N", "8", "--T", "0.3", "--quiet", "--no-figures",
                    "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["n_switches"] >= 1
    assert summary["stats"]["steps"] > 0 and summary["stats"]["lu_decompositions"] is None


def _convergence_rows(tmp_path, plugin: str) -> list[dict]:
    out = tmp_path / "verify"
    run_cli(["verify", "--plugin", plugin, "--only", "convergence_dt", "--N", "8",
             "--Mb", "2", "--out", str(out)])
    report = json.loads((out / "verification.json").read_text())
    (check,) = [c for c in report["checks"] if c["name"] == "convergence_dt"]
    return check["data"]["rows"]


@pytest.mark.slow
def test_verify_grades_a_correct_plugin_at_its_order_and_fails_a_broken_one(tmp_path):
    """Heun passes its order-2 rows (switch-free and located switching: measured 2.00 and
    1.98); the mis-weighted Heun fails them (measured 1.00). The step-end rows are not
    asserted: on this coarse filament their errors scatter for the native methods too (rk4
    0.98 and ros34pw2 0.04 on the same run, heun 0.58)."""
    registry.load_plugin(BROKEN)
    rows = _convergence_rows(tmp_path, HEUN)
    heun = [r for r in rows if r["method"] == "heun" and r["events"] != "step-end"]
    assert len(heun) == 2 and all(r["passed"] for r in heun), heun
    assert all(abs(r["observed order"] - 2.0) < 0.1 for r in heun)
    broken = [r for r in rows if r["method"] == "broken-heun"]
    nominal = [r for r in broken if r["events"] != "step-end"]
    assert nominal and not any(r["passed"] for r in nominal), broken
    assert all(abs(r["observed order"] - 1.0) < 0.3 for r in nominal)


def test_sweep_workers_in_other_processes_load_the_plugin(tmp_path):
    """--workers 1 runs in a spawned process: it finds the plugin through the environment."""
    store = tmp_path / "s.sqlite"
    assert run_cli(["sweep", "--plugin", HEUN_EULER, "--integrator", "heun-euler",
                    "--Mb", "2", "--dphi0", "0.3", "--N", "8", "--T", "0.05", "--workers", "1",
                    "--quiet", "--store", str(store)]) == 0
    from stokesfil.sweep.store import Store

    rows = Store(store).rows()
    assert len(rows) == 1 and rows[0]["status"] == "ok" and rows[0]["results"]["steps"] > 0


def test_integrators_lists_a_plugin(capsys):
    assert run_cli(["--plugin", HEUN, "integrators"]) == 0
    assert any(line.startswith("heun ") for line in capsys.readouterr().out.splitlines())


@pytest.mark.slow
def test_manufactured_solution_grades_a_correct_plugin_and_fails_a_broken_one(
                                                                             tmp_path):
    """mms_time (quick: N = 6) grades every loaded plugin: Heun converges at order 2 in
    state and switch times (measured 2.01, 2.00), the mis-weighted Heun does not (0.88)."""
    registry.load_plugin(BROKEN)
    out = tmp_path / "mms"
    run_cli(["verify", "--plugin", HEUN, "--only", "mms_time", "--out", str(out)])
    report = json.loads((out / "verification.json").read_text())
    (check,) = [c for c in report["checks"] if c["name"] == "mms_time"]
    located = {r["method"]: r for r in check["data"]["rows"] if r["events"] == "located"}
    assert located["heun"]["passed"] and abs(located["heun"]["state order"] - 2.0) < 0.1
    assert not located["broken-heun"]["passed"]
    assert abs(located["broken-heun"]["event order"] - 1.0) < 0.2


TINY_SCENE = """
[scene]
N = 6

[[filament]]
Mb = 2.0

[run]
T = 1.2
Tstar = 0.1
"""


@pytest.mark.slow
def test_work_precision_study_runs_a_plugin_with_its_own_work_counts(tmp_path):
    """study work-precision with the adaptive Heun-Euler plugin at two tolerances on a
    coarse filament (N = 6, T = 1.2: omega over [0.1, 1.2]): its records carry the steps
    and RHS evaluations that a direct run of the same setting counts (the driver's steps,
    ode's RHS calls, two per step tried). Slow: about 50 s of Python steps under load."""
    scene_file = tmp_path / "tiny6.toml"
    scene_file.write_text(TINY_SCENE)
    out = tmp_path / "wp"
    assert run_cli(["study", "work-precision", "--plugin", HEUN_EULER, "--scene",
                    str(scene_file), "--methods", "heun-euler", "--rtols", "1e-3,1e-4",
                    "--repeats", "1", "--target", "0.1", "--no-costs", "--out",
                    str(out)]) == 0
    doc = json.loads((out / "work_precision.json").read_text())
    tested = {r["rtol"]: r for r in doc["records"] if r["tested"]}
    assert sorted(tested) == [1e-4, 1e-3]
    assert {r["integrator"] for r in tested.values()} == {"heun-euler"}
    assert "heun-euler" in (out / "work_precision.md").read_text()
    scene, _ = load_scene_file(str(scene_file))
    for rec in tested.values():
        assert rec["status"] == "ok" and rec["error_omega"] is not None
        s = rec["stats"]
        assert rec["steps"] == s["steps"] > 0 and rec["rhs_evals"] == s["rhs_evals"]
        assert s["rhs_evals"] == 2 * (s["steps"] + s["rejected_steps"]
                                      + s["event_location_steps"])
    direct = sf.integrate(scene, "heun-euler", 1.2, rtol=1e-3, atol=1e-3).stats
    assert (direct["steps"], direct["rhs_evals"]) == (tested[1e-3]["steps"],
                                                      tested[1e-3]["rhs_evals"])
    # the tighter tolerance takes more steps
    assert tested[1e-4]["steps"] > tested[1e-3]["steps"]


@pytest.mark.slow
def test_sweep_on_two_workers_records_the_plugin_and_its_work(tmp_path):
    """A sweep of two single-filament runs on a pool of 2 worker processes: each row names
    the plugin and carries its work counters (RHS = 2 per step tried, no Jacobians). Slow:
    36 s under load, mostly starting the workers (the one-worker test above is the quick
    check that workers load a plugin)."""
    store = tmp_path / "s.sqlite"
    assert run_cli(["sweep", "--plugin", HEUN_EULER, "--kind", "filament", "--integrator",
                    "heun-euler", "--Mb", "1,2", "--N", "8", "--T", "0.05", "--workers", "2",
                    "--quiet",
                    "--store", str(store)]) == 0
    from stokesfil.sweep.store import Store

    rows = Store(store).rows()
    assert len(rows) == 2 and {r["status"] for r in rows} == {"ok"}
    for row in rows:
        assert row["params"]["integrator"] == "heun-euler"
        work = row["results"]
        assert work["steps"] > 0 and work["jacobian_evals"] == 0
        assert work["rhs_evals"] >= 2 * (work["steps"] + work["rejected_steps"])


def test_a_stretch_plugin_wrapping_scipy_dop853_gives_bdfs_omega():
    """scipy's DOP853 through sf.ode, one solve_ivp call per stretch between switches (its
    own events): on a coarse filament (N = 6, M_b = 2, T = 1) its switch times and omega
    over [0.4, 1] agree with bdf at rtol 1e-9 within 1e-4 (measured at N = 8, T = 2: 5.9e-5
    in omega at rtol 1e-6, 6.1e-7 at 1e-8); the work counts are the library's steps and
    ode's RHS calls."""
    from stokesfil.observables import frequency

    registry.load_plugin(DOP853)
    scene = sf.single_scene(2.0, n_segments=6)
    ref = sf.integrate(scene, "bdf", 1.0, rtol=1e-9)
    run = sf.integrate(scene, "scipy-dop853", 1.0, rtol=1e-6)
    assert run.event_t.size == ref.event_t.size >= 4
    np.testing.assert_allclose(run.event_t, ref.event_t, rtol=0, atol=1e-4)
    np.testing.assert_array_equal(run.event_alpha, ref.event_alpha)
    w_ref, w = frequency(ref, 0, 0.4), frequency(run, 0, 0.4)
    assert abs(w - w_ref) <= 1e-4 * w_ref
    s = run.stats
    assert s["steps"] > 0 and s["event_location_steps"] == 0 and s["jacobian_evals"] == 0
    # DOP853: 12 RHS per step tried, 3 more per step for the dense output (events, samples)
    assert 12 * s["steps"] <= s["rhs_evals"] <= 20 * s["steps"]
    assert s["rejected_steps"] is None and s["lu_decompositions"] is None


def test_a_stretch_plugin_has_no_constant_step_mode():
    registry.load_plugin(DOP853)
    with pytest.raises(ParameterError, match="no constant-step mode"):
        sf.integrate(sf.single_scene(2.0, n_segments=6), "scipy-dop853", 0.1, adaptive=False,
                     dt=1e-3)


def test_a_stretch_plugin_must_be_adaptive(tmp_path):
    text = Path(DOP853).read_text().replace('"explicit", True,', '"explicit", False,')
    (tmp_path / "fixed_dop.py").write_text(text)
    with pytest.raises(ParameterError, match="needs adaptive=True"):
        registry.load_plugin(str(tmp_path / "fixed_dop.py"))
