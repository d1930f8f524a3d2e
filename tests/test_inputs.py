"""Inputs, by principle: every public API entry point refuses arguments of the wrong type in
one line (the ParameterError the CLI gives); every flag either changes what runs or is
refused; each limit is the same by flag, scene file and API; nothing unmeasured is reported
as measured; bad input to a study is refused before any work."""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import math
import re
import typing
from pathlib import Path

import numpy as np
import pytest
from clihelpers import one_error_line, run_cli

import stokesfil as sf
from stokesfil import observables
from stokesfil.cli import add_scene_arguments, build_scene, make_parser
from stokesfil.errors import ParameterError
from stokesfil.measured import NOT_MEASURED, format_measured, format_measured_values, is_measured
from stokesfil.model.parameters import MAX_FILAMENTS, SEGMENTS
from stokesfil.model.scene import Filament, Scene, load_scene_file
from stokesfil.studies.convergence import CONVERGED_MAX_GCI, grid_convergence

PACKAGE = Path(sf.__file__).resolve().parent


def one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text and text, text
    return text


# ---------------------------------------------------------------------------------------
# B. The Python API checks types as the CLI does
# ---------------------------------------------------------------------------------------

def _wrong_value(annotation) -> object:
    """A value of the wrong type for an annotation: what a user might type by mistake."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    base = args[0] if args and typing.get_origin(annotation) is not tuple else annotation
    if typing.get_origin(base) is tuple:
        return 7  # not a sequence
    return {bool: "no", int: "20", float: "0.5", str: 3}.get(base, "not-an-object")


def _fields(cls) -> list[tuple[str, object]]:
    hints = typing.get_type_hints(cls)
    return [(f.name, hints[f.name]) for f in dataclasses.fields(cls)]


@pytest.mark.parametrize("cls", [Scene, Filament])
def test_every_field_of_scene_and_filament_refuses_a_wrong_type(cls):
    """Every field, not only the examples: Scene(n_segments="20"), Scene(wall="no") and
    Filament(base_moment="1") are refused when made, in one line naming the field."""
    for name, annotation in _fields(cls):
        with pytest.raises(ParameterError) as info:
            cls(**{name: _wrong_value(annotation)})
        assert "must be" in one_line(info), (name, info.value)


def test_the_examples_of_the_issue_are_refused_with_the_cli_names():
    with pytest.raises(ParameterError, match=r"^scene N must be an integer, got '20'$"):
        sf.Scene(filaments=[sf.Filament()], n_segments="20")
    with pytest.raises(ParameterError, match=r"^scene wall must be True or False, got 'no'$"):
        sf.Scene(filaments=[sf.Filament()], wall="no")
    with pytest.raises(ParameterError, match=r"^scene must be a Scene"):
        sf.integrate(None, "bdf", 1.0)


def test_right_types_pass_and_lists_are_kept_as_tuples():
    scene = sf.Scene(filaments=[sf.Filament(base_moment=np.float64(2.0))], n_segments=np.int64(8),
                     wall=np.bool_(True))
    assert isinstance(scene.filaments, tuple) and scene.validate().n_segments == 8
    assert sf.Filament(segment_angles=[0.0] * 8).segment_angles == (0.0,) * 8


SCENE = sf.single_scene(1.0, n_segments=6, stiffness=100.0)

#: every public entry point of stokesfil/__init__.py with wrong arguments: each refused in
#: one line (observables are covered function by function below)
API_CALLS = {
    "Scene": [lambda: sf.Scene(filaments=None), lambda: sf.Scene(eps="0.1")],
    "Filament": [lambda: sf.Filament(alpha=1.0), lambda: sf.Filament(phase="0.3")],
    "single_scene": [lambda: sf.single_scene("1"), lambda: sf.single_scene(1.0, wall=1)],
    "pair_scene": [lambda: sf.pair_scene("0.7"), lambda: sf.pair_scene(0.7, 5.0),
                   lambda: sf.pair_scene(0.7, 0.49, None)],
    "row_scene": [lambda: sf.row_scene("3"), lambda: sf.row_scene(3, None),
                  lambda: sf.row_scene(MAX_FILAMENTS + 1)],
    "integrate": [lambda: sf.integrate(None, "bdf", 1.0), lambda: sf.integrate(SCENE, 3, 1.0),
                  lambda: sf.integrate(SCENE, "bdf", "1"),
                  lambda: sf.integrate(SCENE, "nope", 1.0),
                  lambda: sf.integrate(SCENE, "bdf", 1.0, rtol="1e-6"),
                  lambda: sf.integrate(SCENE, "bdf", 1.0, sample_dt=None),
                  lambda: sf.integrate(SCENE, "bdf", 1.0, progress="yes"),
                  lambda: sf.integrate(SCENE, "bdf", 1.0, adaptive="no"),
                  lambda: sf.integrate(SCENE, "bdf", 1.0, max_steps=2.5),
                  lambda: sf.integrate(SCENE, "bdf", 1.0, stop_after_events="2"),
                  lambda: sf.integrate(SCENE, "bdf", 1.0, on_start=3),
                  lambda: sf.integrate(SCENE, "bdf", 1.0, events=None)],
    "RunResult": [],  # made by integrate only
    "ode": [lambda: sf.ode(None), lambda: sf.ode(SCENE, y0="x"),
            lambda: sf.ode(SCENE, alpha0=[2.0]), lambda: sf.ode(SCENE, strain_bound=-1.0)],
    "OdeProblem": [lambda: sf.OdeProblem(3), lambda: sf.OdeProblem(SCENE, alpha0=[0.5])],
    # and test_every_observable_of_a_run_checks_its_arguments, function by function
    "observables": [lambda: observables.sperm_number("1", 0.05),
                    lambda: observables.sperm_number(1.0, None),
                    lambda: observables.perpendicular_drag(-0.1)],
}


def test_every_public_name_has_wrong_argument_cases():
    """A public name added to stokesfil/__init__.py without its cases here fails."""
    assert set(API_CALLS) == set(sf._PUBLIC)


@pytest.mark.parametrize("call", [c for cases in API_CALLS.values() for c in cases],
                         ids=[f"{name}-{i}" for name, cases in API_CALLS.items()
                              for i in range(len(cases))])
def test_public_api_refuses_wrong_arguments_in_one_line(call):
    with pytest.raises(ParameterError) as info:
        call()
    one_line(info)


def _result_observables() -> list[str]:
    """The public observables of a run: functions of stokesfil.observables whose first
    parameter is ``result``."""
    names = []
    for name, fn in vars(observables).items():
        if name.startswith("_") or not inspect.isfunction(fn):
            continue
        params = list(inspect.signature(fn).parameters)
        if params and params[0] == "result":
            names.append(name)
    return sorted(names)


@pytest.fixture(scope="module")
def pair_result():
    return sf.integrate(sf.pair_scene(0.7, 0.49, 1.0, n_segments=6, stiffness=100.0),
                        "ros2", 0.2, dt=1e-3)


def _arguments(fn, result, **override):
    """Valid arguments of an observable (result, filament 0, a window start)."""
    values = {"result": result, "filament": 0, "first": 0, "second": 1, "t_from": 0.0}
    params = inspect.signature(fn).parameters
    args = {k: v for k, v in values.items() if k in params}
    return {**args, **{k: v for k, v in override.items() if k in params}}


@pytest.mark.parametrize("name", _result_observables())
def test_every_observable_of_a_run_checks_its_arguments(name, pair_result):
    """Every one of them, by signature: a non-result, a filament out of range, a time that
    is a string are refused in one line; the valid call works."""
    fn = getattr(observables, name)
    assert len(_result_observables()) >= 15
    with pytest.raises(ParameterError) as info:
        fn(**_arguments(fn, None))
    assert "result must be a RunResult" in one_line(info)
    params = inspect.signature(fn).parameters
    for key, bad in (("filament", 2), ("second", 5), ("t_from", "1")):
        if key in params:
            with pytest.raises(ParameterError) as info:
                fn(**_arguments(fn, pair_result, **{key: bad}))
            one_line(info)
    fn(**_arguments(fn, pair_result))


# ---------------------------------------------------------------------------------------
# H. One limit, whatever sets it: flag, scene file, API
# ---------------------------------------------------------------------------------------

def _scene_file(tmp_path: Path, n_filaments: int, n_segments: int = 20) -> Path:
    path = tmp_path / "limit.toml"
    body = "".join(f"[[filament]]\nx = {0.5 * k:g}\n" for k in range(n_filaments))
    path.write_text(f"[scene]\nN = {n_segments}\ncoupled = false\n{body}")
    return path


@pytest.mark.parametrize("limit, flag, file_kwargs, api, message", [
    ("filaments", ["--filaments", str(MAX_FILAMENTS + 1)],
     {"n_filaments": MAX_FILAMENTS + 1},
     lambda: sf.Scene(filaments=[sf.Filament(base_x=0.5 * k)
                                 for k in range(MAX_FILAMENTS + 1)]).validate(),
     rf"filaments must be an integer in \[1, {MAX_FILAMENTS}\], got {MAX_FILAMENTS + 1}"),
    ("N", ["--N", str(int(SEGMENTS.high) + 1)],
     {"n_filaments": 1, "n_segments": int(SEGMENTS.high) + 1},
     lambda: sf.Scene(n_segments=int(SEGMENTS.high) + 1).validate(),
     rf"N must be an integer in \[2, {int(SEGMENTS.high)}\], got {int(SEGMENTS.high) + 1}"),
])
def test_a_limit_is_the_same_by_flag_scene_file_and_api(limit, flag, file_kwargs, api,
                                                        message, tmp_path, capsys):
    """Scene files ran 65 or 120 filaments where --filaments stopped at 64: one check
    (Scene.validate, the bound in model/parameters.py) for every way a scene is made."""
    assert run_cli(["run", *flag, "--out", str(tmp_path / "r")]) == 2
    assert re.search(message, one_error_line(capsys))
    with pytest.raises(ParameterError, match=message):
        load_scene_file(_scene_file(tmp_path, **file_kwargs))
    with pytest.raises(ParameterError, match=message):
        api()
    from stokesfil.sweep import Grid

    kind, param = ("filament-row", "filaments") if limit == "filaments" else ("filament", "N")
    with pytest.raises(ParameterError, match=rf"--{param} must be in \[\d+, "
                                             rf"{int(flag[1]) - 1}\], got {flag[1]}"):
        Grid(kind, {param: (int(flag[1]),)}).points()  # the sweep's grid check: same bound
    at_limit = {"n_filaments": MAX_FILAMENTS} if limit == "filaments" else {
        "n_filaments": 1, "n_segments": int(SEGMENTS.high)}
    load_scene_file(_scene_file(tmp_path, **at_limit))  # the limit itself is allowed
    assert not (tmp_path / "r").exists()


# ---------------------------------------------------------------------------------------
# D. No flag is silently ignored
# ---------------------------------------------------------------------------------------

def _leaf_parsers(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
    for action in subs:
        for name, sub in action.choices.items():
            yield from _leaf_parsers(sub, (*path, name))


def _package_source() -> str:
    return "\n".join(p.read_text(encoding="utf-8") for p in PACKAGE.rglob("*.py"))


def test_every_flag_of_every_subcommand_is_read():
    """Static half of the principle: each flag's value is read somewhere (args.DEST,
    getattr(args, "DEST"), or by its name, as the sweep kinds' generic kp_NAME flags and
    option dictionaries do); a flag defined and never read would be ignored."""
    source = _package_source()
    unread = []
    count = 0
    for path, parser in _leaf_parsers(make_parser(None)):
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction | argparse._VersionAction):
                continue
            count += 1
            dest = action.dest.removeprefix("kp_")  # sweep kinds: Param names
            patterns = (rf"args\.{dest}\b", rf"getattr\(args, \"{dest}\"", rf"\"{dest}\"")
            if not any(re.search(p, source) for p in patterns):
                unread.append(f"{' '.join(path)} {action.option_strings}")
    assert count > 150 and not unread, unread


def _scene_flag_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(add_help=False)
    add_scene_arguments(parser)
    return parser


#: each scene flag (argparse dest) with a valid value other than the default, and the flags
#: it needs beside it
SCENE_FLAG_CASES = {
    "filaments": (["--filaments", "2"], []),
    "preset": (["--preset", "convergent"], []),
    "Mb": (["--Mb", "2"], []),
    "d": (["--d", "0.9"], ["--filaments", "2"]),
    "dphi0": (["--dphi0", "0.3"], ["--filaments", "2"]),
    "N": (["--N", "12"], []),
    "K": (["--K", "1000"], []),
    "eps": (["--eps", "0.06"], []),
    "theta": (["--theta", "0.4"], []),
    "theta_left": (["--theta-left", "-0.3"], []),
    "theta_right": (["--theta-right", "0.3"], []),
    "no_wall": (["--no-wall"], []),
    "no_coupling": (["--no-coupling"], ["--filaments", "2"]),
    "hydrodynamics": (["--hydrodynamics", "sbt"], []),
    "radius": (["--a", "0.03"], ["--hydrodynamics", "sbt"]),
    "threads": (["--threads", "2"], ["--filaments", "2"]),
    "psi": (["--psi", "1.0"], ["--filaments", "2"]),
    "row_axis": (["--row-axis", "y"], ["--filaments", "3"]),
    "carpet": (["--carpet", "2x3"], []),
    "lattice": (["--lattice", "hex"], ["--carpet", "2x2"]),
}


def _scene_of(argv: list[str]):
    return build_scene(_scene_flag_parser().parse_args(argv))


def test_every_scene_flag_changes_the_scene_or_is_refused():
    """Dynamic half, for the flags run, verify and the studies share: given with what it
    needs, each flag changes the scene; given alone, it changes the scene or is refused in
    one line (--a under stokeslets, --threads for one filament, --no-coupling for one
    filament, --d without a pair), never accepted and ignored."""
    dests = [a.dest for a in _scene_flag_parser()._actions if a.dest != "scene"]
    assert set(SCENE_FLAG_CASES) == set(dests)
    default = _scene_of([])
    for dest, (flag, needs) in SCENE_FLAG_CASES.items():
        assert _scene_of(needs + flag) != _scene_of(needs), dest
        try:
            alone = _scene_of(flag)
        except ParameterError as exc:
            assert "\n" not in str(exc)
        else:
            assert alone != default, dest


def test_verify_uses_every_scene_flag(tmp_path, capsys):
    """verify took a scene only from the flags of a hand-written list: --hydrodynamics (and
    --a, --threads) were ignored without --scene, and a bad value passed."""
    from stokesfil.studies.verification.runner import scene_flags, user_scene_of

    assert set(scene_flags()) == set(SCENE_FLAG_CASES)
    parser = make_parser(["verify"])
    for dest, (flag, needs) in SCENE_FLAG_CASES.items():
        args = parser.parse_args(["verify", *needs, *flag])
        assert user_scene_of(args) is not None, dest
    assert run_cli(["verify", "--only", "kernel_no_slip", "--hydrodynamics", "bogus",
                    "--out", str(tmp_path / "v")]) == 2
    assert "hydrodynamics must be one of" in one_error_line(capsys)
    assert not (tmp_path / "v").exists()


@pytest.mark.parametrize("argv, message", [
    (["study", "converge", "--param", "N", "--values", "10,20,40", "--ratio", "3"],
     "--ratio sets the levels of --levels"),
    (["fidelity", "--report-only", "--quick"], "--quick would change nothing"),
    (["fidelity", "--report-only", "--presets", "literal"], "--presets would change nothing"),
    (["bench", "work-precision", "--combine", "x", "--methods", "bdf"],
     "--methods would change nothing"),
])
def test_a_flag_that_a_mode_does_not_read_is_refused(argv, message, tmp_path, capsys):
    """Flags read only in another mode of the same command (--ratio without --levels,
    anything but --maps with --report-only, anything but --out with --combine)."""
    assert run_cli([*argv, "--out", str(tmp_path / "o")]) == 2
    assert message in one_error_line(capsys)


def test_a_model_without_a_wall_records_wall_false(tmp_path):
    """rft has no wall: the scene records wall = False (summary.json, the run line's "no
    wall", the store key); a scene file that asks for the wall under rft is refused."""
    from stokesfil.model.scene import scene_label, scene_to_json

    scene = sf.single_scene(1.0, hydrodynamics="rft")
    assert scene.wall is False and "no wall" in scene_label(scene.validate())
    assert json.loads(scene_to_json(scene))["wall"] is False
    assert _scene_of(["--hydrodynamics", "rft"]).wall is False
    path = tmp_path / "rft.toml"
    path.write_text('[scene]\nhydrodynamics = "rft"\nwall = true\n[[filament]]\n')
    with pytest.raises(ParameterError, match="rft has no wall"):
        load_scene_file(path)
    path.write_text('[scene]\nhydrodynamics = "rft"\n[[filament]]\n')
    assert load_scene_file(path)[0].wall is False
    assert sf.single_scene(1.0, hydrodynamics="sbt").wall is True


def test_a_sweep_refuses_a_radius_its_model_does_not_read():
    from stokesfil.sweep import Grid

    with pytest.raises(ParameterError, match="read by rft and sbt only"):
        Grid("filament", {"a": (0.03,)}).points()
    assert Grid("filament", {"a": (0.03,), "hydrodynamics": ("sbt",)}).points()
    rft = Grid("filament", {"hydrodynamics": ("rft",)}).points()[0]
    assert rft.params["wall"] is False


# ---------------------------------------------------------------------------------------
# G. A study refuses bad input before any work
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, message", [
    (["stability", "--hard", "--methods", "bogus"], "--methods must be among"),
    (["stability", "--methods", "bogus"], "--methods must be among"),
    (["stability", "--methods", "bdf"], "no fixed-step method to bisect"),
])
def test_stability_refuses_bad_methods_in_one_line_before_work(argv, message, tmp_path,
                                                               capsys):
    out = tmp_path / "s"
    assert run_cli([*argv, "--out", str(out)]) == 2
    assert message in one_error_line(capsys)
    assert not out.exists()


# ---------------------------------------------------------------------------------------
# J. study defaults writes only into its own store
# ---------------------------------------------------------------------------------------

def test_study_defaults_refuses_a_store_of_other_runs(tmp_path, capsys):
    from stokesfil.sweep import Grid, Store

    store = tmp_path / "sweep.sqlite"
    point = Grid("filament", {"Mb": (1.7,), "T": (0.5,)}).points()[0]
    with Store(store) as db:
        db.record(point, {"status": "ok", "results": {"omega": None}, "error": None,
                          "wall_seconds": 0.1, "model_version": "1"}, "0", None)
    before = store.stat().st_size
    assert run_cli(["study", "defaults", "--quick", "--size", "single", "--store", str(store),
                    "--out", str(tmp_path / "d")]) == 2
    assert "not the defaults study's" in one_error_line(capsys)
    assert store.stat().st_size == before


def test_study_defaults_accepts_its_own_committed_store():
    from stokesfil.studies.defaults import check_own_store, load_validation_set

    committed = PACKAGE.parent / "reports" / "defaults" / "defaults.sqlite"
    if not committed.exists():
        pytest.skip("no checkout reports")
    check_own_store(committed, load_validation_set(quick=True, sizes=("single",)))


# ---------------------------------------------------------------------------------------
# E, F. Nothing unmeasured is reported as measured
# ---------------------------------------------------------------------------------------

def test_not_measured_has_one_representation():
    for value in (None, math.nan, math.inf, True):
        assert not is_measured(value) and format_measured(value, ".4f") == NOT_MEASURED
    assert is_measured(np.float64(0.5)) and format_measured(1.0, ".2f") == "1.00"


def test_q_is_computed_only_where_it_is_measured():
    """Audit of the package: Q = -<alpha_1 alpha_2> is +-1 for filaments that do not switch,
    which reads like a result; so the raw sync_order_parameter is called only by
    observables.measured_q and by the pair sweep under its q_note guard, every other Q goes
    through measured_q (None with a note)."""
    callers = sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")
                     if "sync_order_parameter(" in p.read_text(encoding="utf-8"))
    assert callers == ["observables/__init__.py", "sweep/pair.py"], callers
    pair = (PACKAGE / "sweep" / "pair.py").read_text(encoding="utf-8")
    assert pair.count("None if unmeasured else obs.sync_order_parameter(") == 3


@pytest.fixture(scope="module")
def silent_oscillator_pair():
    """A pair of undriven oscillators (F = 0): they never switch."""
    from stokesfil.oscillator.model import oscillator_pair
    from stokesfil.oscillator.run import run_summary

    return run_summary(oscillator_pair(0.0, 4.0, 0.49), 20.0)


def test_an_oscillator_that_never_switches_reports_q_not_measured(silent_oscillator_pair):
    """It reported Q = 1.0000 (a constant alpha_1 alpha_2 = -1 reads as anti-phase) where a
    filament run says "not measured": the same representation now, None with a note."""
    result, summary = silent_oscillator_pair
    assert result.event_t.size == 0
    assert summary["Q"] is None and "does not switch" in summary["Q_note"]
    assert summary["omega"] == [None, None] or all(not is_measured(w)
                                                   for w in summary["omega"])
    assert all("omega not measured" in n and "F = 0" in n for n in summary["omega_notes"])


def test_the_oscillator_sweep_stores_none_for_an_unmeasured_q(silent_oscillator_pair):
    from stokesfil.oscillator.sweep_kind import MODEL_VERSION, _q_windows

    result, _ = silent_oscillator_pair
    assert _q_windows(result, 20.0, 15.0) == {"Q": None, "Q_half_T": None, "Q_wide": None}
    assert MODEL_VERSION == "2"  # rows that stored +-1 are not reused


def test_the_oscillator_run_line_says_not_measured(tmp_path, capsys):
    out = tmp_path / "o"
    assert run_cli(["oscillator", "run", "--F", "0", "--T", "20", "--quiet",
                    "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "Q = not measured" in captured.out and "omega = not measured" in captured.out
    assert "note: Q not measured" in captured.err
    assert json.loads((out / "summary.json").read_text())["Q"] is None


def test_converging_only_by_the_stated_criterion():
    """study converge called an observable "converging" at GCI 160 %: shrinking differences
    are "converging" only with GCI(fine) <= 10 % and the asymptotic ratio near 1."""
    h = [1.0, 2.0, 4.0]
    wide = grid_convergence(h, [1.0, 1.6, 2.4])  # shrinking slowly (p = 0.4): GCI 225 %
    assert wide.status == "shrinking" and wide.gci_fine > CONVERGED_MAX_GCI
    assert "not converging by the criterion" in wide.message
    tight = grid_convergence(h, [1.0 + 1e-3, 1.0 + 4e-3, 1.0 + 16e-3])
    assert tight.status == "converging" and tight.gci_fine <= CONVERGED_MAX_GCI
    assert abs(tight.asymptotic_ratio - 1.0) <= 0.1


def test_converge_lists_the_observables_it_could_not_measure():
    """analyse dropped omega, Sp and Q without a word when no level measured them."""
    from stokesfil.studies.converge.study import analyse

    notes = {"omega_1": "filament 1: omega not measured: no switch happened by T = 0.1",
             "Sp_1": "Sp needs omega_1, which is not measured",
             "omega_2": "the scene has 1 filament(s)",
             "Q": "Q needs two filaments; the scene has one",
             "tip_x_phase0": "filament 1 has no left switch in the run",
             "tip_z_phase0": "filament 1 has no left switch in the run"}
    rows = [{"omega_1": None, "Sp_1": None, "Q": None, "tip_x_phase0": None,
             "tip_z_phase0": None, "max_strain": 1e-3 * k, "notes": notes}
            for k in (1, 2, 3)]
    report = analyse("N", [10, 20, 40], rows)
    obs = report["observables"]
    from stokesfil.studies.converge.kind import OBSERVABLES

    assert set(obs) == {c.name for c in OBSERVABLES}
    for name, note in notes.items():
        assert obs[name]["status"] == "not measured", name
        assert note in obs[name]["message"]
    assert "criterion" in report and "GCI(fine) <=" in report["criterion"]


def test_converge_notes_come_from_the_run(tmp_path):
    """A study too short for any switch: every observable but the strain is listed as not
    measured, with the run's own reason, in converge.md too."""
    from stokesfil.studies.converge.study import run_converge

    report = run_converge(SCENE, "dt", [4e-3, 2e-3, 1e-3], {"T": 0.05, "integrator": "ros2",
                                                           "fixed_step": True},
                          tmp_path / "c.sqlite", tmp_path, workers=0, progress=False)
    obs = report["analysis"]["observables"]
    assert obs["omega_1"]["status"] == "not measured"
    assert "no switch happened" in obs["omega_1"]["message"]
    assert obs["Q"]["status"] == "not measured" and "two filaments" in obs["Q"]["message"]
    text = (tmp_path / "converge.md").read_text()
    assert "Criterion:" in text and "| omega_1 | not measured" in text


def test_a_run_line_of_many_filaments_gives_the_range_and_counts_the_unmeasured():
    few = [1.0, None, 2.5]
    assert format_measured_values(few, ".3g") == "1, not measured, 2.5"
    many = [1.0, None, 2.5, 0.3, float("nan")]
    assert format_measured_values(many, ".3g") == "0.3 .. 2.5 over 5 filaments, 2 not measured"
    assert format_measured_values([None] * 16, ".3g") == "not measured (for all 16 filaments)"
