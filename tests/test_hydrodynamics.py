"""The slender-body hydrodynamic models (docs/model.md §9): rft and sbt as scene choices.

No-slip of the sbt flow at the wall, the local limit of sbt, symmetry and positive
definiteness of its mobility, far filaments decoupling, refusal of bad values, the
default (stokeslets) path unchanged, the block Jacobian, and convergence in N of a short rft
run.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from stokesfil import observables as obs
from stokesfil.cli import main
from stokesfil.errors import ParameterError
from stokesfil.kernels.mobility import AllPairs, Blakelet
from stokesfil.model import rft, sbt, slender
from stokesfil.model.scene import pair_scene, single_scene
from stokesfil.model.system import PlanarSystem, make_system_work, system_rhs
from stokesfil.studies.converge.kind import scene_from_json, scene_to_json


def _curved(n: int, hydrodynamics: str = "sbt", curvature: float = 2.0, tilt: float = 0.3,
            **options):
    """A filament of a beat-like shape (an arc leaving the base tilted) and its state."""
    scene = single_scene(1.0, n_segments=n, hydrodynamics=hydrodynamics, curvature=curvature,
                         tilt=tilt, **options)
    y, alpha = scene.initial_state()
    return scene, y, alpha


def _local_law(y, base, n, xi_perp, xi_par):
    """The block-diagonal law (I - tt) / (xi_perp w) + tt / (xi_par w), written out."""
    nodes = np.vstack([base, y.reshape(n, 2)])
    seg = np.diff(nodes, axis=0)
    seg /= np.linalg.norm(seg, axis=1)[:, None]
    w = np.full(n, 1.0 / n)
    w[-1] /= 2
    out = np.zeros((2 * n, 2 * n))
    for j in range(n):
        t = seg[j] + seg[j + 1] if j < n - 1 else seg[j]
        t /= np.linalg.norm(t)
        tt = np.outer(t, t)
        out[2 * j:2 * j + 2, 2 * j:2 * j + 2] = ((np.eye(2) - tt) / xi_perp + tt / xi_par) / w[j]
    return out


def test_sbt_flow_vanishes_on_the_wall():
    scene, y, alpha = _curved(40)
    system = scene.system()
    rng = np.random.default_rng(3)
    wall_points = np.column_stack([rng.uniform(-2, 2, 50), np.zeros(50), np.zeros(50)])
    above = wall_points + [0.0, 0.0, 0.3]
    u_wall = slender.induced_flow(system, y, alpha, wall_points)
    u_above = slender.induced_flow(system, y, alpha, above)
    scale = np.abs(u_above).max()
    assert scale > 1e-2  # the forces do move the fluid
    assert np.abs(u_wall).max() <= 1e-13 * scale
    free = slender.induced_flow(replace(scene, wall=False).system(), y, alpha, wall_points)
    assert np.abs(free).max() > 1e-2 * scale  # without the images the wall would slip


def test_sbt_without_nonlocal_and_wall_is_the_local_law():
    for n in (10, 40):
        scene, y, _ = _curved(n)
        base = scene.system().base[0]
        local = sbt.build_system(scene, nonlocal_part=False)
        log = math.log(1.0 / scene.radius)
        expected = _local_law(y, base, n, 4 * math.pi / (log + 0.5), 2 * math.pi / (log - 0.5))
        np.testing.assert_allclose(slender.mobility(local, y), expected, rtol=1e-13, atol=0)
        # rft: the same form with the paper's coefficients xi_perp = 4 pi / ln(2 / a)
        xi_perp, xi_par = rft.drag_coefficients(scene.radius)
        assert xi_perp == pytest.approx(4 * math.pi / math.log(40.0), rel=1e-15)
        assert xi_par == pytest.approx(xi_perp / 2, rel=1e-15)
        m_rft = slender.mobility(replace(scene, hydrodynamics="rft").system(), y)
        np.testing.assert_allclose(m_rft, _local_law(y, base, n, xi_perp, xi_par),
                                   rtol=1e-13, atol=0)


@pytest.mark.parametrize("n", [10, 40, 160])
@pytest.mark.parametrize("wall", [True, False])
def test_sbt_mobility_symmetric_positive_definite(n, wall):
    """Symmetric always (local 2 x 2 blocks + the reciprocal kernel matrix); positive
    definite for the beat's shapes: arcs of curvature 0..1.5 / l leaving the base at up to
    the switch angle, every node above the wall (the image system means nothing below it),
    at the sizes the convergence study runs."""
    for curvature, tilt in ((0.0, 0.0), (1.5, -0.47), (-1.5, 0.47), (1.0, 0.47)):
        scene, y, _ = _curved(n, curvature=curvature, tilt=tilt, wall=wall)
        assert y[1::2].min() > 0
        m = slender.mobility(scene.system(), y)
        assert np.array_equal(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0.0


def test_sbt_local_coefficients_positive_at_every_node():
    """The local part Lambda - A_delta is positive definite at every node for every N and
    radius a scene may set (the condition delta > e^0.5 a of docs/model.md §9)."""
    for radius in (1e-3, 0.01, 0.05, 0.2):
        for n in (2, 10, 160, 2000):
            system = sbt.build_system(single_scene(1.0, n_segments=n, hydrodynamics="sbt",
                                                   radius=radius))
            assert system.local_perp.min() > 0 and system.local_par.min() > 0
    s = np.linspace(0, 1, 1001)
    perp, par = sbt.subtraction(s, 0.1)
    lam_perp, lam_par = sbt.local_coefficients(0.05)
    # at mid-filament the margins are ln(delta^2 / a^2) - 1 and twice that, up to O(delta^2 / s^2)
    assert lam_perp - perp[500] == pytest.approx(math.log(4) - 1, abs=0.02)
    assert lam_par - par[500] == pytest.approx(2 * (math.log(4) - 1), abs=0.05)
    assert sbt.DELTA_PER_RADIUS > math.exp(0.5)


def test_far_filaments_decouple():
    """Off the wall's influence (free space) and far apart, the coupling falls as 1/d."""
    ratios, rhs_gaps = [], []
    for d in (100.0, 1000.0):
        scene = pair_scene(separation=d, phase_difference=0.3, n_segments=20,
                           hydrodynamics="sbt", wall=False, curvature=1.0)
        system = scene.system()
        y, alpha = scene.initial_state()
        m = slender.mobility(system, y)
        ratios.append(np.abs(m[:40, 40:]).max() / np.abs(m[:40, :40]).max())
        out = np.empty_like(y)
        slender.slender_rhs(system, slender.make_slender_work(system), alpha, y, out)
        alone = np.empty(40)
        for k in range(2):
            one = replace(scene, filaments=(scene.filaments[k],))
            s1 = one.system()
            slender.slender_rhs(s1, slender.make_slender_work(s1), alpha[k:k + 1],
                                y[40 * k:40 * (k + 1)], alone)
            rhs_gaps.append(np.abs(out[40 * k:40 * (k + 1)] - alone).max()
                            / np.abs(alone).max())
    assert ratios[0] < 1e-3 and ratios[1] == pytest.approx(ratios[0] / 10, rel=0.05)
    assert max(rhs_gaps[2:]) < 1e-3 and max(rhs_gaps[2:]) < max(rhs_gaps[:2]) / 5


def test_block_jacobian_matches_dense_blocks_and_rhs():
    for hyd, coupled in (("sbt", True), ("rft", False)):
        scene = pair_scene(separation=0.7, phase_difference=0.3, n_segments=12,
                           hydrodynamics=hyd, coupled=coupled, curvature=1.0)
        system = scene.system()
        y, alpha = scene.initial_state()
        n = y.size
        f_dense, f_block, f_rhs = np.empty(n), np.empty(n), np.empty(n)
        dense, block = np.empty((n, n)), np.full((n, n), 7.0)
        work = slender.make_slender_work(system)
        slender.slender_rhs_and_jacobian(system, work, alpha, y, f_dense, dense)
        slender.slender_rhs_and_block_jacobian(system, work, alpha, y,
                                               np.array([0, n // 2, n]), f_block, block)
        slender.slender_rhs(system, work, alpha, y, f_rhs)
        np.testing.assert_allclose(f_dense, f_rhs, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f_block, f_rhs, rtol=1e-12, atol=1e-12)
        for k in range(2):
            sl = slice(k * n // 2, (k + 1) * n // 2)
            np.testing.assert_allclose(block[sl, sl], dense[sl, sl], rtol=1e-12, atol=1e-9)
        assert block[0, n - 1] == 7.0  # the coupling blocks are left as they were


@pytest.mark.parametrize("options, pattern", [
    ({"hydrodynamics": "bem"}, r"^hydrodynamics must be one of stokeslets, rft, sbt"),
    ({"hydrodynamics": "sbt", "radius": 0.0}, r"^a \(filament radius\)"),
    ({"hydrodynamics": "sbt", "radius": 0.5}, r"^a \(filament radius\)"),
    ({"hydrodynamics": "sbt", "tension": "constraint"}, r"^hydrodynamics = sbt works with"),
])
def test_bad_values_refused_in_one_line(options, pattern):
    with pytest.raises(ParameterError, match=pattern) as info:
        single_scene(1.0, **options).validate()
    assert "\n" not in str(info.value)


def test_rft_refuses_a_coupled_pair():
    with pytest.raises(ParameterError, match="no coupling between filaments"):
        pair_scene(hydrodynamics="rft").validate()
    assert pair_scene(hydrodynamics="rft", coupled=False).system().coupled is False


@pytest.mark.parametrize("flags, pattern", [
    (["--hydrodynamics", "bem"], r"hydrodynamics must be one of"),
    (["--hydrodynamics", "sbt", "--radius", "-1"], r"a \(filament radius\)"),
    (["--hydrodynamics", "rft", "--a", "0.3"], r"a \(filament radius\)"),
    (["--hydrodynamics", "rft", "--filaments", "2"], r"rft has no coupling"),
])
def test_cli_refuses_bad_values_exit_2(flags, pattern, tmp_path, capsys):
    try:
        code = main(["run", *flags, "--T", "0.5", "--quiet", "--out", str(tmp_path / "o")])
    except SystemExit as exc:
        code = int(exc.code)
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1, err
    assert pattern and __import__("re").search(pattern, err), err


def test_stokeslets_path_unchanged():
    """The default builds the literal PlanarSystem field for field as before §9 existed,
    and its store key leaves the new fields out."""
    scene = pair_scene(separation=0.7, phase_difference=0.49, n_segments=16, curvature=0.5)
    system = scene.system()
    assert type(system) is PlanarSystem
    fs = scene.filaments
    before = PlanarSystem(
        n_filaments=2, n_segments=16,
        base=np.array([[f.base_x, 0.0] for f in fs]),
        base_moment=np.array([f.base_moment for f in fs]),
        theta_left=np.array([f.theta_left for f in fs]),
        theta_right=np.array([f.theta_right for f in fs]),
        stiffness=5000.0, ds=1 / 16, eps=1 / 16, wall=True, coupled=True,
        kernel=Blakelet(), coupling=AllPairs())
    for name in PlanarSystem._fields:
        assert np.array_equal(getattr(system, name), getattr(before, name)), name
    y, alpha = scene.initial_state()
    a, b = np.empty_like(y), np.empty_like(y)
    system_rhs(system, make_system_work(system), alpha, y, a)
    system_rhs(before, make_system_work(before), alpha, y, b)
    assert np.array_equal(a, b)
    text = scene_to_json(scene)
    assert "hydrodynamics" not in text and "radius" not in text
    assert scene_to_json(scene_from_json(text)) == text
    assert scene_from_json(text).hydrodynamics == "stokeslets"
    sbt_text = scene_to_json(replace(scene, hydrodynamics="sbt", radius=0.03))
    assert scene_from_json(sbt_text).hydrodynamics == "sbt"
    assert scene_from_json(sbt_text).radius == 0.03


def test_rft_converges_in_n_at_second_order():
    """A short run (2 beats after one of transient): omega at N = 10, 20, 40 converges,
    with the successive differences falling by 4 (order 2 from the second-order switch)."""
    from stokesfil.integrators import integrate

    omegas = []
    for n in (10, 20, 40):
        result = integrate(single_scene(1.0, n_segments=n, hydrodynamics="rft"), "bdf", 3.2,
                           rtol=1e-7)
        omegas.append(obs.frequency(result, 0, 1.0))
    d1, d2 = abs(omegas[0] - omegas[1]), abs(omegas[1] - omegas[2])
    order = math.log2(d1 / d2)
    assert 1.5 < order < 2.5, (omegas, order)


def test_run_records_the_model_in_summary(tmp_path, capsys):
    import json

    code = main(["run", "--hydrodynamics", "sbt", "--radius", "0.04", "--N", "10", "--T",
                 "0.3", "--quiet", "--out", str(tmp_path)])
    capsys.readouterr()
    assert code == 0
    scene = json.loads((tmp_path / "summary.json").read_text())["scene"]
    assert scene["hydrodynamics"] == "sbt" and scene["radius"] == 0.04


def test_scene_file_keys(tmp_path):
    from stokesfil.model.scene import load_scene_file

    path = tmp_path / "s.toml"
    path.write_text('[scene]\nN = 12\nhydrodynamics = "rft"\na = 0.03\n[[filament]]\nMb = 2\n')
    scene, _ = load_scene_file(path)
    assert (scene.hydrodynamics, scene.radius, scene.n_segments) == ("rft", 0.03, 12)
    path.write_text('[scene]\nhydrodynamics = "sbt"\na = 1.0\n[[filament]]\n')
    with pytest.raises(ParameterError, match=r"^a \(filament radius\)"):
        load_scene_file(path)


def test_sweep_kinds_take_the_model_and_keep_the_stokeslet_keys():
    """``stokesfil sweep --hydrodynamics sbt`` keys its rows by the model and radius; under
    stokeslets neither appears, so the keys of stores made before the slender models hold;
    rft refuses a coupled pair at the grid check, before a store exists."""
    from stokesfil.sweep import Grid

    plain = Grid("filament-pair", {"N": (10,)}).points()[0]
    default = Grid("filament-pair", {"N": (10,), "hydrodynamics": ("stokeslets",)}).points()[0]
    assert plain.key == default.key and "hydrodynamics" not in plain.params
    sbt_point = Grid("filament-pair", {"N": (10,), "hydrodynamics": ("sbt",),
                                       "a": (0.04,)}).points()[0]
    assert sbt_point.params["hydrodynamics"] == "sbt" and sbt_point.params["a"] == 0.04
    assert sbt_point.key != plain.key
    with pytest.raises(ParameterError, match="rft"):
        Grid("filament-pair", {"hydrodynamics": ("rft",)}).points()
    lone = Grid("filament-pair", {"hydrodynamics": ("rft",), "no_coupling": (True,)}).points()
    assert lone[0].params["coupled"] is False
