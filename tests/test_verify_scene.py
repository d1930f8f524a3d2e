"""``stokesfil verify --scene FILE``: the checks that apply run on the user's scene (its N and
M_b recorded), the others are reported as not applicable (INFO; skipped in JUnit).

The suite is the checkout's ``verification/suite.toml`` with shorter runs (``--suite DIR``):
convergence_N and length_vs_K to T = 1.5 on one filament at N = 10, M_b = 2 (omega over
[0.5, 1.5], about four beats). The dt study and the integrator agreement on a scene run in
the slow test (about a minute).
"""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from stokesfil.cli import main as cli_main
from stokesfil.model.scene import single_scene
from stokesfil.studies.verification import load_definitions
from stokesfil.studies.verification.common import stability_scale
from stokesfil.studies.verification.runner import full_only_reason, skip_reason
from stokesfil.studies.verification.space_convergence import scene_n_levels

SUITE_DIR = Path(__file__).resolve().parents[1] / "verification"
SMALL_SCENE = """
[scene]
N = 10

[[filament]]
Mb = 2.0
"""
SHORTER = [
    ("[convergence_N.quick]\nN = [10, 20, 40]\nT = 10.0\nt_from = 3.0",
     "[convergence_N.quick]\nN = [10, 20, 40]\nT = 1.5\nt_from = 0.5"),
    ("[length_vs_K.quick]\nK = [1250, 5000, 20000, 80000]\nruns = [{ Mb = 1.0, T = 8.0, "
     "t_from = 3.0 }]",
     "[length_vs_K.quick]\nK = [1250, 5000, 20000]\nruns = [{ Mb = 1.0, T = 1.5, "
     "t_from = 0.5 }]"),
]


@pytest.fixture(scope="module")
def short_suite(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("suite")
    text = (SUITE_DIR / "suite.toml").read_text()
    for old, new in SHORTER:
        assert old in text, old
        text = text.replace(old, new)
    (d / "suite.toml").write_text(text)
    shutil.copy(SUITE_DIR / "paper.toml", d / "paper.toml")
    scene = d / "small.toml"
    scene.write_text(SMALL_SCENE)
    return d, scene


def _verify(suite: Path, scene: Path, out: Path, *only: str, extra=()) -> tuple[int, dict]:
    code = cli_main(["verify", "--scene", str(scene), "--suite", str(suite), "--out", str(out),
                     "--junit", str(out / "junit.xml"), "--only", *only, *extra])
    return code, json.loads((out / "verification.json").read_text())


def test_applicable_checks_run_on_the_scene_and_the_others_are_not_applicable(short_suite,
                                                                             tmp_path):
    suite, scene = short_suite
    code, doc = _verify(suite, scene, tmp_path, "kernel_no_slip", "convergence_N",
                        "length_vs_K", "frequency_vs_paper")
    checks = {c["name"]: c for c in doc["checks"]}
    assert doc["scene"]["n_segments"] == 10
    assert doc["scene"]["filaments"][0]["base_moment"] == 2.0
    for name in ("kernel_no_slip", "frequency_vs_paper"):
        c = checks[name]
        assert c["status"] == "INFO" and c["data"]["not_applicable"]
        assert c["summary"].startswith("not applicable: ")
    n_check = checks["convergence_N"]
    assert n_check["status"] in ("PASS", "FINDING")
    assert n_check["data"]["scene"]["N"] == 10 and n_check["data"]["scene"]["M_b"] == [2.0]
    assert n_check["data"]["N levels"] == [5, 10, 20]
    assert [r["N"] for r in n_check["data"]["series"]["eps = ds"]] == [5, 10, 20]
    k_check = checks["length_vs_K"]
    assert k_check["data"]["scene"]["M_b"] == [2.0] and k_check["data"]["scene"]["N"] == 10
    assert k_check["data"]["verdicts"][0]["M_b"] == 2.0  # the scene's M_b, not the suite's 1
    assert [r["K"] for r in k_check["data"]["tables"]["M_b = 2"]] == [1250, 5000, 20000]
    # exit code: 1 only when a check failed (none is expected here; the verdicts say)
    assert code == (1 if any(c["status"] == "FAIL" for c in doc["checks"]) else 0)
    # JUnit: one case per check, the not-applicable ones skipped with their reason
    root = ET.parse(tmp_path / "junit.xml").getroot()
    assert root.get("tests") == "4" and root.get("skipped") == "2"
    skipped = {c.get("name"): c.find("skipped") for c in root.iter("testcase")}
    assert skipped["kernel_no_slip"] is not None and skipped["convergence_N"] is None
    assert "independent of any scene" in skipped["kernel_no_slip"].get("message")
    md = (tmp_path / "verification.md").read_text()
    assert "On the scene 1 filament, M_b = 2, N = 10" in md


def test_a_scene_flag_overrides_the_file(short_suite, tmp_path):
    suite, scene = short_suite
    code, doc = _verify(suite, scene, tmp_path, "kernel_reciprocity", extra=["--Mb", "3"])
    assert code == 0 and doc["scene"]["filaments"][0]["base_moment"] == 3.0
    assert doc["checks"][0]["status"] == "INFO"


def test_without_a_scene_nothing_is_skipped(short_suite, tmp_path):
    suite, _ = short_suite
    code = cli_main(["verify", "--suite", str(suite), "--out", str(tmp_path), "--only",
                     "kernel_no_slip"])
    doc = json.loads((tmp_path / "verification.json").read_text())
    assert code == 0 and doc["checks"][0]["status"] == "PASS" and "scene" not in doc


def test_bad_scene_input_is_a_one_line_error(capsys, tmp_path):
    code = cli_main(["verify", "--scene", str(tmp_path / "missing.toml"), "--out",
                     str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "scene file not found" in err and len(err.strip().splitlines()) == 1
    code = cli_main(["verify", "--scene", "single", "--N", "1", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "N must be an integer in [2, 2000], got 1" in err
    assert len(err.strip().splitlines()) == 1


def test_scene_levels_and_step_scaling():
    assert scene_n_levels(10, 3) == [5, 10, 20]
    assert scene_n_levels(20, 4) == [10, 20, 40, 80]
    assert scene_n_levels(7, 3) == [7, 14, 28]  # odd: from N itself, so the levels double
    assert stability_scale(single_scene(2.0)) == pytest.approx(1.0)
    # N = 10 is four times less stiff (limit 6.3e-5 against 1.54e-5): sweeps grow, the
    # converged settings of the agreement check do not
    assert stability_scale(single_scene(2.0, n_segments=10), shrink_only=False) == \
        pytest.approx(4.1, rel=0.02)
    assert stability_scale(single_scene(2.0, n_segments=10)) == 1.0
    assert stability_scale(single_scene(2.0, n_segments=40)) < 0.5


@pytest.mark.slow
def test_dt_study_and_agreement_on_a_scene(short_suite, tmp_path):
    """About a minute: the dt orders and the integrator agreement on N = 10."""
    suite, scene = short_suite
    code, doc = _verify(suite, scene, tmp_path, "convergence_dt", "integrator_agreement")
    checks = {c["name"]: c for c in doc["checks"]}
    dt_check = checks["convergence_dt"]
    assert dt_check["data"]["scene"]["N"] == 10
    # the scene's own windows: no switch in the first, two in the second
    assert dt_check["data"]["switch_free_window"]["switches"] == 0
    assert len(dt_check["data"]["across_window"]["switch_times"]) >= 2
    agree = checks["integrator_agreement"]
    assert agree["status"] == "PASS" and agree["data"]["scene"]["N"] == 10
    assert code == (1 if any(c["status"] == "FAIL" for c in doc["checks"]) else 0)


LEANING_SCENE = """
[scene]
N = 8

[[filament]]
Mb = 2.0
lean = 0.2
"""


def test_a_3d_scene_runs_what_applies_and_states_why_not_the_rest(short_suite, tmp_path):
    """A filament leaning out of the x-z plane runs the 3D problem (docs/model.md §10):
    length_vs_K runs on it (bdf on the 3D problem, the loop tests/test_filament3d.py
    compiles) with the 3D segment lengths; the checks that do not apply to a 3D scene say
    why (a `not_for_3d_scene` entry: :func:`skip_reason`) and those that apply to no scene
    say theirs."""
    suite, _ = short_suite
    scene = tmp_path / "leaning.toml"
    scene.write_text(LEANING_SCENE)
    code, doc = _verify(suite, scene, tmp_path / "out", "kernel_no_slip", "operator_3d",
                        "length_vs_K")
    checks = {c["name"]: c for c in doc["checks"]}
    assert checks["kernel_no_slip"]["status"] == "INFO"
    assert checks["operator_3d"]["status"] == "INFO"
    k_check = checks["length_vs_K"]
    assert k_check["status"] in ("PASS", "FAIL") and k_check["data"]["scene"]["dimensions"] == 3
    rows = k_check["data"]["tables"]["M_b = 2"]
    # the strain (median over time of the largest, 3D lengths) falls like 1/K in 3D too:
    # 4x per 4x in K within the check's |p - 1| <= 0.15 (measured 4.006x, 4.002x)
    strains = [r["median over time of max strain"] for r in rows]
    for coarse, fine in zip(strains, strains[1:], strict=False):
        assert 4.0 ** 0.85 <= coarse / fine <= 4.0 ** 1.15
    assert code == (1 if any(c["status"] == "FAIL" for c in doc["checks"]) else 0)


def test_a_check_can_be_not_applicable_to_3d_scenes_only():
    planar = single_scene(2.0)
    leaning = planar.with_filaments(lean=0.2)
    assert leaning.dim == 3 and planar.dim == 2
    definition = {"scene": "runs on it", "not_for_3d_scene": "no 3D reading"}
    assert skip_reason(definition, planar) is None
    assert skip_reason(definition, leaning) == "a 3D scene: no 3D reading"
    assert skip_reason({"scene": "runs on it"}, leaning) is None
    assert skip_reason({"not_for_scene": "its own filament"}, planar) == "its own filament"


@pytest.mark.slow
def test_mms_time_runs_on_a_3d_scene(short_suite, tmp_path):
    """mms_time on the leaning filament's scene (N = 8): the 3D manufactured wave, rk4 at
    order 4 within the check's tolerance (the loop mms_time_3d compiles)."""
    suite, _ = short_suite
    scene = tmp_path / "leaning.toml"
    scene.write_text(LEANING_SCENE)
    code, doc = _verify(suite, scene, tmp_path / "out", "mms_time")
    (check,) = doc["checks"]
    assert check["status"] == "PASS" and check["data"]["scene"]["dimensions"] == 3
    assert "(3D problem)" in check["details"]
    assert code == 0


def test_full_only_checks_are_left_out_of_a_plain_quick_run(short_suite, tmp_path):
    """mms_time_3d and convergence_N_sbt_3d compile a problem each (minutes): a plain
    --quick reports them as INFO with the reason; --only names them to run (the slow tests
    of tests/test_verification.py run their quick sizes)."""
    suite, _ = short_suite
    definitions = load_definitions(suite)
    for name in ("mms_time_3d", "convergence_N_sbt_3d"):
        why = full_only_reason(name, definitions[name])
        assert why.startswith(f"runs with --full or --quick --only {name} (")
    assert full_only_reason("mms_time", definitions["mms_time"]) is None


PAIR_ACROSS = """
[scene]
N = 8

[[filament]]
Mb = 2.0

[[filament]]
Mb = 2.0
y = 0.7
"""


@pytest.mark.slow
def test_a_pair_side_by_side_runs_the_3d_checks(short_suite, tmp_path):
    """A pair whose second base stands at y = 0.7 (a 3D scene, docs/model.md §10.1):
    mms_time on the 3D problem with both filaments' waves (six exact switches; rk4 at
    order 4: measured 3.98 / 4.07) and length_vs_K (3D lengths: order 1.00)."""
    suite, _ = short_suite
    scene = tmp_path / "pair.toml"
    scene.write_text(PAIR_ACROSS)
    code, doc = _verify(suite, scene, tmp_path / "out", "mms_time", "length_vs_K")
    checks = {c["name"]: c for c in doc["checks"]}
    mms = checks["mms_time"]
    assert mms["status"] == "PASS" and mms["data"]["scene"]["dimensions"] == 3
    assert len(mms["data"]["exact_switch_times"]) == 6
    located = next(r for r in mms["data"]["rows"] if r["graded as"] == "located")
    assert abs(located["state order"] - 4) <= 0.6 and abs(located["event order"] - 4) <= 0.6
    assert checks["length_vs_K"]["status"] == "PASS"
    assert code == 0
