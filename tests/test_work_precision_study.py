"""``stokesfil study work-precision --scene FILE`` on a tiny scene, the shipped scenes and the
reference rules. One study run (module fixture): one filament, N = 10, M_b = 2, T = 1, omega
over [0.4, 1]; ros34pw2 at rtol 1e-3 and 1e-4 and forward Euler at dt = 2^-13 (beyond its
stability limit at N = 10, 6.3e-5) and 2^-14, each run once. No timing is asserted: the
recommendation is checked against the records' own times.
"""

from __future__ import annotations

import json
import math

import pytest

from stokesfil.cli import main as cli_main
from stokesfil.model.scene import load_scene_file, pair_scene, shipped_scene_names, single_scene
from stokesfil.studies.bench import plan
from stokesfil.studies.bench.plan import Setting
from stokesfil.studies.bench.recommend import recommend
from stokesfil.studies.bench.report import case_result

TINY_SCENE = """
[scene]
N = 10

[[filament]]
Mb = 2.0

[run]
T = 1.0
Tstar = 0.4
"""
# ros34pw2 at rtol 1e-3 measured 5.4 % off in omega, Euler at 2^-14 3.5e-4: a 10 % target is
# met by both, by construction; 1e-9 is far below the reference's own uncertainty (3e-5)
EASY_TARGET = 0.1


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("wp")
    scene = d / "tiny.toml"
    scene.write_text(TINY_SCENE)
    out = d / "out"
    code = cli_main(["study", "work-precision", "--scene", str(scene), "--methods", "ros34pw2",
                     "euler", "--rtols", "1e-3,1e-4", "--dts", "2^-13,2^-14", "--repeats", "1",
                     "--target", str(EASY_TARGET), "--no-costs", "--out", str(out)])
    assert code == 0
    return json.loads((out / "work_precision.json").read_text()), out


def test_the_study_writes_json_md_and_figure(study):
    doc, out = study
    assert (out / "work_precision.png").stat().st_size > 10_000
    md = (out / "work_precision.md").read_text()
    assert "### Recommendation" in md and "uncertainty" in md
    (case,) = doc["cases"]
    assert case["name"] == "tiny" and case["status"] == "INFO"
    assert doc["target"] == EASY_TARGET
    tested = [r for r in doc["records"] if r["tested"]]
    assert sorted((r["integrator"], r["setting"]) for r in tested) == [
        ("euler", "dt=2^-13"), ("euler", "dt=2^-14"), ("ros34pw2", "rtol=0.0001"),
        ("ros34pw2", "rtol=0.001")]
    assert all(r["T"] == 1.0 and r["window_start"] == 0.4 for r in doc["records"])
    assert "N = 10" in doc["records"][0]["scene"]


def test_the_recommendation_is_the_cheapest_setting_meeting_the_target(study):
    doc, _ = study
    records = doc["records"]
    meeting = [r for r in records if r["tested"] and r["status"] == "ok"
               and r["error_omega"] is not None and r["error_omega"] <= EASY_TARGET]
    assert {r["integrator"] for r in meeting} == {"ros34pw2", "euler"}
    cheapest = min(meeting, key=lambda r: r["wall_seconds"])
    rec = recommend(records, "tiny", EASY_TARGET)
    assert rec["met"] and rec["best"]["setting"] == cheapest["setting"]
    flag = f"--rtol {cheapest['rtol']:.3g}" if cheapest["rtol"] else "--dt"
    assert rec["line"].startswith(f"use {cheapest['integrator']} {flag}")
    assert f"<= {EASY_TARGET:g}" in rec["line"]
    assert doc["recommendations"]["tiny"] == rec["line"]
    # the unstable Euler step is kept with its reason, never recommended
    unstable = next(r for r in records if r["setting"] == "dt=2^-13")
    assert "diverged" in unstable["status"] and unstable["error_omega"] is None


def test_an_impossible_target_is_reported_as_not_met(study):
    doc, _ = study
    rec = recommend(doc["records"], "tiny", 1e-9)
    assert not rec["met"] and rec["best"] is None
    # below the reference's own uncertainty: the study says it cannot grade that finely
    assert rec["line"].startswith("no recommendation at omega error <= 1e-09")
    # a target above the uncertainty that no run meets names the most accurate run
    unc = rec["reference"]["uncertainty"]
    best_error = min(r["error_omega"] for r in doc["records"]
                     if r["tested"] and r["error_omega"] is not None)
    target = 0.5 * best_error
    assert unc < target
    rec = recommend(doc["records"], "tiny", target)
    assert not rec["met"] and rec["line"].startswith(f"no method meets omega error <= {target:g}")
    assert "the most accurate run was euler dt=2^-14" in rec["line"]


def test_an_undefined_reference_omega_grades_nothing(study):
    import copy

    records = copy.deepcopy(study[0]["records"])
    for r in records:
        if r["role"] == "omega-reference":
            r["omega"] = [math.nan]  # fewer than two left switches in the window
    rec = recommend(records, "tiny", EASY_TARGET)
    assert not rec["met"] and "the reference's omega is undefined" in rec["line"]
    assert "lengthen --T" in rec["line"]


def test_the_reference_is_another_method_with_a_stated_uncertainty(study):
    doc, _ = study
    records = doc["records"]
    for r in records:
        if r["tested"]:
            assert r["reference_omega"].split()[0] != r["integrator"]
    ref = next(r for r in records if r["role"] == "omega-reference")
    assert (ref["integrator"], ref["setting"]) == ("ros2", "rtol=1e-08")
    assert ref["reference_check"] == "ros2 rtol=1e-07"
    # measured 3.1e-5 (N = 10, T = 1); a converged reference, well below the target
    assert 1e-7 < ref["reference_uncertainty"] < 1e-3
    rec = recommend(records, "tiny", EASY_TARGET)
    assert rec["reference"]["run"] == "ros2 rtol=1e-08"


def test_the_alternate_reference_is_used_for_the_primary_method():
    refs = plan.default_references(single_scene(2.0), quick=False)
    primary, alternate = refs.omega
    assert primary.method == "ros2" and alternate.method == "ros34pw2"
    assert refs.omega_reference_for("ros2") == alternate
    assert refs.omega_reference_for("euler") == primary
    # the alternate (and its check) run only when the primary's method is tested
    assert refs.omega_runs(["euler"]) == [primary, refs.check_of(primary)]
    assert refs.omega_runs(["ros2", "euler"]) == [primary, refs.check_of(primary), alternate,
                                                  refs.check_of(alternate)]
    assert refs.check_of(primary) == Setting("ros2", rtol=1e-7)


def test_shipped_scenes_are_the_committed_cases():
    assert shipped_scene_names() == ["pair-Mb2", "pair-Mb3", "single"]
    for name, scene in (("single", single_scene(2.0)),
                        ("pair-Mb2", pair_scene(0.7, base_moment=2.0)),
                        ("pair-Mb3", pair_scene(0.7, base_moment=3.0))):
        loaded, run = load_scene_file(name)
        assert loaded == scene and run == {"T": 20.0, "Tstar": 15.0}
    cases = plan.default_cases(quick=False)
    assert [(c.name, c.t_end, c.window_start) for c in cases] == [
        ("single", 20.0, 15.0), ("pair-Mb2", 20.0, 15.0), ("pair-Mb3", 20.0, 15.0)]


def test_explicit_ladders_straddle_the_scenes_own_stability_limit():
    from stokesfil.integrators.spectral import spectral_dt_limit

    for n in (10, 20):
        scene = single_scene(2.0, n_segments=n)
        _, alpha = scene.initial_state()
        limit = spectral_dt_limit(scene.system(), alpha, method="euler")
        dts = [s.dt for s in plan.sweep_for("euler", "single", False, scene)]
        assert min(dts) < limit < max(dts)
        assert limit / 2 < min(dts)  # the stable rung is the largest power of 2^-1/2 below
    # at N = 20 the ladder is the committed one (2^-14, 2^-15.5, 2^-16)
    assert [s.label for s in plan.sweep_for("euler", "single", False, single_scene(2.0))] == [
        "dt=2^-14", "dt=2^-15.5", "dt=2^-16"]


@pytest.mark.parametrize("argv, needle", [
    (["--methods", "nope"], "nope"),
    (["--target", "0"], "target must be in (0, inf), got 0"),
    (["--target", "-1e-3"], "target must be in (0, inf)"),
    (["--rtols", "1e-4,abc"], "--rtols: 'abc' is not a number"),
    (["--dts", "0"], "--dts values must be positive"),
    (["--repeats", "0"], "repeats must be an integer >= 1"),
])
def test_bad_input_is_a_one_line_error(capsys, tmp_path, argv, needle):
    code = cli_main(["study", "work-precision", "--scene", "single", "--out",
                     str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()  # refused before anything ran or was written


def test_a_missing_scene_file_names_the_shipped_ones(capsys, tmp_path):
    code = cli_main(["study", "work-precision", "--scene", str(tmp_path / "none.toml")])
    err = capsys.readouterr().err
    assert code == 2 and "scene file not found" in err and "pair-Mb3" in err
    assert len(err.strip().splitlines()) == 1


def test_setting_flags_are_exact():
    assert Setting("ros34pw2", rtol=3.16e-6).flags == "--rtol 3.16e-06"
    dt = float(Setting("euler", dt=2.0**-16).flags.split()[1])
    assert dt == 2.0**-16 and math.isfinite(dt)


def _record(method: str, rtol: float, error: float, wall: float) -> dict:
    """A tested record of the shipped case 'single' as the study writes it (the fields the
    verdict reads)."""
    return {"case": "single", "integrator": method, "setting": f"rtol={rtol:g}", "dt": None,
            "rtol": rtol, "atol": rtol, "T": 20.0, "window_start": 15.0, "t_state": 0.04,
            "scene": "1 filament", "omega": [7.0], "error_omega": error, "error_state": 1e-6,
            "wall_seconds": wall, "cpu_seconds": wall, "repeats": 1, "steps": 100,
            "rhs_evals": 200, "stats": {}, "status": "ok", "role": "sweep",
            "reference_omega": "ros2 rtol=1e-08", "reference_state": "rk4 dt=2^-19",
            "reference_uncertainty": None, "tested": True, "wall_seconds_repeats": [wall],
            "cpu_seconds_repeats": [wall], "wall_spread": 0.0, "n_events": 10,
            "status_state": "ok", "wall_seconds_state": 0.001, "steps_state": 5,
            "rhs_evals_state": 10, "cpu_seconds_state": 0.001, "repeats_state": 1,
            "solver_seconds": wall, "t_state_reached": 0.04}


@pytest.mark.parametrize(("methods", "status", "says", "never"), [
    # only bdf and cvode-compiled: the Euler, scipy and cvode comparisons are not measured
    (("bdf", "cvode-compiled"), "INFO",
     "no target measured; not measured: vs_euler, vs_scipy, vs_cvode", "targets not met"),
    # the cvode peer run and 3x slower than bdf: its target (1x) met; Euler, scipy not run
    (("bdf", "cvode"), "INFO", "every measured target met; not measured: vs_euler, vs_scipy",
     "targets not met"),
    # scipy-lsoda run and only 2x slower: its 5x target is not met, measured
    (("bdf", "scipy-lsoda"), "FINDING", "targets not met: vs_scipy", "not met: vs_euler"),
])
def test_a_speed_up_target_whose_method_was_not_run_is_not_measured_not_unmet(
        methods, status, says, never):
    walls = {"bdf": 0.25, "cvode-compiled": 0.31, "cvode": 0.75, "scipy-lsoda": 0.5}
    records = [_record(m, r, 5e-4, walls[m]) for m in methods for r in (1e-5, 1e-6)]
    result = case_result(records, "single")
    assert result.status == status
    assert says in result.details and never not in result.details
