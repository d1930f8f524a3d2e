"""Inextensibility as a constraint (model/constrained.py) and the ``convergent`` preset:
the tension solve, its Jacobian, the damped near-wall mobility, and convergence in N."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stokesfil import observables as obs
from stokesfil import problem
from stokesfil.errors import ParameterError
from stokesfil.integrators import integrate
from stokesfil.kernels import mobility_matrix
from stokesfil.model import presets
from stokesfil.model.constrained import ConstrainedPlanarSystem
from stokesfil.model.forces import planar_forces
from stokesfil.model.scene import single_scene
from stokesfil.studies.verification import run_check

CONVERGENT = presets.CONVERGENT_SCENE


def _bent_state(n: int, strain: float = 0.0, seed: int = 0) -> np.ndarray:
    """Nodes 1..N (flattened) of a bent filament from the base at the origin; every segment
    has length ds (1 + strain)."""
    ds = 1.0 / n
    angles = 0.4 * np.sin(np.linspace(0.0, 3.0, n)) + 0.05 * np.random.default_rng(
        seed).standard_normal(n)
    step = ds * (1.0 + strain)
    return np.stack([np.cumsum(step * np.sin(angles)), np.cumsum(step * np.cos(angles))],
                    axis=1).ravel()


def _evaluate(scene, y, alpha=None):
    system = scene.system()
    fns = problem.functions_of(system)
    work = fns.make_work(system)
    alpha = np.ones(scene.n_filaments) if alpha is None else alpha
    f = np.zeros(y.size)
    jac = np.zeros((y.size, y.size))
    fns.rhs_and_jacobian(system, work, alpha, y, f, jac)
    return system, work, f, jac


def _stretch_rates(y: np.ndarray, u: np.ndarray) -> np.ndarray:
    """t_j . (u_{j+1} - u_j) of every segment (base fixed)."""
    nodes = np.vstack([[0.0, 0.0], y.reshape(-1, 2)])
    vel = np.vstack([[0.0, 0.0], u.reshape(-1, 2)])
    d = np.diff(nodes, axis=0)
    t = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    return np.sum(t * np.diff(vel, axis=0), axis=1)


# without a wall the constrained system is a type of its own: its RHS and Jacobian compile
# for this test alone (26 s on a cold cache, 2-core AMD EPYC), so that case is slow-marked
@pytest.mark.parametrize("options", [{}, pytest.param({"wall": False}, marks=pytest.mark.slow),
                                     {"wall_mobility": "damped"}])
def test_straight_filament_without_motor_does_not_move(options):
    scene = single_scene(0.0, n_segments=12, eps=0.05, tension="constraint", **options)
    y0, alpha = scene.initial_state()
    _, _, f, _ = _evaluate(scene, y0, alpha)
    assert np.abs(f).max() < 1e-12


@pytest.mark.parametrize("strain", [0.0, 2e-3])
def test_tensions_hold_every_segment_length(strain):
    """t_j . (u_{j+1} - u_j) = -(L_j - ds) / tau_c for every segment, to round-off."""
    scene = single_scene(1.0, n_segments=16, **CONVERGENT)
    y = _bent_state(16, strain)
    system, work, f, _ = _evaluate(scene, y)
    expected = -strain * scene.ds / system.relaxation_time
    np.testing.assert_allclose(_stretch_rates(y, f), expected, rtol=0,
                               atol=1e-10 * np.abs(f).max() + 1e-9 * abs(expected))
    assert np.abs(work.tension).max() > 0  # the motor loads the segments


def test_jacobian_is_exact_for_frozen_mobility_and_near_the_full_one():
    """jac = d(dy/dt)/dy with M frozen (numpy reference with the same M, central
    differences), and within 5 % of the full finite-difference Jacobian (the difference is
    the (dM/dy) f term the W-methods do not need)."""
    n = 8
    scene = single_scene(1.0, n_segments=n, eps=0.05, tension="constraint")
    y = _bent_state(n, 1e-3)
    system, _, f, jac = _evaluate(scene, y)
    frozen = mobility_matrix(y.reshape(-1, 2), scene.regularization)

    def velocity(state):
        nodes = np.vstack([[0.0, 0.0], state.reshape(-1, 2)])
        fe = np.zeros((n, 2))
        planar_forces(nodes, 1.0, 1.0, 0.0, scene.ds, fe)
        d = np.diff(nodes, axis=0)
        length = np.hypot(d[:, 0], d[:, 1])
        t = d / length[:, None]
        g = np.zeros((2 * n, n))
        for j in range(n):
            g[2 * j:2 * j + 2, j] -= t[j]
            if j:
                g[2 * j - 2:2 * j, j] += t[j]
        s = g.T @ frozen @ g
        tension = np.linalg.solve(s, (length - scene.ds) / system.relaxation_time
                                  - g.T @ frozen @ fe.ravel())
        return frozen @ (fe.ravel() + g @ tension)

    np.testing.assert_allclose(f, velocity(y), rtol=0, atol=1e-10 * np.abs(f).max())
    step = 1e-7
    ref = np.empty_like(jac)
    for c in range(y.size):
        e = np.zeros(y.size)
        e[c] = step
        ref[:, c] = (velocity(y + e) - velocity(y - e)) / (2 * step)
    assert np.abs(jac - ref).max() <= 1e-6 * np.abs(ref).max()
    full = problem.rhs_jacobian_fd(system, np.ones(1), y)
    assert np.abs(jac - full).max() <= 0.05 * np.abs(full).max()


def test_damped_mobility_is_positive_definite_where_the_image_system_is_not():
    """N = 80 straight at eps = 0.05: nodes 1-3 are closer to the wall than eps and the
    image system has a negative eigenvalue; the damped mobility has none, and far above the
    wall (z > 10 eps) it is the image system to 1e-4."""
    scene = single_scene(1.0, n_segments=80, **CONVERGENT)
    y0, alpha = scene.initial_state()
    _, work, _, _ = _evaluate(scene, y0, alpha)
    images = mobility_matrix(y0.reshape(-1, 2), 0.05)
    assert np.linalg.eigvalsh(images)[0] < 0
    damped = work.mobility
    np.testing.assert_allclose(damped, damped.T, rtol=0, atol=1e-14)
    assert np.linalg.eigvalsh(damped)[0] > 0
    far = np.repeat(y0.reshape(-1, 2)[:, 1] > 0.5, 2)
    assert np.abs(damped[np.ix_(far, far)] - images[np.ix_(far, far)]).max() < 1e-4 * \
        np.abs(images).max()


def test_constraint_run_keeps_segment_lengths():
    scene = single_scene(1.0, n_segments=20, **CONVERGENT)
    result = integrate(scene, "bdf", 2.0, sample_dt=0.01)
    assert isinstance(scene.system(), ConstrainedPlanarSystem)
    assert result.event_t.size >= 2  # it beats
    assert obs.length_error_max(result) < 1e-4  # measured 2e-5 (tau_c = 1e-3)


def test_tension_options_are_checked_with_one_line_errors():
    base = single_scene(1.0, n_segments=20)
    for changes, word in (({"tension": "rods"}, "tension"),
                          ({"wall_mobility": "damped"}, "wall mobility"),
                          ({"motor_length": 0.1}, "motor length"),
                          ({"tension": "constraint", "stokeslets": "midpoints"}, "tension")):
        with pytest.raises(ParameterError, match=word) as info:
            replace(base, **changes).validate()
        assert "\n" not in str(info.value)


def test_sweep_builds_the_constrained_system_for_the_preset():
    from stokesfil.sweep.kinds import get_kind
    from stokesfil.sweep.pair import _scene, resolve_common

    params = {**get_kind("filament-pair").defaults(), "preset": "convergent", "N": 40}
    scene = _scene(resolve_common(params))
    assert (scene.tension, scene.wall_mobility, scene.switch_arclength) == (
        "constraint", "damped", 0.05)
    assert scene.regularization == pytest.approx(0.05)
    system = scene.system()
    assert isinstance(system, ConstrainedPlanarSystem) and system.switch_position == 2.0


def test_convergent_preset_converges_from_n_10_to_40(tmp_path):
    """The verification check on its quick size (N = 10, 20, 40, T = 6): omega's observed
    order is above the criterion's 1 - 0.5 (measured 2.75; differences 1.67e-2, 2.5e-3).
    At N = 80 it no longer converges (test below, reports/converge_N_convergent)."""
    result = run_check("convergence_N_convergent", "quick", tmp_path)
    assert result.status == "PASS", result.details
    orders = result.data["omega"]["orders"]
    assert orders == [pytest.approx(2.75, abs=0.3)]
    np.testing.assert_allclose(result.data["omega"]["differences"], [1.67e-2, 2.5e-3],
                               rtol=0.1)


@pytest.mark.slow
def test_convergent_preset_stops_converging_at_n_80(tmp_path):
    """The full check (N = 10..80) is a FINDING: the difference 40 -> 80 (9.8e-3) is 3.9x
    the difference 20 -> 40."""
    result = run_check("convergence_N_convergent", "full", tmp_path)
    assert result.status == "FINDING", result.details
    np.testing.assert_allclose(result.data["omega"]["differences"],
                               [1.67e-2, 2.48e-3, 9.79e-3], rtol=0.05)


def test_rigid_rotation_resistance_keeps_growing_with_n_at_fixed_eps():
    """R = v^T M^{-1} v of the straight filament (free space, eps = 0.05) rises by 1-2 % per
    doubling from N = 40 on instead of settling: the drift of the convergent preset's omega
    (reports/fidelity.md)."""
    from stokesfil.studies.fidelity.n_cause import rotation_resistance

    r = [rotation_resistance(n, wall_mobility=None) for n in (40, 80, 160)]
    np.testing.assert_allclose(r, [1.4271, 1.4461, 1.4767], rtol=0, atol=1e-3)
    assert r[2] - r[1] > r[1] - r[0] > 0
