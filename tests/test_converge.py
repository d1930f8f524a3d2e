"""``stokesfil study converge``: solution verification of a user's scene on known answers.

The soft filament of the integrator tests (N = 6, K = 100) beats with period 3.357; over
T = 6 with T* = 2 its omega comes from the left switches at t = 2.517 and 5.874, so every
level is a short run.
"""

from __future__ import annotations

import json

import pytest

from stokesfil.cli import main
from stokesfil.integrators import integrate
from stokesfil.model.scene import single_scene
from stokesfil.observables import frequency
from stokesfil.studies.converge.study import run_converge

SOFT = single_scene(1.0, n_segments=6, stiffness=100.0)
RUN = {"T": 6.0, "Tstar": 2.0}


@pytest.fixture(scope="module")
def omega_reference() -> float:
    """omega by another method at a tight tolerance (ros34pw2, rtol 1e-10)."""
    return frequency(integrate(SOFT, "ros34pw2", RUN["T"], rtol=1e-10), 0, RUN["Tstar"])


def _study(tmp_path, param, values, **options):
    return run_converge(SOFT, param, values, {**RUN, **options}, tmp_path / "c.sqlite",
                        tmp_path, workers=0, progress=False)


def test_euler_in_dt_is_first_order_and_richardson_beats_the_finest(tmp_path,
                                                                   omega_reference):
    report = _study(tmp_path, "dt", [2e-3, 1e-3, 5e-4, 2.5e-4], integrator="euler")
    omega = report["analysis"]["observables"]["omega_1"]
    assert omega["status"] == "converging"
    assert abs(omega["order"] - 1.0) < 0.15
    finest = omega["values"][-1]
    assert abs(omega["extrapolated"] - omega_reference) < abs(finest - omega_reference)
    for name in ("converge.json", "converge.md", "converge.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert json.loads((tmp_path / "converge.json").read_text())["analysis"]["param"] == "dt"


def test_ros2_at_fixed_steps_is_second_order(tmp_path):
    """omega approaches order 2 from below (1.71, 1.79, 1.84 over successive halvings from
    dt = 4e-3); the beat shape is second order already (2.05-2.09)."""
    report = _study(tmp_path, "dt", [1e-3, 5e-4, 2.5e-4, 1.25e-4], integrator="ros2",
                    fixed_step=True)
    observables = report["analysis"]["observables"]
    assert observables["omega_1"]["status"] == "converging"
    assert abs(observables["omega_1"]["order"] - 2.0) < 0.2
    assert abs(observables["tip_x_phase0"]["order"] - 2.0) < 0.15


def test_a_parameter_without_effect_reports_unchanged_values(tmp_path):
    report = _study(tmp_path, "max_strain", [0.2, 0.1, 0.05], integrator="ros2")
    for name, entry in report["analysis"]["observables"].items():
        if name in ("omega_2", "Q"):  # one filament: listed as not measured, with why
            assert entry["status"] == "not measured", (name, entry)
            assert "filament" in entry["message"]
            continue
        assert entry["status"] == "unchanged", (name, entry)
        assert entry["growth"] == 0.0


def test_a_rerun_computes_nothing_and_gives_the_same_report(tmp_path):
    first = _study(tmp_path, "dt", [2e-3, 1e-3, 5e-4], integrator="euler")
    again = _study(tmp_path, "dt", [2e-3, 1e-3, 5e-4], integrator="euler")
    assert again["sweep"]["computed"] == 0 and again["sweep"]["skipped"] == 3
    assert again["analysis"] == first["analysis"]


def test_cli_writes_the_report_and_refuses_a_parameter_the_method_ignores(tmp_path, capsys):
    out = tmp_path / "c"
    code = main(["study", "converge", "--N", "6", "--K", "100", "--T", "6", "--Tstar", "2",
                 "--integrator", "euler", "--param", "dt", "--values", "2e-3,1e-3,5e-4",
                 "--workers", "0", "--quiet", "--out", str(out)])
    assert code == 0
    assert "omega_1:" in capsys.readouterr().out
    assert (out / "converge.md").exists()
    code = main(["study", "converge", "--integrator", "ros34pw2", "--param", "dt",
                 "--values", "1e-3,5e-4,2.5e-4", "--out", str(out)])
    assert code == 2
    assert "--param dt refines fixed-step runs only" in capsys.readouterr().err
    code = main(["study", "converge", "--param", "N", "--values", "10,20",
                 "--out", str(out)])
    assert code == 2
    assert "at least three distinct levels" in capsys.readouterr().err
