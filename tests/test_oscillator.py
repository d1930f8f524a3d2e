"""The low-order oscillator on the filaments' integrators: closed forms, Jacobian, bad input.

Tolerances: rk4 at dt = 1e-3 has a global error ~1e-12 on these smooth segments and the
driver locates switches to round-off of the discrete solution, so the closed form (and
its switch times) must agree to 1e-10. With b = k = 0 the speed is constant, so every
method gets the period 4 X_s xi0 / F to round-off (1e-10 relative).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from stokesfil import observables as obs
from stokesfil.cli import main
from stokesfil.errors import IntegrationError, ParameterError
from stokesfil.integrators import integrate
from stokesfil.oscillator import closed_form as cf
from stokesfil.oscillator.model import (
    CLOSE_GAP,
    make_oscillator_work,
    oscillator_pair,
    oscillator_rhs,
    oscillator_rhs_and_jacobian,
    single_oscillator,
)
from stokesfil.oscillator.run import integrate_oscillators, order_parameter, phase_difference
from stokesfil.problem import rhs_jacobian_fd

#: the single-oscillator cases of the paper's figure 9 (tau = xi0 = X_s = F = 1)
FIGURE9_CASES = [(0.5, 0.5), (0.5, 0.0), (0.0, 0.5), (0.0, 0.0)]
NATIVE = ["euler", "rk4", "semi-implicit", "ros2", "ros34pw2", "bdf"]


@pytest.mark.parametrize("scene, y, alpha", [
    (single_oscillator(0.8, b=2.0, k=0.1), [0.3, 0.4], [1.0]),
    (single_oscillator(0.8, b=2.0, k=0.1), [0.3, 0.9], [-1.0]),  # on the drag floor
    (oscillator_pair(0.7, 4.0, 0.3), [0.2, 0.5, 3.6, -0.3], [1.0, -1.0]),
    (oscillator_pair(0.7, 3.5, 0.3), [-0.9, 0.1, 4.2, 0.6], [-1.0, 1.0]),
])
def test_jacobian_matches_finite_differences(scene, y, alpha):
    system = scene.system()
    y, alpha = np.array(y), np.array(alpha)
    work = make_oscillator_work(system)
    f, jac = np.empty(y.size), np.empty((y.size, y.size))
    oscillator_rhs_and_jacobian(system, work, alpha, y, f, jac)
    ref = np.empty(y.size)
    oscillator_rhs(system, work, alpha, y, ref)
    np.testing.assert_allclose(f, ref, rtol=0, atol=0)
    np.testing.assert_allclose(jac, rhs_jacobian_fd(system, alpha, y), rtol=1e-6, atol=1e-7)


def test_pair_velocities_solve_the_coupled_system():
    scene = oscillator_pair(0.6, 3.8, 0.2)
    system = scene.system()
    y, alpha = np.array([0.4, 0.2, 3.1, -0.5]), np.array([1.0, -1.0])
    out = np.empty(4)
    oscillator_rhs(system, make_oscillator_work(system), alpha, y, out)
    r = abs(y[0] - y[2])
    free = (-scene.k * y[1::2] + alpha * scene.F) / np.maximum(
        scene.xi0 - scene.b * y[1::2] ** 2, scene.xi_floor)
    np.testing.assert_allclose(np.array([[1, -1 / r], [-1 / r, 1]]) @ out[0::2], free,
                               rtol=1e-14)


@pytest.mark.parametrize("b, k", FIGURE9_CASES)
def test_single_oscillator_matches_closed_form(b, k):
    scene = single_oscillator(1.0, b=b, k=k, tau=1.0, xi0=1.0, x_switch=1.0)
    t_end = 12.0
    result = integrate(scene, "rk4", t_end, dt=1e-3, sample_dt=0.05)
    segments = cf.trajectory(scene, t_end)
    x, s, _ = cf.evaluate(scene, segments, result.t)
    assert np.max(np.abs(x - result.y[:, 0])) < 1e-10
    assert np.max(np.abs(s - result.y[:, 1])) < 1e-10
    roots = cf.switch_times(segments, t_end)
    assert roots.size >= 4 and roots.size == result.event_t.size
    np.testing.assert_allclose(result.event_t, roots, rtol=0, atol=1e-10)


#: the oscillator's methods whose compiled loop no other default test needs: each is a loop
#: of its own for this problem (bdf 28 s, euler 10 s on a cold cache, 2-core AMD EPYC), so
#: they run with the slow marker; rk4 and the Rosenbrock-W step (semi-implicit, ros2,
#: ros34pw2, the oscillator's default) exercise the same contract in the default run
_OWN_LOOP = ("euler", "bdf")


@pytest.mark.parametrize("method", [
    pytest.param(m, marks=pytest.mark.slow) if m in _OWN_LOOP else m
    for m in [*NATIVE, "scipy-lsoda"]])
def test_constant_force_period_is_exact(method):
    scene = single_oscillator(0.7, b=0.0, k=0.0, x_switch=1.3, xi0=0.8)
    period = 4 * 1.3 * 0.8 / 0.7
    result = integrate_oscillators(scene, 8.5 * period, integrator=method)
    per = obs.periods(result, 0)
    assert per.size == 7
    np.testing.assert_allclose(per, period, rtol=1e-10)
    assert obs.frequency(result, 0, 0.0) == pytest.approx(1 / period, rel=1e-10)


@pytest.mark.parametrize("dphi0", [0.1, 0.3, 0.49, -0.2])
def test_constant_force_pair_keeps_its_phase_difference(dphi0):
    """b = k = 0: |xdot_1| = |xdot_2| at every instant, so phi_2 - phi_1 is invariant."""
    result = integrate_oscillators(oscillator_pair(0.5, 4.0, dphi0, b=0.0, k=0.0), 400.0)
    drift = (phase_difference(result) - dphi0 + 0.5) % 1.0 - 0.5
    assert result.event_t.size > 150
    assert np.max(np.abs(drift)) < 1e-10


def test_order_parameter_converges_with_T_and_tolerance():
    """F = 0.5, d = 4 is bistable: both starts settle within T = 400 (reports/oscillator)."""
    for dphi0, q_expected in ((0.01, -0.855), (0.49, 1.0)):
        scene = oscillator_pair(0.5, 4.0, dphi0)
        loose = integrate_oscillators(scene, 800.0, rtol=1e-5, sample_dt=1.0)
        tight = integrate_oscillators(scene, 800.0, rtol=1e-8, sample_dt=1.0)
        q = [order_parameter(tight, 300.0, 400.0), order_parameter(tight, 700.0, 800.0)]
        assert q[0] == pytest.approx(q_expected, abs=5e-3)
        assert abs(q[1] - q[0]) < 5e-3
        assert abs(order_parameter(loose, 700.0) - order_parameter(tight, 700.0)) < 1e-3


def test_located_events_feed_the_filament_observables():
    scene = oscillator_pair(0.9, 4.0, 0.3)
    result = integrate_oscillators(scene, 200.0)
    assert set(np.unique(result.event_filament)) == {0, 1}
    w = [obs.frequency(result, i, 150.0) for i in (0, 1)]
    assert w[0] == pytest.approx(w[1], rel=1e-3)
    assert -1.0 <= obs.sync_order_parameter(result, 150.0) < -0.5  # in phase at F = 0.9


@pytest.mark.parametrize("flag, value, message", [
    ("--xi-floor", "0", "xi-floor must be in (0, 1]"),
    ("--xi-floor", "-0.1", "xi-floor must be in (0, 1]"),
    ("--tau", "0", "tau must be in (0, inf)"),
    ("--F", "-0.5", "F must be in [0, inf)"),
    ("--Xs", "0", "Xs must be in (0, inf)"),
    ("--d", "3", "d must be > 2 Xs + 1 = 3"),
    ("--d", "2.2", "d must be > 2 Xs + 1 = 3"),
])
def test_bad_input_is_one_line(capsys, tmp_path, flag, value, message):
    code = main(["oscillator", "run", "--quiet", "--out", str(tmp_path), flag, value])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_allow_close_runs_stop_near_r_equals_one(capsys, tmp_path):
    args = ["oscillator", "run", "--quiet", "--out", str(tmp_path), "--d", "2.9",
            "--dphi0", "0.49", "--allow-close"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "r = |x_1 - x_2| = 1" in err and err.count("\n") == 1
    for method in ("ros34pw2", "rk4", "scipy-lsoda"):
        with pytest.raises(IntegrationError, match=f"runs stop at r - 1 < {CLOSE_GAP:g}"):
            integrate_oscillators(oscillator_pair(0.5, 2.9, 0.49, allow_close=True), 400.0,
                                  integrator=method)
    # the same pair a little further apart never gets close: d = 3 runs with --allow-close
    result = integrate_oscillators(oscillator_pair(0.5, 3.0, 0.49, allow_close=True), 100.0)
    assert np.all(np.isfinite(result.y)) and np.min(np.abs(result.y[:, 0] - result.y[:, 2])) > 1


def test_start_beyond_switch_point_is_refused():
    with pytest.raises(ParameterError, match="oscillator 1 starts beyond its switch point"):
        integrate(single_oscillator(1.0), "rk4", 1.0, dt=1e-3, y0=np.array([1.5, 0.0]))


def test_cli_run_writes_summary_and_figure(tmp_path, capsys):
    assert main(["oscillator", "run", "--quiet", "--out", str(tmp_path), "--T", "60",
                 "--Tstar", "40", "--F", "0.6"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert {"Q", "omega", "steps", "params"} <= set(summary)
    assert len(summary["omega"]) == 2 and summary["params"]["d"] == 4.0
    assert (tmp_path / "oscillator.png").stat().st_size > 10_000
    assert main(["oscillator", "run", "--quiet", "--single", "--out", str(tmp_path / "one"),
                 "--T", "40", "--Tstar", "20", "--b", "0", "--k", "0", "--F", "0.5"]) == 0
    one = json.loads((tmp_path / "one" / "summary.json").read_text())
    assert one["Q"] is None and one["omega"] == [pytest.approx(0.5 / 4, rel=1e-10)]
