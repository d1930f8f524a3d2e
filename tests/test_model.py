"""The assembled model: switch dynamics, the periodic beat, scene validation, initial phases
and the compiled RHS / Jacobian (docs/model.md §2-6)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from stokesfil import observables
from stokesfil.errors import ParameterError
from stokesfil.integrators import integrate
from stokesfil.kernels import mobility_matrix
from stokesfil.model.scene import PAPER_THETA, Filament, Scene, pair_scene, phase_of, single_scene
from stokesfil.model.system import (
    base_angles,
    make_system_work,
    system_forces,
    system_jacobian,
    system_rhs,
)
from stokesfil.problem import rhs_jacobian_fd


def theta_b_of_state(scene: Scene, y: np.ndarray) -> np.ndarray:
    """Base angle of every filament at state y, shape (F,)."""
    out = np.empty(scene.n_filaments)
    base_angles(scene.system(), np.ascontiguousarray(y), out)
    return out


# --- the switch and the beat --------------------------------------------------------------


@pytest.mark.parametrize("method", ["euler", "ros2"])
def test_base_angle_rises_to_first_switch_at_theta(method):
    """M_b = 1, alpha = +1, straight start: theta_b rises monotonically until it reaches
    +Theta, where the first event flips alpha to -1; with the located policy theta_b at the
    event equals Theta to 1e-10 (observed 2e-16)."""
    scene = single_scene(1.0)
    result = integrate(scene, method, 2.0, events="located", sample_dt=5e-3,
                       stop_after_events=1)
    assert result.event_t.size == 1
    assert result.event_filament[0] == 0 and result.event_alpha[0] == -1.0
    t_event = result.event_t[0]
    assert 0.3 < t_event < 0.5  # measured 0.3804 (euler dt 1e-5) / 0.3806 (ros2 rtol 1e-5)
    assert theta_b_of_state(scene, result.y_end)[0] == pytest.approx(PAPER_THETA, abs=1e-10)
    before = result.t < t_event
    theta = observables.base_angles(result)[before, 0]
    assert theta.size > 20  # one sample per step end at most: ros2 takes ~40 steps here
    assert theta[0] == 0.0
    assert np.all(np.diff(theta) > 0)
    assert np.all(theta < PAPER_THETA)


def test_first_switch_time_agrees_between_methods_and_falls_with_mb():
    """Forward Euler (first order, dt 1e-5) and ros2 (rtol 1e-7) locate the same first switch
    to 1e-3 (observed 2e-4); a stronger motor switches earlier."""
    events = {}
    for method, opts in (("euler", {"dt": 1e-5}), ("ros2", {"rtol": 1e-7})):
        events[method] = integrate(single_scene(1.0), method, 2.0, stop_after_events=1,
                                   **opts).event_t[0]
    assert events["euler"] == pytest.approx(events["ros2"], abs=1e-3)
    stronger = integrate(single_scene(2.0), "ros2", 2.0, stop_after_events=1).event_t[0]
    assert stronger < 0.8 * events["ros2"]


def test_single_filament_settles_into_periodic_beat():
    """M_b = 1, T = 20 with ros2 (rtol 1e-5): after t = 5 successive periods agree to 1e-6
    relative and the state at successive left switches to 1e-6 l (observed 1e-14 and 1e-13);
    switches alternate and each lands on its target to 1e-10."""
    scene = single_scene(1.0)
    result = integrate(scene, "ros2", 20.0, rtol=1e-5)
    assert result.event_t.size >= 20
    np.testing.assert_array_equal(result.event_alpha[::2], -1.0)  # right switch first
    np.testing.assert_array_equal(result.event_alpha[1::2], 1.0)
    late_periods = observables.periods(result, 0, t_from=5.0)
    assert late_periods.size >= 8
    assert np.ptp(late_periods) <= 1e-6 * late_periods.mean()
    omega = observables.frequency(result, 0, t_from=5.0)
    assert omega == pytest.approx(1.0 / late_periods.mean(), rel=1e-9)
    assert 0.5 < omega < 0.8  # measured 0.656 cycles/T at M_b = 1
    # states at the left switches (recorded as samples at the exact event times)
    left_times = observables.left_switch_times(result, 0)
    late = left_times[left_times >= 5.0]
    states = np.array([result.y[np.flatnonzero(result.t == t)[0]] for t in late])
    assert np.abs(np.diff(states, axis=0)).max() <= 1e-6
    theta = observables.base_angles(result)[:, 0]
    at_events = np.array([theta[np.flatnonzero(result.t == t)[0]] for t in result.event_t])
    targets = np.where(result.event_alpha < 0, PAPER_THETA, -PAPER_THETA)
    np.testing.assert_allclose(at_events, targets, rtol=0, atol=1e-10)


# --- scene validation ---------------------------------------------------------------------

INVALID_SCENES = [
    ("N < 2", lambda: Scene(n_segments=1), r"\bN\b"),
    ("N not an integer", lambda: Scene(n_segments=2.5), r"\bN\b"),
    ("eps = 0", lambda: Scene(eps=0.0), r"\beps\b"),
    ("eps < 0", lambda: Scene(eps=-0.05), r"\beps\b"),
    ("K = 0", lambda: Scene(stiffness=0.0), r"\bK\b"),
    ("K < 0", lambda: Scene(stiffness=-1.0), r"\bK\b"),
    ("theta-right > pi/2", lambda: single_scene(theta_left=-0.3, theta_right=1.6),
     r"theta-right"),
    ("theta-left < -pi/2", lambda: single_scene(theta_left=-2.0, theta_right=0.3),
     r"theta-left"),
    ("unordered targets", lambda: single_scene(theta_left=0.5, theta_right=0.1),
     r"theta-left.*theta-right"),
    ("equal targets", lambda: single_scene(theta_left=0.2, theta_right=0.2),
     r"theta-left.*theta-right"),
    ("d = 0.4", lambda: pair_scene(separation=0.4), r"\bd\b"),
    ("d < 0.4", lambda: pair_scene(separation=0.3), r"\bd\b"),
    ("Mb < 0", lambda: single_scene(-1.0), r"\bMb\b"),
    ("Mb NaN", lambda: single_scene(math.nan), r"\bMb\b"),
    ("K NaN", lambda: Scene(stiffness=math.nan), r"\bK\b"),
    ("eps NaN", lambda: Scene(eps=math.nan), r"\beps\b"),
    ("eps inf", lambda: Scene(eps=math.inf), r"\beps\b"),
    ("theta NaN", lambda: single_scene(theta_left=math.nan), r"theta-left"),
    ("tilt NaN", lambda: single_scene(tilt=math.nan), r"\btilt\b"),
    ("no filaments", lambda: Scene(filaments=()), r"filament"),
]


@pytest.mark.parametrize("make_scene, pattern", [c[1:] for c in INVALID_SCENES],
                         ids=[c[0] for c in INVALID_SCENES])
def test_invalid_scene_raises_parameter_error_naming_parameter(make_scene, pattern):
    try:
        scene = make_scene()
    except ParameterError as exc:  # a field of the wrong type is refused when it is made
        assert re.search(pattern, str(exc)) and "\n" not in str(exc), exc
        return
    for use in (Scene.validate, Scene.system, Scene.initial_state):
        with pytest.raises(ParameterError, match=pattern) as info:
            use(scene)
        assert "\n" not in str(info.value)


def test_valid_edge_scenes_pass():
    """Just inside every range: N = 2, d slightly above 0.4, M_b = 0 (an undriven filament),
    targets near +-pi/2."""
    Scene(n_segments=2).validate()
    pair_scene(separation=0.4 + 1e-9).validate()
    single_scene(0.0).validate()
    with pytest.raises(ParameterError, match=r"Mb must be in \[0, inf\), got -1e-09"):
        single_scene(-1e-9).validate()
    single_scene(theta_left=-1.57, theta_right=1.57).validate()


# --- initial conditions -------------------------------------------------------------------


@pytest.mark.parametrize("dphi", [0.49, 0.01, -0.3, 0.25, -0.49, 0.0])
@pytest.mark.parametrize("targets", [(-PAPER_THETA, PAPER_THETA),
                                     (0.1 * math.pi, 0.4 * math.pi)])
def test_pair_scene_has_requested_phase_difference(dphi, targets):
    """phi_2(0) - phi_1(0) = dphi (mod 1) to 1e-12; filament 1 straight at the mean angle with
    alpha = +1; bases d apart; both filaments straight and unstrained."""
    theta_left, theta_right = targets
    d = 0.7
    scene = pair_scene(separation=d, phase_difference=dphi, theta_left=theta_left,
                       theta_right=theta_right)
    y0, alpha0 = scene.initial_state()
    theta_b = theta_b_of_state(scene, y0)
    phi = phase_of(theta_b, alpha0, theta_left, theta_right)
    difference = (phi[1] - phi[0] - dphi) % 1.0
    assert min(difference, 1.0 - difference) < 1e-12
    assert alpha0[0] == 1.0
    assert theta_b[0] == pytest.approx(0.5 * (theta_left + theta_right), abs=1e-14)
    assert [f.base_x for f in scene.filaments] == [0.0, d]
    nodes = y0.reshape(2, scene.n_segments, 2)
    for k in range(2):
        full = np.vstack([[scene.filaments[k].base_x, 0.0], nodes[k]])
        seg = np.diff(full, axis=0)
        np.testing.assert_allclose(np.hypot(seg[:, 0], seg[:, 1]), scene.ds, rtol=1e-12)
        angles = np.arctan2(seg[:, 0], seg[:, 1])
        np.testing.assert_allclose(angles, angles[0], atol=1e-12)


# --- compiled RHS and Jacobian ------------------------------------------------------------


def bent_states():
    """(scene, alpha, y): a bent, slightly stretched single filament and a coupled pair."""
    rng = np.random.default_rng(7)
    single = Scene(filaments=(Filament(base_moment=1.5, curvature=2.0, tilt=0.2),))
    pair = Scene(filaments=(Filament(base_moment=1.0, curvature=-1.5, tilt=-0.1),
                            Filament(base_x=0.6, base_moment=2.0, curvature=2.5, tilt=0.3,
                                     alpha=-1)))
    free_space = Scene(filaments=single.filaments, wall=False, n_segments=12)
    out = []
    for scene in (single, pair, free_space):
        y0, alpha = scene.initial_state()
        y = y0 + 1e-3 * rng.standard_normal(y0.size)  # strain ~ 2 %
        out.append((scene, alpha, y))
    return out


STATES = bent_states()
STATE_IDS = ["single", "pair", "free-space"]


def dense_mobility(scene: Scene, y: np.ndarray) -> np.ndarray:
    system = scene.system()
    return mobility_matrix(y.reshape(-1, 2), system.eps, wall=system.wall,
                           nodes_per_group=system.n_segments, coupled=system.coupled)


def forces_at(scene: Scene, alpha: np.ndarray, y: np.ndarray) -> np.ndarray:
    system = scene.system()
    work = make_system_work(system)
    system_forces(system, work, alpha, np.ascontiguousarray(y))
    return work.forces.ravel().copy()


def central_fd(function, y: np.ndarray, step: float) -> np.ndarray:
    columns = []
    for j in range(y.size):
        plus, minus = y.copy(), y.copy()
        plus[j] += step
        minus[j] -= step
        columns.append((function(plus) - function(minus)) / (2 * step))
    return np.array(columns).T


@pytest.mark.parametrize("scene, alpha, y", STATES, ids=STATE_IDS)
def test_system_rhs_is_mobility_times_forces(scene, alpha, y):
    system = scene.system()
    out = np.empty_like(y)
    system_rhs(system, make_system_work(system), alpha, y, out)
    expected = dense_mobility(scene, y) @ forces_at(scene, alpha, y)
    assert np.abs(out - expected).max() <= 1e-12 * np.abs(expected).max()


@pytest.mark.parametrize("scene, alpha, y", STATES, ids=STATE_IDS)
def test_system_jacobian_is_frozen_mobility_times_force_jacobian(scene, alpha, y):
    """system_jacobian = M(y) J_f(y): compare with M(y) times central FD of the forces
    (step 1e-6), max |difference| <= 1e-6 max |J| (observed ~1e-10)."""
    system = scene.system()
    jac = np.empty((y.size, y.size))
    system_jacobian(system, make_system_work(system), alpha, y, jac)
    force_jac_fd = central_fd(lambda v: forces_at(scene, alpha, v), y, 1e-6)
    frozen = dense_mobility(scene, y) @ force_jac_fd
    assert np.abs(jac - frozen).max() <= 1e-6 * np.abs(jac).max()


@pytest.mark.parametrize("scene, alpha, y", STATES, ids=STATE_IDS)
def test_full_rhs_jacobian_is_frozen_part_plus_mobility_derivative(scene, alpha, y):
    """rhs_jacobian_fd (FD of the whole RHS) = M J_f + (dM/dy) f, with the second term
    from FD of M(y) f at frozen forces: the neglected term is exactly the mobility change,
    and it is small next to the stiff elastic part (< 20 % of max |J|; observed 1-6 %)."""
    system = scene.system()
    full = rhs_jacobian_fd(system, alpha, y)
    jac = np.empty((y.size, y.size))
    system_jacobian(system, make_system_work(system), alpha, y, jac)
    frozen_forces = forces_at(scene, alpha, y)
    mobility_change = central_fd(lambda v: dense_mobility(scene, v) @ frozen_forces, y, 1e-6)
    scale = np.abs(jac).max()
    assert np.abs(full - (jac + mobility_change)).max() <= 1e-6 * scale
    assert np.abs(mobility_change).max() < 0.2 * scale
    assert np.abs(mobility_change).max() > 1e-8 * scale  # the term is really there
