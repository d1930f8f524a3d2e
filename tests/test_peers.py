"""Peer integrators (scipy BDF/Radau/LSODA, SUNDIALS CVODE): switch times, restarts, work
counts and errors, against the native ros2 at a tight tolerance.

Tolerances: at rtol = atol = 1e-8 every peer locates the first two switches of the paper's
single filament (M_b = 1) within 1e-6 of ros2 at rtol 1e-9 (measured: 2e-8 to 9e-8; ros2 at
rtol 1e-9 and 1e-10 differ by 5e-8). Work guards, as scipy's own solve_ivp tests do:
the counts measured over the same two switches at rtol 1e-6 (BDF 616 RHS,
Radau 1683, LSODA 512, CVODE 725), with a margin of about 2.5x. A solver whose stiff mode is
not engaged (no Jacobian, LSODA stuck in Adams) needs ~10^5 RHS calls on this problem.
"""

from __future__ import annotations

import numpy as np
import pytest

from stokesfil.errors import IntegrationError, ParameterError
from stokesfil.integrators import integrate
from stokesfil.integrators.ode import OdeProblem
from stokesfil.model.scene import pair_scene, single_scene
from stokesfil.model.system import switch_functions

SCIPY_PEERS = ["scipy-bdf", "scipy-radau", "scipy-lsoda"]
ALL_PEERS = [*SCIPY_PEERS, "cvode"]
SWITCH_TOL = 1e-6
#: RHS-evaluation bounds over two switches at rtol = atol = 1e-6 (module docstring)
NFEV_BOUND = {"scipy-bdf": 1500, "scipy-radau": 4000, "scipy-lsoda": 1300, "cvode": 1800}


def _needs(method: str) -> None:
    if method == "cvode":
        pytest.importorskip("sksundae")


@pytest.fixture(scope="module")
def scene():
    return single_scene(1.0)


@pytest.fixture(scope="module")
def ros2_tight(scene):
    return integrate(scene, "ros2", 2.0, rtol=1e-9, stop_after_events=2)


@pytest.mark.parametrize("method", ALL_PEERS)
def test_first_switch_times_match_ros2(method, scene, ros2_tight):
    _needs(method)
    run = integrate(scene, method, 2.0, rtol=1e-8, stop_after_events=2)
    assert run.event_t.size == 2
    np.testing.assert_allclose(run.event_t, ros2_tight.event_t, rtol=0, atol=SWITCH_TOL)
    # right switch (alpha -> -1) first, then the left one (alpha -> +1)
    np.testing.assert_array_equal(run.event_alpha, [-1.0, 1.0])
    np.testing.assert_array_equal(run.event_filament, [0, 0])


@pytest.mark.parametrize("method", ALL_PEERS)
def test_work_counts_reported_and_bounded(method, scene):
    _needs(method)
    run = integrate(scene, method, 2.0, rtol=1e-6, stop_after_events=2)
    s = run.stats
    assert 0 < s["steps"] < s["rhs_evals"] < NFEV_BOUND[method]
    # the analytic Jacobian is used and reused: far fewer Jacobians than steps
    assert 0 < s["jacobian_evals"] < min(200, s["steps"])
    assert s["lu_decompositions"] >= s["jacobian_evals"]
    if method == "cvode":  # CVODE's own counters (CVodeGetNum*), summed over the restarts
        assert 0 <= s["rejected_steps"] < s["steps"]
    else:
        assert s["rejected_steps"] is None  # not reported by scipy
    assert s["event_function_evals"] >= s["steps"]


@pytest.mark.parametrize("method", ["scipy-lsoda", "cvode"])
def test_restart_leaves_flipped_filament_strictly_before_its_next_target(method, scene):
    """At each event the new alpha puts g of the flipped filament well below zero."""
    _needs(method)
    run = integrate(scene, method, 2.0, rtol=1e-8, stop_after_events=3)
    system = scene.system()
    g = np.empty(1)
    half_width = scene.filaments[0].half_width
    for t_event in run.event_t:
        i = int(np.flatnonzero(run.t == t_event)[-1])  # the sample recorded after the flip
        switch_functions(system, run.alpha[i], run.y[i], g)
        # g = -(theta_R - theta_L) right after a flip, to the solver's tolerance
        assert g[0] == pytest.approx(-2.0 * half_width, abs=1e-6)


def test_samples_on_the_sampling_grid_and_end_state(scene):
    run = integrate(scene, "scipy-lsoda", 0.5, rtol=1e-8, sample_dt=0.01)
    grid = run.t[~np.isin(run.t, run.event_t)]
    np.testing.assert_allclose(grid, np.arange(51) * 0.01, atol=1e-12)
    assert run.t_end == 0.5
    np.testing.assert_array_equal(run.y_end, run.y[-1])
    ros2 = integrate(scene, "ros2", 0.5, rtol=1e-9)
    assert np.max(np.abs(run.y_end - ros2.y_end)) < 1e-6


def test_pair_near_simultaneous_switches_agree_between_peers():
    """d = 0.41, dphi = 0.49: the two filaments switch within ~3e-3 of each other.

    With sample_dt = 0.05 the segment between two such switches holds no sample (solve_ivp
    then returns lists, a case that once crashed the runner).
    """
    pair = pair_scene(0.41, 0.49, 1.0)
    bdf = integrate(pair, "scipy-bdf", 2.2, rtol=1e-9, sample_dt=0.05)
    lsoda = integrate(pair, "scipy-lsoda", 2.2, rtol=1e-9)
    assert bdf.event_t.size == lsoda.event_t.size == 4
    np.testing.assert_array_equal(bdf.event_filament, lsoda.event_filament)
    np.testing.assert_allclose(bdf.event_t, lsoda.event_t, rtol=0, atol=1e-6)
    assert np.all(np.diff(bdf.event_t) > 0)


@pytest.mark.parametrize("method", ALL_PEERS)
def test_step_end_policy_is_rejected(method, scene):
    with pytest.raises(ParameterError, match="events must be 'located'"):
        integrate(scene, method, 0.1, events="step-end")


def test_bad_tolerance_is_a_parameter_error(scene):
    with pytest.raises(ParameterError, match="rtol"):
        integrate(scene, "scipy-bdf", 0.1, rtol=-1.0)


def test_failing_rhs_raises_integration_error_with_method_and_time(scene, monkeypatch):
    """A RHS that turns non-finite makes the solver fail: IntegrationError, not a hang."""
    original = OdeProblem.rhs

    def poisoned(self, t, y, alpha):
        out = original(self, t, y, alpha)
        if t > 0.05:
            out[:] = np.nan
        return out

    monkeypatch.setattr(OdeProblem, "rhs", poisoned)
    with pytest.raises(IntegrationError, match=r"scipy-bdf .*t="):
        integrate(scene, "scipy-bdf", 0.2, rtol=1e-6)


def test_cvode_missing_gives_install_hint(scene, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_sksundae(name, *args, **kwargs):
        if name == "sksundae" or name.startswith("sksundae."):
            raise ImportError("no sksundae")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_sksundae)
    with pytest.raises(ParameterError, match=r"pip install -e '\.\[peers\]'"):
        integrate(scene, "cvode", 0.1)


def _peer_overhead_benchmark():
    """benchmarks/peer_overhead.py, which calls each library by hand on sf.ode's callbacks."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parent.parent / "benchmarks" / "peer_overhead.py"
    spec = importlib.util.spec_from_file_location("peer_overhead", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("method", ALL_PEERS)
def test_peer_does_the_work_of_the_library_called_by_hand(method):
    """Work-count guard of the lean peers: over a pair run with four switches the peer makes
    exactly the library calls of the same library driven by hand on the same callbacks
    (RHS, Jacobians, LUs where reported, switch events)."""
    _needs(method)
    bench = _peer_overhead_benchmark()
    pair = pair_scene(0.7, 0.49, 2.0)
    peer = bench.run_peer(method, pair, None, None, 0.2, 1e-6, 1e-3)
    direct = bench.run_direct(method, pair, None, None, 0.2, 1e-6, 1e-3)
    assert peer["events"] == direct["events"] >= 4
    for key in ("rhs_evals", "jacobian_evals", "lu_decompositions"):
        if key in direct:
            assert peer[key] == direct[key], key
