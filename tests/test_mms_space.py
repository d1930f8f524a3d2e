"""The space part of code verification (issue 24): the manufactured centreline, the
continuum elastic force density it is built on, the sbt source quadrature, and the checks
mms_space_rft / mms_space_sbt, which must fail on a wrong discrete model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, quad_vec

from stokesfil.kernels import regularized_blakelet
from stokesfil.model import rft, sbt, slender
from stokesfil.model.manufactured import FixedSource, ManufacturedSystem
from stokesfil.model.manufactured_space import (
    SpaceManufacturedScene,
    SteadyCentreline,
    continuum_velocity,
    nonlocal_integral,
    quadrature_difference,
)
from stokesfil.model.scene import single_scene
from stokesfil.studies.verification import run_check

CURVE = SteadyCentreline(theta0=0.2, bend=3.0, kappa0=-1.0)
#: the real models' builders (the broken variants below replace the module attributes)
SBT_SYSTEM, RFT_SYSTEM = sbt.build_system, rft.build_system


def _orders(n_values, errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:]) / np.log2(np.asarray(n_values[1:]) / n_values[:-1])


def test_centreline_is_inextensible_and_meets_the_boundary_conditions():
    s = np.linspace(0.0, 1.0, 2001)
    r = CURVE.positions(s)
    h = s[1] - s[0]
    speed = np.hypot(*np.gradient(r, h, axis=0, edge_order=2).T)
    assert np.max(np.abs(speed - 1.0)) < 1e-6
    theta, t1, t2, _ = CURVE.angles(np.array([0.0, 1.0]))
    assert theta[0] == 0.2 and t1[0] == -1.0  # base angle, theta_s(0) = kappa0
    assert abs(t1[1]) < 1e-15 and abs(t2[1]) < 1e-15  # free tip: no moment, no force
    x_end = quad(lambda u: math.sin(CURVE.angles(u)[0]), 0.0, 1.0, epsabs=1e-14)[0]
    assert abs(r[-1, 0] - x_end) < 1e-13
    # derivatives of theta by finite differences of theta itself
    u = np.array([0.3, 0.7])
    d = 1e-4
    th = [CURVE.angles(u + k * d)[0] for k in (-2, -1, 0, 1, 2)]
    _, t1, t2, t3 = CURVE.angles(u)
    assert np.allclose((th[3] - th[1]) / (2 * d), t1, atol=1e-7)
    assert np.allclose((th[3] - 2 * th[2] + th[1]) / d ** 2, t2, atol=1e-5)
    assert np.allclose((th[4] - 2 * th[3] + 2 * th[1] - th[0]) / (2 * d ** 3), t3, atol=1e-3)


#: a strongly bent centreline for the force checks (no dynamics): theta_s from -3 to 1.1
BENT = SteadyCentreline(theta0=0.2, bend=8.0, kappa0=-3.0)


def _density_errors(n: int, curve: SteadyCentreline = CURVE, stiffness: float = 1e-8,
                    density=None):
    """(s, normal, tangential, tangential less its predicted first-order term) components
    of f_n / w_n - g(s_n) at r*(s_n), g = g_el unless ``density`` (s -> (N, 2)) is given;
    the predicted term is (ds / 2) theta_s (g . n). K ~ 0 by default: the bending
    mechanics alone (an inextensible r* has O(ds^2) chord strains, which K multiplies)."""
    scene = single_scene(1.0, n_segments=n, hydrodynamics="rft", stiffness=stiffness)
    s = np.arange(1, n + 1) / n
    y = curve.positions(s).ravel()
    f = slender.node_forces(scene.system(), y, np.array([1.0]))
    g = curve.force_density(s) if density is None else density(s)
    diff = f / slender.node_weights(n)[:, None] - g
    t, nrm = curve.frame(s)
    tangential = np.sum(diff * t, axis=1)
    predicted = 0.5 / n * curve.angles(s)[1] * np.sum(g * nrm, axis=1)
    return s, np.sum(diff * nrm, axis=1), tangential, tangential - predicted


def _interior_max(values, s):
    return float(np.abs(values[(s >= 0.2) & (s <= 0.8)]).max())


def test_node_forces_tend_to_the_continuum_elastic_density():
    """f_n / w_n at r*(s_n) -> g_el(s_n) = -(theta_sss + theta_s^3 / 2) n at the interior
    nodes (0.2 <= s <= 0.8), at order 1: f_n's perpendicular part is normal to segment
    n - 1, not to the node's tangent, which puts (ds / 2) theta_s (g . n) into the
    tangential part (order 2 once that is removed) and, through the tangential resultant,
    an O(ds) term into the normal part. Both are what a tension of O(ds) cancels: the
    solution converges at order 2 (mms_space_rft) because the penalty takes it up."""
    n_values = [80, 160, 320]
    normal, tangential, rest, textbook = [], [], [], []
    for n in n_values:
        s, dn, dt, dt_rest = _density_errors(n, BENT)
        normal.append(_interior_max(dn, s))
        tangential.append(_interior_max(dt, s))
        rest.append(_interior_max(dt_rest, s))
        # the textbook density -theta_sss n without the theta_s^2 / 2 tension-like term
        def plain(u):
            return -BENT.angles(u)[3][:, None] * BENT.frame(u)[1]
        textbook.append(_interior_max(_density_errors(n, BENT, density=plain)[1], s))
    assert np.all(np.abs(_orders(n_values, normal) - 1) < 0.15), normal
    assert np.all(np.abs(_orders(n_values, tangential) - 1) < 0.1), tangential
    assert np.all(_orders(n_values, rest) > 1.8), rest
    assert tangential[-1] < 0.05 and normal[-1] < 0.05
    assert min(textbook) > 20 * normal[-1]  # the theta_s^3 / 2 term is the code's


def test_the_base_moment_condition_is_the_codes():
    """theta_s(0) = -alpha M_b: with it the density error at node 1 stays O(1) (the
    exact M_0 against M_1's O(ds^2) error, second-differenced); with the opposite sign it
    grows like N^2 (a moment mismatch of 2 M_b at the base: a force 2 M_b / ds on one
    cell of width ds)."""
    wrong = SteadyCentreline(theta0=0.2, bend=3.0, kappa0=+1.0)
    right_err, wrong_err = [], []
    for n in (40, 80, 160):
        right_err.append(np.hypot(*_density_errors(n)[1:3])[0])
        wrong_err.append(np.hypot(*_density_errors(n, wrong)[1:3])[0])
    assert max(right_err) < 2.0
    assert np.all(np.abs(_orders([40, 80, 160], wrong_err) + 2) < 0.1), wrong_err


def test_sbt_source_quadrature_is_at_roundoff():
    """The composite Gauss-Legendre rule against twice the panels and against scipy's
    adaptive quad_vec at a node near the wall and one at mid-length."""
    scene = single_scene(1.0, n_segments=20, hydrodynamics="sbt")
    s = np.array([0.05, 0.5])
    assert quadrature_difference(scene, CURVE, s) < 1e-12
    ours = nonlocal_integral(CURVE, s, scene.radius, True)
    delta = sbt.regularization(scene.radius)
    for k, sk in enumerate(s):
        x = np.array([*CURVE.positions([sk])[0], 0.0])[[0, 2, 1]]

        def integrand(u, x=x):
            p = CURVE.positions([u])[0]
            g = CURVE.force_density([u])[0]
            tensor = regularized_blakelet(x, np.array([p[0], 0.0, p[1]]), delta)
            return (tensor @ np.array([g[0], 0.0, g[1]]))[[0, 2]]

        ref = quad_vec(integrand, 0.0, 1.0, epsabs=1e-14, epsrel=1e-13,
                       points=[max(sk - delta, 0.0), sk, min(sk + delta, 1.0)])[0]
        assert np.max(np.abs(ours[k] - ref)) < 1e-11


def test_the_continuum_local_law_is_the_discrete_one():
    """rft, and sbt without its nonlocal part, are local laws: the continuum velocity of
    g_el is the discrete node law applied to w_n g_el(s_n) with the exact tangents."""
    scene = single_scene(1.0, n_segments=30, hydrodynamics="rft")
    s = np.arange(1, 31) / 30
    u = continuum_velocity(scene, CURVE, s)
    xi_perp, xi_par = rft.drag_coefficients(scene.radius)
    g = CURVE.force_density(s)
    t = CURVE.frame(s)[0]
    assert np.allclose(np.sum(u * t, axis=1), np.sum(g * t, axis=1) / xi_par, atol=1e-14)
    assert np.allclose(u - np.sum(u * t, axis=1)[:, None] * t,
                       (g - np.sum(g * t, axis=1)[:, None] * t) / xi_perp, atol=1e-14)


def test_the_manufactured_scene_starts_exact_and_refuses_what_it_cannot_represent():
    mms = SpaceManufacturedScene(single_scene(1.0, n_segments=12, hydrodynamics="rft"))
    system = mms.system()
    assert isinstance(system, ManufacturedSystem) and isinstance(system.solution, FixedSource)
    y0, alpha0 = mms.initial_state()
    assert y0.shape == (25,) and y0[-1] == 0.0 and alpha0.tolist() == [1.0]
    assert np.array_equal(system.solution.state, y0[:-1])
    with pytest.raises(Exception, match="rft or sbt"):
        SpaceManufacturedScene(single_scene(1.0, n_segments=12)).system()
    with pytest.raises(Exception, match="between the switch targets"):
        SpaceManufacturedScene(single_scene(1.0, n_segments=12, hydrodynamics="rft"),
                               theta0=0.6).system()


@pytest.mark.parametrize("name", ["mms_space_rft", "mms_space_sbt"])
def test_the_space_checks_pass_at_order_two(name, tmp_path):
    result = run_check(name, "quick", tmp_path)
    assert result.status == "PASS", result.details
    assert abs(result.data["orders"]["max"] - 2) <= 0.2
    assert abs(result.data["orders"]["rms"] - 2) <= 0.2
    assert result.data["time_error"] < 1e-2 * result.data["rows"][-1]["max"]
    assert (tmp_path / f"{name}.png").stat().st_size > 1000


def _sbt_without_subtraction(scene):
    """A test-only wrong sbt: the nonlocal integral kept, its local subtraction A_delta
    dropped (the local term is Lambda alone)."""
    full = SBT_SYSTEM(scene)
    local = SBT_SYSTEM(scene, nonlocal_part=False)
    return full._replace(local_perp=local.local_perp, local_par=local.local_par)


def _rft_full_tip_weight(scene):
    """A test-only wrong rft: the tip node weighted ds instead of ds / 2 (its local
    mobility per unit node force halved)."""
    system = RFT_SYSTEM(scene)
    perp, par = system.local_perp.copy(), system.local_par.copy()
    perp[-1] *= 0.5
    par[-1] *= 0.5
    return system._replace(local_perp=perp, local_par=par)


@pytest.mark.parametrize("name, module, broken", [
    ("mms_space_sbt", sbt, _sbt_without_subtraction),
    ("mms_space_rft", rft, _rft_full_tip_weight),
])
def test_the_space_checks_fail_on_a_wrong_discrete_model(name, module, broken, tmp_path,
                                                         monkeypatch):
    """The broken variants: the scene's discrete model is replaced (its system, not the
    continuum source) by a wrong one and the check must FAIL. Both wrong models are still
    consistent discretizations of *some* continuum problem, so a run against a finer run
    of the same model would converge; only the exact solution shows they are wrong."""
    monkeypatch.setattr(module, "build_system", broken)
    result = run_check(name, "quick", tmp_path)
    assert result.status == "FAIL", result.details
    assert result.data["orders"]["max"] < 1.5 and "FAILING" in result.details
