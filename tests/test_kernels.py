"""Regularized Stokeslet / Blakelet kernels and mobility assembly (docs/model.md §4).

Oracles (the properties of the Ainley et al. 2008 / Smith 2009 image system, docs/model.md §4):

* the wall velocity vanishes exactly, for sources at any height including h < eps;
* reciprocity S(x, y) = S(y, x)^T;
* the flow is divergence free (finite-difference level, and the residual is shown to be FD
  truncation error by its O(step^2) decay);
* O(eps^2) convergence to the singular Blake (1971) tensor, implemented here independently
  from its derivative form;
* self-mobility 1/(4 pi eps), and the wall corrections -3/(32 pi h), -3/(16 pi h) with the
  exact O(eps^2/h^3) remainder derived below.

Sign sensitivity: flipping the sign of any single term of the image system (image
Stokeslet, blob term, potential dipole, Stokes doublet, rotlet) in either the 3D or the
planar kernel makes ``test_velocity_vanishes_on_wall`` and ``test_reciprocity`` fail (checked
by hand on a patched copy of the kernels; the rotlet is the term a divergence or Blake-limit
test alone would miss: flipping its sign leaves div u = 0). The self-mobility remainder test
also catches the rotlet and the blob sign.

Tolerances are relative to the magnitude of the free-space regularized Stokeslet at the same
pair (the size of the terms that the image system cancels), so they hold near the wall too,
where the Blakelet itself is a small residue of cancellation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stokesfil.kernels import (
    mobility_matrix,
    planar_mobility_product,
    regularized_blakelet,
    regularized_stokeslet,
)
from stokesfil.kernels.blakelet import blakelet_pair_planar, stokeslet_pair_planar
from stokesfil.kernels.mobility import pair_coupling, pair_kernel
from stokesfil.studies.convergence import observed_order

# --- strategies ---------------------------------------------------------------------------

eps_values = st.floats(0.005, 0.2)
# heights spread log-uniformly from 1e-3 eps (deep inside the blob, near the wall) to 30 eps
log_height_factor = st.floats(-3.0, 1.5).map(lambda u: 10.0**u)
horizontal = st.floats(-1.0, 1.0)


@st.composite
def point_above_wall(draw, eps: float) -> np.ndarray:
    """A 3D point (x, y, z) with 1e-3 eps <= z <= 30 eps."""
    return np.array([draw(horizontal), draw(horizontal), eps * draw(log_height_factor)])


@st.composite
def eps_and_two_points(draw) -> tuple[float, np.ndarray, np.ndarray]:
    eps = draw(eps_values)
    return eps, draw(point_above_wall(eps)), draw(point_above_wall(eps))


def kernel_scale(x: np.ndarray, y: np.ndarray, eps: float) -> float:
    """max |S_free(x, y)|: the magnitude of the primary regularized Stokeslet at the pair."""
    return float(np.abs(regularized_stokeslet(x, y, eps)).max())


def first_bracket(x: np.ndarray, y: np.ndarray, eps: float) -> np.ndarray:
    """[d_ij (r^2 + 2 eps^2) + r_i r_j] / (8 pi r_eps^3), the free-space regularized Stokeslet."""
    r = np.asarray(x, dtype=float) - np.asarray(y, dtype=float)
    rsq = r @ r
    r_eps = math.sqrt(rsq + eps * eps)
    return (np.eye(3) * (rsq + 2 * eps * eps) + np.outer(r, r)) / (8 * math.pi * r_eps**3)


def singular_blake(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Blake (1971) tensor, mu = 1, written independently of the package from its form

        8 pi S_ij = G_ij(r) - G_ij(R)
                    + 2 h D_jk d/dR_k [ h R_i / |R|^3 - (d_i3 / |R| + R_i R_3 / |R|^3) ],

    G_ij(r) = d_ij / |r| + r_i r_j / |r|^3, r = x - y, R = x - y*, y* = (y1, y2, -h),
    D = diag(1, 1, -1); the R_k-derivative is taken term by term.
    """
    h = y[2]
    r = x - y
    R = x - np.array([y[0], y[1], -h])
    rn = np.linalg.norm(r)
    Rn = np.linalg.norm(R)
    eye = np.eye(3)
    tensor = (eye / rn + np.outer(r, r) / rn**3) - (eye / Rn + np.outer(R, R) / Rn**3)
    # dbracket[i, k] = d/dR_k [h R_i/|R|^3 - d_i3/|R| - R_i R_3/|R|^3]
    dbracket = np.empty((3, 3))
    for i in range(3):
        for k in range(3):
            dik, di3, dk3 = float(i == k), float(i == 2), float(k == 2)
            dbracket[i, k] = (
                h * (dik / Rn**3 - 3 * R[i] * R[k] / Rn**5)
                + di3 * R[k] / Rn**3
                - (dik * R[2] + R[i] * dk3) / Rn**3
                + 3 * R[i] * R[2] * R[k] / Rn**5
            )
    wall_diag = np.array([1.0, 1.0, -1.0])
    tensor += 2 * h * dbracket * wall_diag[None, :]  # column j picks k = j with D_jj
    return tensor / (8 * math.pi)


def straight_filament(n_nodes: int, ds: float, tilt: float, base_x: float = 0.0) -> np.ndarray:
    """Free nodes s = ds, 2 ds, ..., n ds of a straight filament tilted from the normal, (n, 2)."""
    s = ds * np.arange(1, n_nodes + 1)
    return np.stack([base_x + s * math.sin(tilt), s * math.cos(tilt)], axis=1)


# --- wall, reciprocity, divergence --------------------------------------------------------


@given(eps_and_two_points())
def test_velocity_vanishes_on_wall(case):
    """u = 0 on z = 0 for any source, including h << eps (exact; ~1e-16 in floating point)."""
    eps, source, target = case
    target = target.copy()
    target[2] = 0.0
    wall_tensor = regularized_blakelet(target, source, eps)
    assert np.abs(wall_tensor).max() <= 1e-14 * kernel_scale(target, source, eps)


@given(eps_and_two_points())
def test_planar_velocity_vanishes_on_wall(case):
    """The hand-expanded planar kernel also vanishes on the wall."""
    eps, source, target = case
    block = np.array(blakelet_pair_planar(target[0], 0.0, source[0], source[2], eps))
    scale = kernel_scale(np.array([target[0], 0.0, 0.0]), np.array([source[0], 0.0, source[2]]),
                         eps)
    assert np.abs(block).max() <= 1e-14 * scale


def test_base_node_on_wall_has_zero_mobility_row():
    """A node on the wall (a filament's base) neither moves nor is moved: its row is zero."""
    ds = 0.05
    nodes = np.vstack([[0.0, 0.0], straight_filament(20, ds, 0.4)])
    mob = mobility_matrix(nodes, ds)
    assert np.abs(mob[:2]).max() <= 1e-14 * np.abs(mob).max()
    assert np.abs(mob[:, :2]).max() <= 1e-14 * np.abs(mob).max()


@given(eps_and_two_points())
def test_reciprocity(case):
    """S(x, y) = S(y, x)^T to 1e-13 relative (exact in exact arithmetic; ~1e-15 observed)."""
    eps, x, y = case
    forward = regularized_blakelet(x, y, eps)
    backward = regularized_blakelet(y, x, eps)
    assert np.abs(forward - backward.T).max() <= 1e-13 * kernel_scale(x, y, eps)


@given(eps_and_two_points())
def test_planar_reciprocity(case):
    eps, x, y = case
    fwd = np.array(blakelet_pair_planar(x[0], x[2], y[0], y[2], eps)).reshape(2, 2)
    bwd = np.array(blakelet_pair_planar(y[0], y[2], x[0], x[2], eps)).reshape(2, 2)
    scale = kernel_scale(x, y, eps)
    assert np.abs(fwd - bwd.T).max() <= 1e-13 * scale


def divergence_fd(x: np.ndarray, y: np.ndarray, eps: float, step: float) -> np.ndarray:
    """Central-difference div_x of each column of S(x, y): d S_ij / d x_i, shape (3,)."""
    div = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = step
        div += (regularized_blakelet(x + e, y, eps)[i] - regularized_blakelet(x - e, y, eps)[i]) \
            / (2 * step)
    return div


@given(eps_and_two_points())
def test_divergence_free(case):
    """div u = 0 up to FD error: small, and shrinking at least 30x per tenfold smaller step.

    Steps are relative to the local length L = sqrt(|x - y|^2 + eps^2); divergences are
    scaled by |S| / L, the size of a velocity gradient.
    """
    eps, target, source = case
    target = target.copy()
    target[2] = max(target[2], 0.1 * eps)
    length = math.sqrt(float(np.sum((target - source) ** 2)) + eps * eps)
    grad_scale = kernel_scale(target, source, eps) / length
    coarse = np.abs(divergence_fd(target, source, eps, 1e-2 * length)).max() / grad_scale
    fine = np.abs(divergence_fd(target, source, eps, 1e-3 * length)).max() / grad_scale
    assert fine <= 1e-5
    assert fine <= coarse / 30 + 1e-10  # 1e-10: round-off floor of the fine difference


def test_divergence_residual_is_second_order_fd_error():
    """At a fixed pair the divergence residual falls as step^2: it is FD truncation error."""
    eps = 0.05
    target = np.array([0.07, -0.03, 0.04])
    source = np.array([0.0, 0.0, 0.03])
    steps = [2e-3, 1e-3, 5e-4, 2.5e-4]
    residuals = [np.abs(divergence_fd(target, source, eps, h)).max() for h in steps]
    order = observed_order(steps, residuals)
    assert all(abs(p - 2) < 0.1 for p in order["local"]), order


# --- limits and self-mobility -------------------------------------------------------------


def test_blake_oracle_is_a_wall_flow():
    """The oracle itself vanishes on the wall and is reciprocal (so it is the Blake tensor)."""
    source = np.array([0.1, -0.2, 0.3])
    wall_point = np.array([0.5, 0.25, 0.0])
    assert np.abs(singular_blake(wall_point, source)).max() < 1e-15
    x = np.array([0.3, 0.1, 0.5])
    asym = singular_blake(x, source) - singular_blake(source, x).T
    assert np.abs(asym).max() < 1e-14


@pytest.mark.parametrize(
    "target, source",
    [((0.3, 0.1, 0.5), (0.0, 0.0, 0.4)), ((0.5, 0.0, 0.9), (0.1, 0.0, 0.2))],
)
def test_converges_to_singular_blake_at_second_order(target, source):
    """|S_eps - S_Blake| = O(eps^2) at a fixed pair (error ratios 3.88, 3.97, 3.99 per
    halving of eps in an independent numpy check)."""
    x, y = np.array(target), np.array(source)
    blake = singular_blake(x, y)
    eps_list = [0.1, 0.05, 0.025, 0.0125]
    errors = [np.abs(regularized_blakelet(x, y, e) - blake).max() for e in eps_list]
    order = observed_order(eps_list, errors)
    assert abs(order["slope"] - 2) < 0.1, order
    assert all(abs(p - 2) < 0.1 for p in order["local"]), order


@pytest.mark.parametrize("eps", [0.01, 0.05, 0.2])
def test_free_space_self_mobility(eps):
    """S_free(x, x) = I / (4 pi eps) exactly; far from the wall the Blakelet tends to it."""
    x = np.array([0.3, -0.1, 0.7])
    free = regularized_stokeslet(x, x, eps)
    np.testing.assert_allclose(free, np.eye(3) / (4 * math.pi * eps), rtol=1e-14, atol=0)
    far = np.array([0.0, 0.0, 1e4])
    wall_far = regularized_blakelet(far, far, eps)
    np.testing.assert_allclose(wall_far, np.eye(3) / (4 * math.pi * eps), rtol=0,
                               atol=3.0 / (16 * math.pi * 1e4) * 1.01)


# Exact remainders of the wall corrections (expand each term of docs/model.md §4 at r = 0,
# R = (0, 0, 2h) in eps^2 / h^2): 8 pi S_11 = 2/eps - 3/(4h) + (7/32) eps^2/h^3 + ...,
# 8 pi S_33 = 2/eps - 3/(2h) + (5/16) eps^2/h^3 + ...  (a numpy check gives 0.0087 = 7/(256 pi)).
PARALLEL_REMAINDER = 7.0 / (256.0 * math.pi)
NORMAL_REMAINDER = 5.0 / (128.0 * math.pi)


@pytest.mark.parametrize("eps", [0.02, 0.05])
@pytest.mark.parametrize("height_ratio", [30.0, 100.0, 300.0])
def test_wall_corrections_to_self_mobility(eps, height_ratio):
    """M_par = 1/(4 pi eps) - 3/(32 pi h) + c_par eps^2/h^3 and M_perp with -3/(16 pi h).

    The O(eps^2/h^3) remainder matches its exact coefficient to 1% (the next term is a
    relative eps^2/h^2 smaller). Flipping the rotlet or the blob sign changes c_par by O(1).
    """
    h = height_ratio * eps
    x = np.array([0.2, 0.0, h])
    mob = regularized_blakelet(x, x, eps)
    free = 1.0 / (4 * math.pi * eps)
    remainder_scale = eps**2 / h**3
    parallel = (mob[0, 0] - (free - 3.0 / (32 * math.pi * h))) / remainder_scale
    normal = (mob[2, 2] - (free - 3.0 / (16 * math.pi * h))) / remainder_scale
    assert parallel == pytest.approx(PARALLEL_REMAINDER, rel=1e-2)
    assert normal == pytest.approx(NORMAL_REMAINDER, rel=1e-2)
    assert mob[1, 1] == pytest.approx(mob[0, 0], rel=1e-14)  # isotropic along the wall
    assert np.abs(mob[0, 2]) <= 1e-15 * free  # no parallel-normal coupling for a single node


# --- free space, planar block, products ---------------------------------------------------


@given(eps_and_two_points())
def test_free_space_kernel_is_first_bracket(case):
    eps, x, y = case
    np.testing.assert_allclose(regularized_stokeslet(x, y, eps), first_bracket(x, y, eps),
                               rtol=0, atol=1e-14 * kernel_scale(x, y, eps))
    block = np.array(stokeslet_pair_planar(x[0], x[2], y[0], y[2], eps)).reshape(2, 2)
    in_plane = first_bracket(np.array([x[0], 0, x[2]]), np.array([y[0], 0, y[2]]), eps)
    np.testing.assert_allclose(block, in_plane[np.ix_([0, 2], [0, 2])], rtol=0,
                               atol=1e-14 * np.abs(in_plane).max())


@given(eps_and_two_points())
def test_planar_block_is_xz_block_of_3d_kernel(case):
    """For points in the plane y = 0 the 3D Blakelet decouples; its x-z block is the planar one."""
    eps, x, y = case
    x = np.array([x[0], 0.0, x[2]])
    y = np.array([y[0], 0.0, y[2]])
    full = regularized_blakelet(x, y, eps)
    block = np.array(blakelet_pair_planar(x[0], x[2], y[0], y[2], eps)).reshape(2, 2)
    scale = kernel_scale(x, y, eps)
    xz = np.ix_([0, 2], [0, 2])
    assert np.abs(block - full[xz]).max() <= 1e-13 * scale
    assert np.abs(full[1, [0, 2]]).max() <= 1e-15 * scale
    assert np.abs(full[[0, 2], 1]).max() <= 1e-15 * scale


@st.composite
def planar_cloud(draw, min_nodes: int = 2, max_nodes: int = 12):
    """(eps, positions (P, 2) above the wall, forces (P, 2))."""
    eps = draw(eps_values)
    n = draw(st.integers(min_nodes, max_nodes))
    xs = draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n))
    zs = draw(st.lists(log_height_factor, min_size=n, max_size=n))
    fs = draw(st.lists(st.floats(-10.0, 10.0), min_size=2 * n, max_size=2 * n))
    pos = np.column_stack([xs, eps * np.array(zs)])
    return eps, pos, np.array(fs).reshape(n, 2)


@pytest.mark.parametrize("wall", [True, False])
@given(cloud=planar_cloud())
def test_planar_mobility_matrix_is_xz_block_of_3d_matrix(wall, cloud):
    eps, pos, _ = cloud
    planar = mobility_matrix(pos, eps, wall=wall)
    pos3 = np.column_stack([pos[:, 0], np.zeros(len(pos)), pos[:, 1]])
    full = mobility_matrix(pos3, eps, wall=wall)
    keep = np.sort(np.concatenate([3 * np.arange(len(pos)), 3 * np.arange(len(pos)) + 2]))
    scale = np.abs(mobility_matrix(pos, eps, wall=False)).max()  # free-space magnitude
    assert np.abs(planar - full[np.ix_(keep, keep)]).max() <= 1e-13 * scale


def _product(wall, pos, force, eps, group, coupled):
    out = np.empty_like(force)
    planar_mobility_product(pair_kernel(wall), pair_coupling(coupled),
                            np.ascontiguousarray(pos), np.ascontiguousarray(force), eps,
                            group, out)
    return out


@pytest.mark.parametrize("wall", [True, False])
@given(cloud=planar_cloud(), a=st.floats(-3, 3), b=st.floats(-3, 3))
def test_mobility_product_is_linear_in_force(wall, cloud, a, b):
    eps, pos, f1 = cloud
    f2 = np.roll(f1, 1, axis=0) - 0.5 * f1[::-1]
    n = len(pos)
    combined = _product(wall, pos, a * f1 + b * f2, eps, n, True)
    separate = a * _product(wall, pos, f1, eps, n, True) + b * _product(wall, pos, f2, eps, n,
                                                                         True)
    # |S| <= 1/(4 pi eps) for every pair; n pairs feed each node
    scale = n * (abs(a) * np.abs(f1).max() + abs(b) * np.abs(f2).max() + 1e-300) / eps
    assert np.abs(combined - separate).max() <= 1e-13 * scale


@st.composite
def grouped_cloud(draw):
    """(eps, positions, forces, nodes per group) with a whole number of groups."""
    group = draw(st.integers(1, 5))
    n_groups = draw(st.integers(1, 3))
    eps, pos, force = draw(planar_cloud(min_nodes=group * n_groups,
                                        max_nodes=group * n_groups))
    return eps, pos, force, group


@pytest.mark.parametrize("wall", [True, False])
@pytest.mark.parametrize("coupled", [True, False])
@given(cloud=grouped_cloud())
def test_mobility_product_equals_dense_matrix(wall, coupled, cloud):
    """planar_mobility_product == mobility_matrix @ f for coupled and uncoupled groups."""
    eps, pos, force, group = cloud
    n = len(pos)
    dense = mobility_matrix(pos, eps, wall=wall, nodes_per_group=group, coupled=coupled)
    product = _product(wall, pos, force, eps, group, coupled)
    expected = (dense @ force.ravel()).reshape(-1, 2)
    scale = np.abs(mobility_matrix(pos, eps, wall=False)).max() * np.abs(force).sum() + 1e-300
    assert np.abs(product - expected).max() <= 1e-13 * scale
    if not coupled:
        # no interaction between groups: the dense matrix is block diagonal and the product
        # equals each group on its own
        for start in range(0, n, group):
            cols = slice(2 * start, 2 * (start + group))
            off = np.delete(dense[cols], np.s_[2 * start:2 * (start + group)], axis=1)
            assert not np.any(off)
            alone = _product(wall, pos[start:start + group], force[start:start + group], eps,
                             group, True)
            assert np.abs(product[start:start + group] - alone).max() <= 1e-13 * scale


# --- positive definiteness for filament geometries ----------------------------------------

N_SEGMENTS = 20
DS = 1.0 / N_SEGMENTS


def _check_spd(mob: np.ndarray, max_condition: float) -> None:
    np.testing.assert_array_equal(mob, mob.T)
    eig = np.linalg.eigvalsh(mob)
    assert eig[0] > 0, f"lambda_min = {eig[0]:.3g}"
    assert eig[-1] / eig[0] < max_condition, f"cond = {eig[-1] / eig[0]:.3g}"


@pytest.mark.parametrize("tilt", [-1.4, -0.7, 0.0, 0.3, 0.7, 1.0, 1.2, 1.4])
@pytest.mark.parametrize("eps_over_ds", [0.5, 1.0, 2.0])
def test_single_filament_mobility_is_spd(tilt, eps_over_ds):
    """N = 20 nodes of a tilted filament (PD in every filament geometry tried; cond 59 / 889 /
    2.2e4 at the largest tilt for eps/ds = 0.5 / 1 / 2). Bounds leave a factor ~5-10."""
    nodes = straight_filament(N_SEGMENTS, DS, tilt)
    max_condition = {0.5: 1e3, 1.0: 1e4, 2.0: 2e5}[eps_over_ds]
    _check_spd(mobility_matrix(nodes, eps_over_ds * DS), max_condition)


@pytest.mark.parametrize("separation", [0.5, 0.8, 1.1, 1.5])
@pytest.mark.parametrize("tilts", [(0.0, 0.0), (0.6, 0.6), (-0.6, 0.6), (1.4, 1.4),
                                   (-1.2, 1.2), (0.3, -0.1)])
@pytest.mark.parametrize("coupled", [True, False])
def test_filament_pair_mobility_is_spd(separation, tilts, coupled):
    """Two N = 20 filaments at the paper's eps = ds, bases d apart, never crossing."""
    first = straight_filament(N_SEGMENTS, DS, tilts[0])
    second = straight_filament(N_SEGMENTS, DS, tilts[1], base_x=separation)
    mob = mobility_matrix(np.vstack([first, second]), DS, nodes_per_group=N_SEGMENTS,
                          coupled=coupled)
    _check_spd(mob, 1e4)
