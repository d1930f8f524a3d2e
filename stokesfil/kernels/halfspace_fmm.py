"""A fast mobility product for large carpets: the regularized Blakelet product in O(P).

The exact 3D product (:func:`stokesfil.kernels.mobility.mobility_product_3d` with the wall
kernel) sums the regularized Blakelet of docs/model.md §4 over every pair of the P nodes:
P^2 work. This module computes the same velocities u_i = sum_j S(x_i, x_j) f_j as

* a far field of *singular* kernels by fast multipole methods (FMM3D, ``fmm3dpy``: an
  optional dependency, ``pip install fmm3dpy``), with the no-slip wall written as in
  Gimbutas, Greengard & Veerapaneni (J. Fluid Mech. 2015) and stfmmlib3d: the free-space
  Stokeslet of each force, minus the Stokeslet of its mirror force (f1, f2, -f3) at the
  mirror point, plus a Laplace charge and dipole at the mirror point (a Papkovich-Neuber
  correction): one Stokes FMM over 2P sources and one Laplace FMM over P;
* a near field corrected directly: for every pair closer than ``near_radius`` (the image
  of a node is never closer than the node), the regularized Blakelet minus the singular
  half-space kernel the FMMs summed for it (for i = j the FMM omits the direct term, so
  only its images are taken off).

The singular kernel differs from the regularized one by about 2.5 (eps / r)^2 relative at
distance r (reports/carpets/halfspace_fmm.md), so ``near_radius`` sets the regularization
error and ``precision`` the FMMs' error; the error of the whole product against the exact
one is measured there at every carpet size. The product is not used by the time loop: a
scene has at most 64 filaments, where it is slower than the exact product (the report).

Shapes: positions and forces (P, 3) C-contiguous, lengths in l, forces in B / l^2 per node
(whatever the caller's units: the product is linear); mu = 1 as in the exact kernels.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below
from .blakelet import INV_8PI, blakelet_pair_3d

INV_4PI = 2.0 * INV_8PI


@njit(cache=True)
def singular_halfspace_velocity(x, y, f, direct, out):
    """out (3,) = velocity at x (z > 0) of a singular point force f at y (z > 0) above the
    no-slip wall z = 0, mu = 1 (Blake's solution); ``direct`` False leaves out the
    free-space Stokeslet of f itself (what the FMM omits for x = y). Evaluated as the FMMs
    evaluate it: in the mirrored frame z -> -z (fluid below the wall), free-space
    Stokeslets of f and of its mirror force, and a Laplace charge and dipole at the mirror
    point."""
    # mirrored frame: x_t = m x, y_t = m y, f_t = m f, m = diag(1, 1, -1)
    xt0, xt1, xt2 = x[0], x[1], -x[2]
    yt0, yt1, yt2 = y[0], y[1], -y[2]
    ft0, ft1, ft2 = f[0], f[1], -f[2]
    u0 = 0.0
    u1 = 0.0
    u2 = 0.0
    if direct:
        r0, r1, r2 = xt0 - yt0, xt1 - yt1, xt2 - yt2
        d = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        rf = (r0 * ft0 + r1 * ft1 + r2 * ft2) / (d * d * d)
        u0 += 0.5 * (ft0 / d + r0 * rf)
        u1 += 0.5 * (ft1 / d + r1 * rf)
        u2 += 0.5 * (ft2 / d + r2 * rf)
    # the mirror point and force: ys = (y1, y2, -y3_t), fs = (f1, f2, -f3_t)
    fs0, fs1, fs2 = ft0, ft1, -ft2
    R0, R1, R2 = xt0 - yt0, xt1 - yt1, xt2 + yt2
    D = np.sqrt(R0 * R0 + R1 * R1 + R2 * R2)
    iD3 = 1.0 / (D * D * D)
    Rf = R0 * fs0 + R1 * fs1 + R2 * fs2
    u0 -= 0.5 * (fs0 / D + R0 * Rf * iD3)
    u1 -= 0.5 * (fs1 / D + R1 * Rf * iD3)
    u2 -= 0.5 * (fs2 / D + R2 * Rf * iD3)
    # Laplace: a dipole y3_t fs and a charge fs3 at the mirror point; u += x3_t (-grad phi)
    # + e3 phi
    phi = yt2 * Rf * iD3 + fs2 / D
    iD5 = iD3 / (D * D)
    g0 = yt2 * (fs0 * iD3 - 3.0 * R0 * Rf * iD5) - fs2 * R0 * iD3
    g1 = yt2 * (fs1 * iD3 - 3.0 * R1 * Rf * iD5) - fs2 * R1 * iD3
    g2 = yt2 * (fs2 * iD3 - 3.0 * R2 * Rf * iD5) - fs2 * R2 * iD3
    u0 -= xt2 * g0
    u1 -= xt2 * g1
    u2 -= xt2 * g2 - phi
    # back to our frame, with the 1/(4 pi) the stfmmlib3d normalization leaves out
    out[0] = u0 * INV_4PI
    out[1] = u1 * INV_4PI
    out[2] = -u2 * INV_4PI


#: at most this many cells along each axis of the near-pair grid (its memory is their cube)
MAX_CELLS_PER_AXIS = 100


@njit(cache=True)
def near_pairs(pos, radius):
    """(starts (P + 1,), neighbours) of the pairs i, j (i included) closer than radius,
    found with a grid of cubic cells of side max(radius, extent / MAX_CELLS_PER_AXIS) (a
    cell at least the radius wide, so the neighbours are in the 27 cells around):
    neighbours[starts[i]:starts[i + 1]] are node i's, in increasing order."""
    n = pos.shape[0]
    lo0, lo1, lo2 = pos[:, 0].min(), pos[:, 1].min(), pos[:, 2].min()
    extent = max(pos[:, 0].max() - lo0, pos[:, 1].max() - lo1, pos[:, 2].max() - lo2)
    side = max(radius, extent / MAX_CELLS_PER_AXIS)
    n0 = int((pos[:, 0].max() - lo0) / side) + 1
    n1 = int((pos[:, 1].max() - lo1) / side) + 1
    n2 = int((pos[:, 2].max() - lo2) / side) + 1
    cell = np.empty(n, dtype=np.int64)
    for i in range(n):
        c0 = int((pos[i, 0] - lo0) / side)
        c1 = int((pos[i, 1] - lo1) / side)
        c2 = int((pos[i, 2] - lo2) / side)
        cell[i] = (c0 * n1 + c1) * n2 + c2
    order = np.argsort(cell, kind="mergesort")
    n_cells = n0 * n1 * n2
    first = np.full(n_cells + 1, n, dtype=np.int64)
    for k in range(n - 1, -1, -1):
        first[cell[order[k]]] = k
    for c in range(n_cells - 1, -1, -1):
        if first[c] == n:
            first[c] = first[c + 1]
    r2 = radius * radius
    counts = np.zeros(n + 1, dtype=np.int64)
    for phase in range(2):  # count, then fill
        out = np.empty(counts[n] if phase == 1 else 0, dtype=np.int64)
        for i in range(n):
            c0 = int((pos[i, 0] - lo0) / side)
            c1 = int((pos[i, 1] - lo1) / side)
            c2 = int((pos[i, 2] - lo2) / side)
            k = counts[i] if phase == 1 else 0
            for a in range(max(c0 - 1, 0), min(c0 + 2, n0)):
                for b in range(max(c1 - 1, 0), min(c1 + 2, n1)):
                    for c in range(max(c2 - 1, 0), min(c2 + 2, n2)):
                        idx = (a * n1 + b) * n2 + c
                        for m in range(first[idx], first[idx + 1]):
                            j = order[m]
                            d0 = pos[i, 0] - pos[j, 0]
                            d1 = pos[i, 1] - pos[j, 1]
                            d2 = pos[i, 2] - pos[j, 2]
                            if d0 * d0 + d1 * d1 + d2 * d2 < r2:
                                if phase == 1:
                                    out[k] = j
                                k += 1
            if phase == 0:
                counts[i + 1] = k
        if phase == 0:
            for i in range(n):
                counts[i + 1] += counts[i]
    for i in range(n):
        out[counts[i]:counts[i + 1]].sort()
    return counts, out


@njit(cache=True)
def add_near_correction(pos, force, eps, starts, neighbours, out):
    """out (P, 3) += sum over near pairs of [S_reg(x_i, x_j) - S_sing(x_i, x_j)] f_j, where
    S_sing is what the FMMs summed for the pair (no direct term for i = j)."""
    tensor = np.empty((3, 3))
    sing = np.empty(3)
    for i in range(pos.shape[0]):
        x = pos[i]
        for m in range(starts[i], starts[i + 1]):
            j = neighbours[m]
            y = pos[j]
            f = force[j]
            blakelet_pair_3d(x[0], x[1], x[2], y[0], y[1], y[2], eps, tensor)
            singular_halfspace_velocity(x, y, f, i != j, sing)
            for a in range(3):
                out[i, a] += (tensor[a, 0] * f[0] + tensor[a, 1] * f[1] + tensor[a, 2] * f[2]
                              - sing[a])


def far_field(pos: np.ndarray, force: np.ndarray, precision: float) -> np.ndarray:
    """(P, 3) velocities of the singular half-space kernel over every pair, by one Stokes
    and one Laplace FMM (FMM3D, its own threads: set OMP_NUM_THREADS), self terms of the
    free-space part omitted. ImportError with the install line when fmm3dpy is missing."""
    try:
        import fmm3dpy
    except ImportError:  # an optional dependency, for this product only
        raise ImportError("the half-space FMM product needs FMM3D: pip install fmm3dpy") \
            from None
    mirror = np.array([1.0, 1.0, -1.0])
    xt = pos * mirror  # the mirrored frame: fluid below the wall
    ft = force * mirror
    ys = xt * mirror  # mirror points (above the wall in that frame)
    fs = ft * mirror
    sources = np.asfortranarray(np.vstack([xt, ys]).T)
    charges = np.asfortranarray(np.vstack([ft, -fs]).T)
    targets = np.asfortranarray(xt.T)
    # FMM3D's kernels carry the 1/(4 pi) (its Stokeslet is (delta/r + r r/r^3) / (8 pi))
    stokes = fmm3dpy.stfmm3d(eps=precision, sources=sources, stoklet=charges,
                             targets=targets, ifppregtarg=1).pottarg
    laplace = fmm3dpy.lfmm3d(eps=precision, sources=np.asfortranarray(ys.T),
                             charges=np.ascontiguousarray(fs[:, 2]),
                             dipvec=np.asfortranarray((xt[:, 2:3] * fs).T),
                             targets=targets, pgt=2)
    u = np.ascontiguousarray(np.reshape(stokes, (3, -1)).T)
    u -= xt[:, 2:3] * np.reshape(laplace.gradtarg, (3, -1)).T
    u[:, 2] += np.ravel(laplace.pottarg)
    return np.ascontiguousarray(u * mirror)


def fast_mobility_product_3d(pos: np.ndarray, force: np.ndarray, eps: float,
                             near_radius: float, precision: float,
                             pairs: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(P, 3) velocities u_i = sum_j S(x_i, x_j) f_j of the regularized Blakelet (every node
    on every node, mu = 1), as :func:`stokesfil.kernels.mobility.mobility_product_3d` with
    the wall kernel and all pairs computes them: far field by FMM at ``precision``, pairs
    closer than ``near_radius`` (in l) corrected directly. ``pairs``: the
    :func:`near_pairs` of pos for that radius, when the caller keeps them."""
    pos = np.ascontiguousarray(pos, dtype=float)
    force = np.ascontiguousarray(force, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or force.shape != pos.shape:
        raise ValueError(f"pos and force must both have shape (P, 3), got {pos.shape} and "
                         f"{force.shape}")
    if not (np.isfinite(eps) and eps > 0 and np.isfinite(near_radius) and near_radius > 0):
        raise ValueError(f"eps and near_radius must be finite and > 0, got {eps}, "
                         f"{near_radius}")
    if not 0 < precision < 1:
        raise ValueError(f"precision must be in (0, 1), got {precision}")
    if np.any(pos[:, 2] <= 0):
        raise ValueError("every node must be above the wall (z > 0)")
    u = far_field(pos, force, precision)
    starts, neighbours = pairs if pairs is not None else near_pairs(pos, float(near_radius))
    add_near_correction(pos, force, float(eps), starts, neighbours, u)
    return u
