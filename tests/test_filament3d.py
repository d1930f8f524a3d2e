"""The three-dimensional filament problem (docs/model.md §10, stokesfil/model/filament3d.py).

Checks: the 3D forces of a state in the x-z plane are the planar forces (and have no
y-components); the discrete moment balance holds at every joint above the base in 3D, and
at the base for the motor's part normal to t_0 (the part along t_0 is the twist left out),
the motor projected normal to the base tangent (3 t_0 - t_1) / 2; on a smooth shape that
meets the end conditions the force on node 1 falls like 1 / N, in and out of the plane;
the exact elastic Jacobian equals central finite differences, for bent out-of-plane states
and for straight ones (where the bending factor's series is used); the block Jacobian is
the dense one's diagonal; the 3D mobility is symmetric, zero on the wall and the matrix of
the product; the scene picks the planar problem unless it needs 3D; and the 3D problem on
a planar scene reproduces the planar trajectory to round-off with every native method.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stokesfil import observables, problem
from stokesfil.errors import ParameterError
from stokesfil.integrators import integrate, registry
from stokesfil.model import filament3d as f3
from stokesfil.model.forces import planar_forces_jacobian
from stokesfil.model.scene import pair_scene, scene_to_json, single_scene
from stokesfil.model.system import PlanarSystem

STIFFNESS = 5000.0
AXIS = np.array([0.0, 1.0, 0.0])


def bent_nodes(n: int, seed: int, out_of_plane: float = 0.3, base=(0.1, 0.2, 0.0)):
    """Nodes (N + 1, 3) of a bent, stretched filament leaving the plane by up to
    ``out_of_plane`` rad per segment."""
    rng = np.random.default_rng(seed)
    ang = np.cumsum(rng.uniform(-0.4, 0.4, n))
    lean = np.cumsum(rng.uniform(-out_of_plane, out_of_plane, n))
    d = np.stack([np.sin(ang) * np.cos(lean), np.sin(lean), np.cos(ang) * np.cos(lean)], 1)
    d *= (1.0 + rng.uniform(-0.02, 0.02, (n, 1))) / n
    return np.vstack([base, np.asarray(base) + np.cumsum(d, axis=0)])


def forces_and_jacobian(nodes, alpha=1.0, mb=2.0, axis=AXIS):
    n = nodes.shape[0] - 1
    work = f3.make_work_3d(f3.Filament3DSystem(1, n, *([None] * 13)))
    forces, jac = np.zeros((n, 3)), np.zeros((3 * n, 3 * n))
    f3.forces_jacobian_3d(np.ascontiguousarray(nodes), alpha, mb, axis, STIFFNESS, 1.0 / n,
                          work, forces, jac)
    return forces, jac, work


def forces_only(nodes, alpha=1.0, mb=2.0, axis=AXIS):
    n = nodes.shape[0] - 1
    work = f3.make_work_3d(f3.Filament3DSystem(1, n, *([None] * 13)))
    out = np.zeros((n, 3))
    f3.forces_3d(np.ascontiguousarray(nodes), alpha, mb, axis, STIFFNESS, 1.0 / n, work, out)
    return out, work


def test_planar_state_gives_the_planar_forces_and_jacobian():
    nodes = bent_nodes(9, seed=3, out_of_plane=0.0, base=(0.1, 0.0, 0.0))
    assert np.all(nodes[:, 1] == 0.0)
    forces, jac, _ = forces_and_jacobian(nodes, alpha=-1.0)
    xz = np.ascontiguousarray(nodes[:, [0, 2]])
    f2, j2 = np.zeros((9, 2)), np.zeros((18, 18))
    planar_forces_jacobian(xz, -1.0, 2.0, STIFFNESS, 1.0 / 9, f2, j2)
    scale = np.abs(f2).max()
    assert np.all(forces[:, 1] == 0.0)  # exactly: nothing leaves the plane
    assert np.abs(forces[:, [0, 2]] - f2).max() <= 1e-13 * scale
    keep = np.array([[3 * i, 3 * i + 2] for i in range(9)]).ravel()
    assert np.abs(jac[np.ix_(keep, keep)] - j2).max() <= 1e-13 * np.abs(j2).max()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_moment_balance_above_the_base_and_twist_left_at_the_base(seed):
    nodes = bent_nodes(8, seed)
    f, work = forces_only(nodes)
    moments = work.moment.copy()
    scale = np.abs(moments).max()
    for j in range(8):
        lever = nodes[j + 1:] - nodes[j]
        balance = moments[j] - np.cross(lever, f[j:]).sum(axis=0)
        t = (nodes[j + 1] - nodes[j]) / np.linalg.norm(nodes[j + 1] - nodes[j])
        if j == 0:  # the twist torque the base holds: M_0's part along t_0
            np.testing.assert_allclose(balance, (moments[0] @ t) * t, atol=1e-12 * scale)
            assert abs(moments[0] @ t) > 1e-2 * scale  # the check is not vacuous
            # M_0 = alpha M_b (a - (a . u) u / |u|^2), u = (3 t_0 - t_1) / 2 (alpha M_b = 2)
            t1 = (nodes[2] - nodes[1]) / np.linalg.norm(nodes[2] - nodes[1])
            u = 1.5 * t - 0.5 * t1
            np.testing.assert_allclose(moments[0], 2.0 * (AXIS - (AXIS @ u) / (u @ u) * u),
                                       atol=1e-14 * scale)
        else:
            assert np.abs(balance).max() <= 1e-12 * scale


def smooth_shape_nodes(n: int, lean: float, bend_out: float, base_moment: float = 2.0):
    """Nodes (N + 1, 3) of a smooth filament (segments of exactly 1 / N along the tangent at
    their midpoints) that meets the continuum end conditions of alpha = +1: free tip (t' =
    t'' = 0 at s = 1) and, at s = 0, the bending moment -t x t' equal to the motor's part
    normal to t(0), i.e. t'(0) = t(0) x M_b e2. Tangent (cos b sin h, sin b, cos b cos h),
    h = 0.4 - M_b (1 - (1 - s)^3) / 3, b = lean + bend_out (s^2 / 2 - 2 s^3 / 3 + s^4 / 4)."""
    s = (np.arange(n) + 0.5) / n
    h = 0.4 - base_moment * (1.0 - (1.0 - s) ** 3) / 3.0
    b = lean + bend_out * (s ** 2 / 2 - 2 * s ** 3 / 3 + s ** 4 / 4)
    t = np.column_stack([np.cos(b) * np.sin(h), np.sin(b), np.cos(b) * np.cos(h)])
    return np.vstack([[0.0, 0.0, 0.1], [0.0, 0.0, 0.1] + np.cumsum(t, axis=0) / n])


@pytest.mark.parametrize(("lean", "bend_out"), [(0.0, 0.0), (0.3, 0.0), (0.3, 3.0)],
                         ids=["planar", "leaning", "bent-out"])
def test_force_on_the_first_node_is_a_density_on_a_smooth_shape(lean, bend_out):
    """On a smooth shape that meets the end conditions, the force on node 1 is a force
    density times its weight 1 / N: it falls at order 1 in N (N = 40 .. 320, measured
    0.94 .. 0.99 on all three shapes; N |f_1| tends to 7.7, 8.7, 17.2). With the motor
    projected normal to t_0 (the tangent at s = ds / 2) instead of the base tangent
    (3 t_0 - t_1) / 2, the leaning shapes kept an O(1) force on node 1 (orders -1.2 .. -0.05,
    N |f_1| growing like N), an O(ds) error of the bending moment at s = 0 that made the 3D
    problem converge at first order in N off the plane (docs/model.md §10)."""
    first = [np.linalg.norm(forces_only(smooth_shape_nodes(n, lean, bend_out))[0][0])
             for n in (40, 80, 160, 320)]
    orders = np.log2(np.array(first[:-1]) / np.array(first[1:]))
    assert np.all(np.abs(orders - 1.0) < 0.1), orders


@pytest.mark.parametrize("nodes", [bent_nodes(7, 4), bent_nodes(5, 5, out_of_plane=0.8),
                                   np.outer(np.arange(7) / 6, [0.3, 0.1, math.sqrt(0.9)])],
                         ids=["bent", "strongly-bent", "straight"])
def test_force_jacobian_matches_central_differences(nodes):
    n = nodes.shape[0] - 1
    _, jac, _ = forces_and_jacobian(nodes)
    h = 1e-6
    fd = np.zeros_like(jac)
    for m in range(1, n + 1):
        for c in range(3):
            plus, minus = nodes.copy(), nodes.copy()
            plus[m, c] += h
            minus[m, c] -= h
            fd[:, 3 * (m - 1) + c] = ((forces_only(plus)[0] - forces_only(minus)[0])
                                      / (2 * h)).ravel()
    assert np.abs(jac - fd).max() <= 1e-8 * np.abs(jac).max()


def two_leaning_filaments():
    scene = pair_scene(0.7, 0.3, 2.0, n_segments=6)
    fils = (replace(scene.filaments[0], lean=0.2), replace(scene.filaments[1], lean=-0.1))
    return replace(scene, filaments=fils)


def test_block_jacobian_is_the_dense_diagonal_and_rhs_agrees():
    scene = two_leaning_filaments()
    system = scene.system()
    assert isinstance(system, f3.Filament3DSystem)
    y, alpha = scene.initial_state()
    work = problem.make_work(system)
    n = y.size
    f_dense, dense = np.empty(n), np.empty((n, n))
    f3.rhs_and_jacobian_3d(system, work, alpha, y, f_dense, dense)
    f_block, block = np.empty(n), np.zeros((n, n))
    blocks = f3.filament_blocks_3d(system)
    f3.rhs_and_block_jacobian_3d(system, work, alpha, y, blocks, f_block, block)
    f_rhs = np.empty(n)
    f3.rhs_3d(system, work, alpha, y, f_rhs)
    scale = np.abs(f_rhs).max()
    assert np.abs(f_dense - f_rhs).max() <= 1e-12 * scale
    assert np.abs(f_block - f_rhs).max() <= 1e-12 * scale
    for k in range(2):
        sl = slice(blocks[k], blocks[k + 1])
        own = f3.mobility_3d(system._replace(n_filaments=1, base=system.base[k:k + 1]),
                             y[sl]) @ work.jac_forces[k]
        np.testing.assert_allclose(block[sl, sl], own, atol=1e-12 * np.abs(own).max())
    # A = M J_f: the full RHS's Jacobian with the mobility frozen
    mob = f3.mobility_3d(system, y)
    jf = np.zeros((n, n))
    for k in range(2):
        jf[blocks[k]:blocks[k + 1], blocks[k]:blocks[k + 1]] = work.jac_forces[k]
    assert np.abs(dense - mob @ jf).max() <= 1e-12 * np.abs(dense).max()


def test_3d_mobility_symmetric_zero_on_the_wall_and_the_product_matrix():
    scene = two_leaning_filaments()
    system = scene.system()
    y, alpha = scene.initial_state()
    mob = f3.mobility_3d(system, y)
    assert np.array_equal(mob, mob.T)
    assert np.linalg.eigvalsh(mob).min() > 0.0
    work = problem.make_work(system)
    u = np.empty(y.size)
    f3.rhs_3d(system, work, alpha, y, u)
    assert np.abs(mob @ work.forces.ravel() - u).max() <= 1e-12 * np.abs(u).max()
    on_wall = y.reshape(-1, 3).copy()
    on_wall[0, 2] = 0.0  # a node on the wall is moved by no force
    assert np.abs(f3.mobility_3d(system, on_wall.ravel())[:3]).max() <= 1e-15 * mob.max()


def test_scene_picks_planar_unless_it_needs_3d():
    planar = pair_scene(0.7, 0.3, 2.0, n_segments=6)
    assert isinstance(planar.system(), PlanarSystem) and planar.dim == 2
    forced = replace(planar, dimensions=3)
    assert isinstance(forced.system(), f3.Filament3DSystem) and forced.dof == 36
    leaning = single_scene(2.0, lean=0.01)
    assert leaning.dim == 3 and isinstance(leaning.system(), f3.Filament3DSystem)
    rotated = single_scene(2.0, drive_axis=(1.0, 1.0, 0.0))
    assert rotated.dim == 3
    assert single_scene(2.0, drive_axis=(0.0, 3.0, 0.0)).dim == 2  # e2, not normalized
    # the switch reads arcsin(t_0 . b), b = a x e3: today's theta_b in the plane
    y, alpha = forced.initial_state()
    g2, g3 = np.empty(2), np.empty(2)
    problem.switch_functions(planar.system(), alpha, planar.initial_state()[0], g2)
    problem.switch_functions(forced.system(), alpha, y, g3)
    np.testing.assert_allclose(g3, g2, atol=1e-15)
    # the planar scene's key is the one it had before the 3D fields
    assert "lean" not in scene_to_json(planar) and "dimensions" not in scene_to_json(planar)


@pytest.mark.parametrize("make, pattern", [
    (lambda: replace(single_scene(1.0, lean=0.1), dimensions=2), "needs 3D"),
    (lambda: single_scene(1.0, lean=0.1, stokeslets="midpoints"), "3D filament problem"),
    (lambda: single_scene(1.0, drive_axis=(0.0, 0.0, 1.0)), "drive axis"),
    (lambda: single_scene(1.0, lean=2.0), "lean"),
    (lambda: replace(single_scene(1.0), dimensions=4), "dimensions"),
])
def test_bad_3d_scenes_are_refused_in_one_line(make, pattern):
    with pytest.raises(ParameterError, match=pattern) as info:
        make().system()
    assert "\n" not in str(info.value)


NATIVE = [name for name in registry.names() if registry.get(name).info.kind == "native"]


@pytest.mark.parametrize("method", [
    pytest.param(name, marks=() if name == "bdf" else pytest.mark.slow) for name in NATIVE])
def test_3d_problem_reproduces_the_planar_trajectory(method):
    """The same scene on both problems, through one switch (T = 0.2 at M_b = 2, N = 8).
    The adaptive methods' RMS error norm counts the 3D state's N zero y-entries, so the
    planar tolerances are matched by rtol, atol x sqrt(2/3) (docs/model.md §10)."""
    scene = single_scene(2.0, n_segments=8)
    info = registry.get(method).info
    tol = {} if not info.adaptive else {"rtol": 1e-5, "atol": 1e-5}
    tol3 = {k: v * math.sqrt(2.0 / 3.0) for k, v in tol.items()}
    dt = {} if info.adaptive else {"dt": 2e-4 if info.treatment != "explicit" else 1e-5}
    planar = integrate(scene, method, 0.2, **tol, **dt)
    spatial = integrate(replace(scene, dimensions=3), method, 0.2, **tol3, **dt)
    assert planar.event_t.size >= 1
    y2 = planar.y_end.reshape(-1, 2)
    y3 = spatial.y_end.reshape(-1, 3)
    assert np.all(y3[:, 1] == 0.0)
    assert np.abs(y3[:, [0, 2]] - y2).max() <= 1e-11
    np.testing.assert_allclose(spatial.event_t, planar.event_t, rtol=0, atol=1e-11)
    assert spatial.stats["steps"] == planar.stats["steps"]
    np.testing.assert_allclose(observables.base_angles(spatial), observables.base_angles(planar),
                               atol=1e-11)
    assert observables.length_error_max(spatial) == pytest.approx(
        observables.length_error_max(planar), abs=1e-9)


def test_slender_3d_on_a_planar_state_is_the_planar_slender_problem():
    """RHS, A = M J_f and the switch of rft and sbt in 3D equal the planar ones in the
    plane (y-components zero), and out of the plane the block Jacobian's diagonal blocks
    are the dense A's.

    The formulas are checked uncompiled (NUMBA_DISABLE_JIT, in a child process: about a
    second): compiling the 3D slender-body problem costs about 10 s of the default run, and
    its compiled loop is run by ``convergence_N_sbt_3d`` (``stokesfil verify --full``) and
    by the slow ``test_slender_3d_reproduces_the_planar_slender_trajectory``."""
    child = ("import sys; sys.path.insert(0, sys.argv[1])\n"
             "import test_filament3d as t\n"
             "for model in ('sbt', 'rft'):\n"
             "    t.check_slender_3d_on_a_planar_state(model)\n"
             "print('checked')\n")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run([sys.executable, "-c", child, str(Path(__file__).parent)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "checked"


def check_slender_3d_on_a_planar_state(model: str) -> None:
    """The assertions of the test above for one slender model (rft or sbt)."""
    coupled = model == "sbt"
    scene = pair_scene(0.7, 0.3, 2.0, n_segments=7, hydrodynamics=model, coupled=coupled)
    planar, spatial = scene.system(), replace(scene, dimensions=3).system()
    assert type(spatial).__name__ == "Slender3DSystem"
    y2, alpha = scene.initial_state()
    y3, _ = replace(scene, dimensions=3).initial_state()
    fns2, fns3 = problem.functions_of(planar), problem.functions_of(spatial)
    n2, n3 = y2.size, y3.size
    f2, a2 = np.empty(n2), np.empty((n2, n2))
    f3_, a3 = np.empty(n3), np.empty((n3, n3))
    fns2.rhs_and_jacobian(planar, fns2.make_work(planar), alpha, y2, f2, a2)
    work3 = fns3.make_work(spatial)
    fns3.rhs_and_jacobian(spatial, work3, alpha, y3, f3_, a3)
    xz = np.array([[3 * i, 3 * i + 2] for i in range(n2 // 2)]).ravel()
    assert np.all(f3_[1::3] == 0.0)
    assert np.abs(f3_[xz] - f2).max() <= 1e-12 * np.abs(f2).max()
    assert np.abs(a3[np.ix_(xz, xz)] - a2).max() <= 1e-12 * np.abs(a2).max()
    g2, g3 = np.empty(2), np.empty(2)
    fns2.switch_functions(planar, alpha, y2, g2)
    fns3.switch_functions(spatial, alpha, y3, g3)
    np.testing.assert_allclose(g3, g2, atol=1e-14)
    # out of the plane: the block Jacobian's diagonal blocks are the dense A's
    leaning = replace(scene, filaments=tuple(replace(f, lean=0.2) for f in scene.filaments))
    system = leaning.system()
    y, alpha = leaning.initial_state()
    work = fns3.make_work(system)
    f_d, dense = np.empty(y.size), np.empty((y.size, y.size))
    fns3.rhs_and_jacobian(system, work, alpha, y, f_d, dense)
    f_b, block = np.empty(y.size), np.zeros((y.size, y.size))
    blocks = problem.jacobian_blocks(system, y.size)
    fns3.rhs_and_block_jacobian(system, work, alpha, y, blocks, f_b, block)
    assert np.abs(f_b - f_d).max() <= 1e-12 * np.abs(f_d).max()
    for k in range(2):
        sl = slice(blocks[k], blocks[k + 1])
        assert np.abs(block[sl, sl] - dense[sl, sl]).max() <= 1e-12 * np.abs(dense).max()


@pytest.mark.slow
@pytest.mark.parametrize("model", ["sbt", "rft"])
def test_slender_3d_reproduces_the_planar_slender_trajectory(model):
    scene = single_scene(2.0, n_segments=8, hydrodynamics=model)
    c = math.sqrt(2.0 / 3.0)
    planar = integrate(scene, "bdf", 0.3, rtol=1e-5, atol=1e-5)
    spatial = integrate(replace(scene, dimensions=3), "bdf", 0.3, rtol=1e-5 * c, atol=1e-5 * c)
    assert planar.event_t.size >= 1
    y3 = spatial.y_end.reshape(-1, 3)
    assert np.abs(y3[:, [0, 2]] - planar.y_end.reshape(-1, 2)).max() <= 1e-11
    assert spatial.stats["steps"] == planar.stats["steps"]


def test_scene_file_reads_lean_and_dimensions(tmp_path):
    from stokesfil.model.scene import load_scene_file, scene_from_json

    path = tmp_path / "lean.toml"
    path.write_text("[scene]\nN = 8\n\n[[filament]]\nMb = 2.0\nlean = 0.01\n")
    scene, _ = load_scene_file(path)
    assert scene.dim == 3 and scene.filaments[0].lean == 0.01
    again = scene_from_json(scene_to_json(scene))  # the key round-trips
    assert again.filaments[0].lean == 0.01 and again.dim == 3
    assert scene_to_json(again) == scene_to_json(scene)
    path.write_text("[scene]\nN = 8\ndimensions = 3\n\n[[filament]]\nMb = 2.0\n")
    assert load_scene_file(path)[0].dim == 3
    path.write_text("[scene]\ndimensions = 5\n\n[[filament]]\n")
    with pytest.raises(ParameterError, match="dimensions"):
        load_scene_file(path)
