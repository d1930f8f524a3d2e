"""The verification suite (``stokesfil verify``): registry, cheap checks, runner, reports.

One test runs the whole ``--quick`` suite through the CLI (124 s on one core of the 2-core
AMD EPYC after compilation, a third of the default run's test time), because CI must run
``stokesfil verify --quick``; the others reuse its output
or run single cheap checks through the registry.
"""

from __future__ import annotations

import inspect
import json
import math
import shutil
from dataclasses import replace
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

from stokesfil.cli import main as cli_main
from stokesfil.cli import make_parser
from stokesfil.errors import ParameterError
from stokesfil.jsonio import jsonable
from stokesfil.kernels import regularized_blakelet
from stokesfil.model.manufactured import AngleWave3D, ManufacturedScene
from stokesfil.model.scene import single_scene
from stokesfil.studies.engine import (
    Provenance,
    StudyContext,
    StudyResult,
    exit_code,
    markdown_table,
)
from stokesfil.studies.verification import (
    SUITE,
    check_names,
    load_definitions,
    run_check,
    runner,
    select,
)
from stokesfil.studies.verification import suite as suite_module
from stokesfil.studies.verification.blake import self_check, singular_blake
from stokesfil.studies.verification.suite import find_suite_dir

REQUIRED = [
    "kernel_no_slip", "kernel_reciprocity", "kernel_divergence", "kernel_blake_limit",
    "mobility_positive_definite", "operator_3d", "convergence_dt", "mms_time", "mms_time_3d",
    "mms_space_rft",
    "mms_space_sbt", "convergence_N",
    "convergence_N_convergent", "convergence_N_rft", "convergence_N_sbt", "convergence_N_sbt_3d",
    "length_vs_K",
    "frequency_vs_paper", "limit_cycle_independent_of_ic", "asymmetric_switch",
    "integrator_agreement",
]


def test_registry_holds_exactly_the_required_checks():
    assert check_names() == REQUIRED


def test_unknown_only_name_is_a_one_line_parameter_error():
    with pytest.raises(ParameterError) as info:
        select(["kernel_no_slip", "no_such_check"])
    message = str(info.value)
    assert "\n" not in message
    assert "no_such_check" in message
    assert all(name in message for name in REQUIRED)


def test_cli_reports_a_bad_only_name_with_exit_code_2(capsys, tmp_path):
    code = cli_main(["verify", "--only", "bogus", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "bogus" in err and "kernel_no_slip" in err


@pytest.mark.parametrize("name", ["kernel_no_slip", "kernel_reciprocity", "operator_3d"])
def test_roundoff_kernel_checks_pass(name, tmp_path):
    result = run_check(name, "quick", tmp_path)
    assert result.passed, result.details
    assert result.measured <= 1e-12  # round-off, relative to the free-space kernel


def test_blake_limit_check_measures_second_order(tmp_path):
    result = run_check("kernel_blake_limit", "quick", tmp_path)
    assert result.passed, result.details
    assert abs(result.measured - 2.0) <= 0.1
    assert (tmp_path / "kernel_blake_limit.png").stat().st_size > 0


def test_singular_blake_is_no_slip_reciprocal_and_the_eps_limit():
    residuals = self_check(np.random.default_rng(0), samples=200)
    assert residuals["wall_residual"] < 1e-13
    assert residuals["reciprocity_residual"] < 1e-13
    x, y = np.array([0.3, 0.1, 0.4]), np.array([0.0, 0.0, 0.25])
    blake = singular_blake(x, y)
    err = [np.abs(regularized_blakelet(x, y, e) - blake).max() for e in (0.02, 0.01)]
    assert err[1] < 1e-3 * np.abs(blake).max()
    assert 3.6 < err[0] / err[1] < 4.4  # O(eps^2)


def test_report_helpers_escape_pipes_and_drop_non_finite():
    table = markdown_table([{"|p - 2|": 1.5, "x": float("nan")}])
    assert "\\|p - 2\\|" in table and "nan" in table
    assert jsonable({"a": np.float64(math.inf), "b": np.arange(2)}) == {"a": None, "b": [0, 1]}


@pytest.fixture
def fake_checks(monkeypatch):
    """Two throwaway checks: one that fails its criterion, one that crashes."""

    def failing(ctx):
        return StudyResult("always_fails", "FAIL", 2.0, "<= 1", "fails by construction")

    def crashing(ctx):
        raise RuntimeError("boom")

    SUITE.studies()  # the real checks first, so the fakes come after them
    monkeypatch.setitem(SUITE.entries, "always_fails", failing)
    monkeypatch.setitem(SUITE.entries, "always_crashes", crashing)
    # throwaway checks have no table in verification/suite.toml
    monkeypatch.setattr(runner, "load_definitions",
                        lambda suite_dir=None: {"always_fails": {}, "always_crashes": {}})
    assert "always_fails" in SUITE.studies()


def test_a_failing_or_crashing_check_gives_exit_code_1(fake_checks, tmp_path, capsys):
    code = cli_main(["verify", "--only", "always_fails", "always_crashes", "--out",
                     str(tmp_path)])
    assert code == 1
    report = json.loads((tmp_path / "verification.json").read_text())
    by_name = {c["name"]: c for c in report["checks"]}
    assert not by_name["always_fails"]["passed"]
    assert not by_name["always_crashes"]["passed"]
    assert "RuntimeError: boom" in by_name["always_crashes"]["details"]
    assert "FAILED: always_fails, always_crashes" in capsys.readouterr().out


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("verify-quick")
    return cli_main(["verify", "--quick", "--out", str(out)]), out


def test_quick_suite_passes_and_writes_reports(quick_report):
    code, out = quick_report
    report = json.loads((out / "verification.json").read_text())
    failing = [c["name"] for c in report["checks"] if not c["passed"]]
    assert code == 0, f"failing checks: {failing}"
    assert report["mode"] == "quick" and report["provenance"]["wall_seconds"] > 0
    assert [c["name"] for c in report["checks"]] == REQUIRED
    for check in report["checks"]:
        assert set(check) >= {"name", "status", "passed", "measured", "criterion", "details"}
        for fig in check["figures"]:
            assert (out / "figures" / fig).stat().st_size > 1000
    markdown = (out / "verification.md").read_text()
    assert "](figures/convergence_dt.png)" in markdown
    assert "/tmp" not in markdown and "/work" not in markdown  # relative links only


def test_quick_suite_numbers(quick_report):
    """The measured values the checks grade, restated with their tolerances."""
    _, out = quick_report
    checks = {c["name"]: c for c in json.loads((out / "verification.json").read_text())["checks"]}
    rows = checks["convergence_dt"]["data"]["rows"]
    located = {(r["method"], r["window"]): r["observed order"] for r in rows
               if r["events"] != "step-end"}
    assert abs(located[("euler", "switch-free")] - 1) <= 0.15
    assert abs(located[("ros2", "switch-free")] - 2) <= 0.3  # fixed steps: a true order
    assert located[("ros2", "across switches")] >= 2 - 0.3  # adaptive: no loss of order
    step_end = {r["method"]: r["observed order"] for r in rows if r["events"] == "step-end"}
    assert abs(step_end["rk4"] - 1) <= 0.4  # located 4 drops to 1 with step-end switching
    # against the exact (manufactured) solution: RK4's state and switch times at order 4,
    # step-end switches at most one step after the located ones
    mms = {(r["method"], r["graded as"]): r for r in checks["mms_time"]["data"]["rows"]}
    assert abs(mms[("rk4", "located")]["state order"] - 4) <= 0.6
    assert abs(mms[("rk4", "located")]["event order"] - 4) <= 0.6
    assert all(0 < run["delay over step"] <= 1 for run in mms[("rk4", "step-end")]["runs"])
    # in space, against a centreline exact for the continuum rft / sbt equations: order 2
    for name in ("mms_space_rft", "mms_space_sbt"):
        orders = checks[name]["data"]["orders"]
        assert abs(orders["max"] - 2) <= 0.2 and abs(orders["rms"] - 2) <= 0.2, name
    freq = checks["frequency_vs_paper"]["data"]
    omegas = [r["omega (cycles/T)"] for r in freq["sweep"]]
    assert all(b > a for a, b in zip(omegas, omegas[1:], strict=False))
    assert freq["best_reading"] == "radians"
    assert checks["integrator_agreement"]["measured"] <= 1e-3
    # convergence_N grades validity; a series that does not converge makes it a FINDING
    conv = checks["convergence_N"]
    converging = [s[q]["converging"] for s in conv["data"]["analysis"].values()
                  for q in ("omega", "shape")]
    assert conv["status"] == ("PASS" if all(converging) else "FINDING")
    assert ("does NOT converge" in conv["details"]) == (not all(converging))


# --- the suite definition in verification/ -------------------------------------------------


def test_suite_file_defines_exactly_the_registered_checks():
    definitions = load_definitions()
    assert list(definitions) == REQUIRED
    for name, entry in definitions.items():
        assert {"model", "criterion", "quick", "full"} <= set(entry), name
        assert entry["model"].startswith("§"), name
    statement = definitions["frequency_vs_paper"]["paper"]["sperm_number_range"]
    assert statement["values"]["Sp"] == [1.6, 4.3] and "Guo et al. 2018" in statement["source"]


def test_every_number_of_the_suite_file_is_read_by_its_check():
    """A key of suite.toml that no code reads would be a tolerance that does nothing."""
    studies = SUITE.studies()
    for name, entry in load_definitions().items():
        source = Path(inspect.getsourcefile(studies[name])).read_text()
        for table in ("quick", "full", "sizes", "criteria"):
            for key in entry.get(table, {}):
                assert f'"{key}"' in source, f"{name}.{table}.{key} is read by no code"


def test_a_tolerance_edit_in_suite_toml_is_what_the_check_uses(tmp_path, capsys):
    suite = tmp_path / "suite"
    shutil.copytree(find_suite_dir(), suite)
    text = (suite / "suite.toml").read_text()
    edited = text.replace("[kernel_no_slip.criteria]\nroundoff = 1e-12",
                          "[kernel_no_slip.criteria]\nroundoff = 1e-30")
    assert edited != text
    (suite / "suite.toml").write_text(edited)
    out = tmp_path / "out"
    junit = tmp_path / "junit.xml"
    code = cli_main(["verify", "--only", "kernel_no_slip", "kernel_reciprocity", "--suite",
                     str(suite), "--out", str(out), "--junit", str(junit)])
    checks = json.loads((out / "verification.json").read_text())["checks"]
    check = next(c for c in checks if c["name"] == "kernel_no_slip")
    assert code == 1 and check["status"] == "FAIL"
    assert check["criterion"] == "<= 1e-30" and 1e-30 < check["measured"] <= 1e-12
    assert "--suite" in json.loads((out / "verification.json").read_text())[
        "provenance"]["command"]
    # the made-to-fail check is the one failing case of the JUnit file a CI system reads
    root = ElementTree.parse(junit).getroot()
    assert root.get("tests") == "2" and root.get("failures") == "1"
    failing = [c.get("name") for c in root.iter("testcase") if c.find("failure") is not None]
    assert failing == ["kernel_no_slip"]
    assert "<= 1e-30" in root.find("testcase/failure").get("message")


def test_the_manufactured_solution_check_fails_on_first_order_event_handling(tmp_path):
    """The broken variant: runs whose switches are flipped at the step end (first-order
    event handling, a bias self-convergence cannot see when every method shares it) graded
    as located ones. The switch times are then wrong at order 1 and mms_time must FAIL."""
    suite = tmp_path / "suite"
    shutil.copytree(find_suite_dir(), suite)
    text = (suite / "suite.toml").read_text()
    # the first is mms_time's (mms_time_3d has its own)
    edited = text.replace('located_policy = "located"', 'located_policy = "step-end"', 1)
    assert edited.count("step-end") == text.count("step-end") + 1 and 'methods = ["rk4"]' in edited
    (suite / "suite.toml").write_text(edited)
    result = run_check("mms_time", "quick", tmp_path / "figures", suite_dir=suite)
    row = next(r for r in result.data["rows"] if r["graded as"] == "located")
    assert result.status == "FAIL" and not row["passed"]
    assert row["event order"] < 2.0 and "FAILING: rk4 located" in result.details


def test_an_installation_without_its_suite_says_where_it_looked(monkeypatch, tmp_path,
                                                               capsys):
    """The suite ships in the package (stokesfil.verification_suite; the wheel test of
    test_fresh_machine.py runs it from an installed wheel); an installation that lost it, or
    a --suite directory without suite.toml, is one line naming where it looked."""
    monkeypatch.setattr(suite_module, "checkout_root", lambda: None)  # as from a wheel
    monkeypatch.setattr(suite_module, "SUITE_PACKAGE", "stokesfil.no_such_suite")
    code = cli_main(["verify", "--only", "kernel_no_slip", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "stokesfil.no_such_suite" in err and "reinstall" in err and "--suite" in err
    monkeypatch.setattr(suite_module, "SUITE_PACKAGE", "stokesfil.scenes")  # no suite.toml
    code = cli_main(["verify", "--only", "kernel_no_slip", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "no suite.toml in" in err and "scenes" in err
    code = cli_main(["verify", "--suite", str(tmp_path / "nowhere"), "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "nowhere" in err


def test_a_suite_missing_a_check_is_rejected(tmp_path):
    (tmp_path / "suite.toml").write_text('[kernel_no_slip]\nmodel = "§4"\n')
    with pytest.raises(ParameterError, match="no definition for check"):
        load_definitions(tmp_path)


# --- command-line behaviour ---------------------------------------------------------------


def test_only_help_lists_the_check_names(capsys):
    with pytest.raises(SystemExit):
        cli_main(["verify", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(name in text.replace(", ", " ").split() or name in text for name in REQUIRED)


@pytest.mark.parametrize("command", ["verify", "stability"])
def test_reports_go_outside_the_tracked_tree_by_default(command):
    parser = make_parser()
    args = parser.parse_args([command])
    assert args.out == "stokesfil-reports"


@pytest.mark.parametrize("command", [["verify", "--only", "kernel_no_slip"],
                                     ["stability", "--quick", "--methods", "euler"]])
def test_an_unwritable_out_is_one_line_before_running(command, tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    code = cli_main([*command, "--out", str(blocker / "reports")])
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "--out" in err and "not a writable directory" in err
    assert "[ 1/" not in captured.out  # nothing ran


def test_a_finding_is_reported_distinctly_and_does_not_fail(monkeypatch, tmp_path, capsys):
    def finding(ctx):
        return StudyResult("a_finding", "FINDING", 1.0, "stated, not graded",
                           "disagrees with an expectation")

    SUITE.studies()
    monkeypatch.setitem(SUITE.entries, "a_finding", finding)
    monkeypatch.setattr(runner, "load_definitions", lambda suite_dir=None: {"a_finding": {}})
    code = cli_main(["verify", "--only", "a_finding", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert "FINDING" in out and "findings (reported, not failed): a_finding" in out
    (check,) = json.loads((tmp_path / "verification.json").read_text())["checks"]
    assert check["status"] == "FINDING" and check["passed"]
    markdown = (tmp_path / "verification.md").read_text()
    assert "| *FINDING* |" in markdown and "1 finding" in markdown


def test_status_values_are_checked():
    with pytest.raises(ValueError, match="status"):
        StudyResult("x", "OK")
    assert exit_code([StudyResult("a", "PASS"), StudyResult("b", "FINDING"),
                      StudyResult("c", "INFO")]) == 0
    assert exit_code([StudyResult("a", "PASS"), StudyResult("b", "FAIL")]) == 1


# --- the study engine ----------------------------------------------------------------------


def test_study_context_reads_mode_sizes_then_common_sizes_then_criteria(tmp_path):
    ctx = StudyContext("full", tmp_path, {"quick": {"n": 1}, "full": {"n": 2},
                                          "sizes": {"n": 0, "eps": 0.05},
                                          "criteria": {"tol": 1e-3}}, name="demo")
    assert (ctx.size("n"), ctx.size("eps"), ctx.criterion("tol")) == (2, 0.05, 1e-3)
    with pytest.raises(ParameterError, match="demo: no full.samples or sizes.samples"):
        ctx.size("samples")
    with pytest.raises(ParameterError, match="demo: no criteria.order"):
        ctx.criterion("order")


def test_provenance_records_machine_load_versions_commit_and_time():
    record = Provenance.start("stokesfil verify --quick", note=1).finish()
    facts = record.as_dict()
    assert facts["command"] == "stokesfil verify --quick" and facts["notes"] == {"note": 1}
    assert facts["cpu"] and facts["cores"] >= 1 and facts["wall_seconds"] >= 0
    # the compile target and its vector features (why one source runs at different speeds)
    assert facts["cpu_target"].split(":")[0] and "avx512f" in facts["cpu_target"]
    for load in (facts["load_start"], facts["load_end"]):
        assert load is None or len(load) == 3
    assert {"python", "numpy", "scipy", "numba"} <= set(facts["versions"])
    assert facts["commit"] is None or len(facts["commit"]) == 40
    assert facts["dirty"] in (None, True, False)
    line = record.markdown()
    assert "\n" not in line and "`stokesfil verify --quick`" in line and "load average" in line
    assert f"(compiled for {facts['cpu_target']})" in line


# --- the 3D problem (docs/model.md §10): manufactured wave, sbt in N ------------------------


def test_the_3d_manufactured_wave_is_inextensible_out_of_plane_and_its_rate_is_exact():
    """AngleWave3D (stokesfil/model/manufactured.py): every segment exactly ds, the nodes
    off the x-z plane, dy*/dt equal to central differences of y* (step 1e-6: error
    O(1e-12 |y'''|), well under 1e-6 relative); with no lean and no swing its x, z are the
    planar AngleWave's to round-off."""
    scene = single_scene(1.0, n_segments=6, dimensions=3).with_filaments(lean=0.2)
    mms = ManufacturedScene(scene, period=0.25)
    assert isinstance(mms.solution(), AngleWave3D)
    t, h = 0.07, 1e-6
    y, dy = mms.exact_state(t)
    nodes = np.vstack([[0.0, 0.0, 0.0], y.reshape(-1, 3)])
    lengths = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
    assert np.abs(lengths * 6 - 1).max() <= 1e-14
    assert np.abs(nodes[:, 1]).max() > 0.1  # out of the plane
    central = (mms.exact_state(t + h)[0] - mms.exact_state(t - h)[0]) / (2 * h)
    assert np.abs(central - dy).max() <= 1e-6 * np.abs(dy).max()
    flat = ManufacturedScene(replace(single_scene(1.0, n_segments=6), dimensions=3),
                             period=0.25, lean_swing=0.0)
    planar = ManufacturedScene(single_scene(1.0, n_segments=6), period=0.25)
    y3, dy3 = flat.exact_state(t)
    y2, dy2 = planar.exact_state(t)
    assert np.all(y3.reshape(-1, 3)[:, 1] == 0.0)
    assert np.abs(y3.reshape(-1, 3)[:, [0, 2]].ravel() - y2).max() <= 1e-15
    assert np.abs(dy3.reshape(-1, 3)[:, [0, 2]].ravel() - dy2).max() <= 1e-12 * np.abs(dy2).max()


@pytest.mark.slow
def test_mms_time_on_the_3d_problem_rk4_at_order_four(tmp_path):
    """mms_time_3d --quick (about 75 s with its compile): RK4 on the leaning filament's 3D
    manufactured wave, state and switch times at order 4 (measured 4.02 / 4.21), step-end
    switches at most one step late."""
    result = run_check("mms_time_3d", "quick", tmp_path)
    assert result.status == "PASS", result.details
    rows = {r["graded as"]: r for r in result.data["rows"] if r["method"] == "rk4"}
    assert abs(rows["located"]["state order"] - 4) <= 0.6
    assert abs(rows["located"]["event order"] - 4) <= 0.6
    assert all(0 < run["delay over step"] <= 1 for run in rows["step-end"]["runs"])


@pytest.mark.slow
def test_sbt_on_the_3d_problem_converges_in_n_from_a_leaning_start(tmp_path):
    """convergence_N_sbt_3d --quick (about 2 min with the compile of bdf on the 3D sbt
    problem, about 30 s once compiled): from a start 0.3 rad out of the x-z plane, omega,
    the shape at phase 0 and the nodes at T = 0.5 converge at second order in N = 20, 40,
    80 (measured 1.98, 2.01, 1.98), the filament well out of the plane. Before the motor
    was projected normal to the base tangent (3 t_0 - t_1) / 2 rather than t_0 (docs/
    model.md §10) the same series gave omega 0.03, the shape 0.87 and the state 1.46."""
    result = run_check("convergence_N_sbt_3d", "quick", tmp_path)
    assert result.status == "PASS", result.details
    for series in ("omega", "shape", "state_at_T"):
        orders = result.data[series]["orders"]
        assert orders and all(abs(p - 2.0) < 0.3 for p in orders), (series, orders)
    assert all(r["max |y| at phase 0 (l)"] > 0.3 for r in result.data["rows"])
    assert result.data["omega_gci"]["status"] == "converging"
