"""The mobility of the three-dimensional filament problem (docs/model.md §4 and §10).

``operator_3d`` runs the kernel and mobility checks on the operator the 3D problem applies
(the full 3 x 3 regularized Blakelet of every node pair, ``kernels.mobility``'s
``mobility_matrix_3d`` and ``mobility_product_3d`` called through the problem's compiled
RHS), over filaments that leave the x-z plane (leans, tilts, curvatures, pairs side by side
across the beat plane and along it):

- no slip: the velocity the filaments' node forces induce at points on the wall z = 0;
- reciprocity: the assembled mobility exactly symmetric, and the problem's product equal to
  the matrix times the forces to round-off;
- positive definiteness for these filament geometries (eps = ds);
- the free-space limit: the filament lifted to height H, the wall's correction to the
  mobility falls like 1/H (the image Stokeslet at 2H) towards the free-space operator;
- the planar limit: for a state in the x-z plane the x-z block is the planar operator and
  the y unknowns decouple exactly.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ... import problem
from ...kernels import mobility_matrix
from ...kernels.mobility import AllPairs, mobility_matrix_3d, pair_kernel
from ...model.filament3d import mobility_3d
from ...model.scene import Filament, Scene
from ..convergence import observed_order
from ..engine import StudyContext, StudyResult, pass_or_fail
from . import register

SEED = 20180215


def _scenes(leans, tilts, curvatures, separations, n_segments):
    """(label, 3D scene) over the sampled geometries: one filament, and pairs along x and
    across the beat plane (the second filament's drive axis turned by pi/2)."""
    out = []
    for lean in leans:
        for tilt in tilts:
            for kappa in curvatures:
                fil = Filament(tilt=tilt, curvature=kappa, lean=lean, theta_left=-1.5,
                               theta_right=1.5)
                out.append((f"one: lean {lean:g}, tilt {tilt:g}, kappa {kappa:g}",
                            Scene(filaments=(fil,), n_segments=n_segments, dimensions=3)))
                for d in separations:
                    other = replace(fil, base_x=d, lean=-lean, tilt=-tilt)
                    out.append((f"pair along x: d {d:g}, lean +-{lean:g}, tilt +-{tilt:g}",
                                Scene(filaments=(fil, other), n_segments=n_segments,
                                      dimensions=3)))
                    turned = replace(other, drive_axis=(1.0, 0.0, 0.0))
                    out.append((f"pair, second driven about e1: d {d:g}, lean {lean:g}",
                                Scene(filaments=(fil, turned), n_segments=n_segments,
                                      dimensions=3)))
    return out


@register("operator_3d")
def operator_3d(ctx: StudyContext) -> StudyResult:
    leans, tilts = ctx.size("leans"), ctx.size("tilts")
    curvatures, separations = ctx.size("curvatures"), ctx.size("separations")
    heights, n_seg = ctx.size("heights"), int(ctx.size("N"))
    roundoff, order_tol = ctx.criterion("roundoff"), ctx.criterion("order_tolerance")
    rng = np.random.default_rng(SEED)
    rows = []
    worst_wall = worst_sym = worst_product = 0.0
    min_eig = math.inf
    tested = 0
    for label, scene in _scenes(leans, tilts, curvatures, separations, n_seg):
        y, alpha = scene.initial_state()
        if y.reshape(-1, 3)[:, 2].min() <= 0.0:
            continue  # a curved, tilted start that dips through the wall
        system = scene.system()
        tested += 1
        mob = mobility_3d(system, y)
        scale = float(np.abs(mob).max())
        sym = float(np.abs(mob - mob.T).max()) / scale
        ev = np.linalg.eigvalsh(mob)
        work = problem.make_work(system)
        u = np.empty(y.size)
        problem.functions_of(system).rhs(system, work, alpha, y, u)
        product = float(np.abs(mob @ work.forces.ravel() - u).max() / np.abs(u).max())
        # the flow of the node forces at random points on the wall
        wall_points = np.column_stack([rng.uniform(-1.0, 2.0, (40, 2)), np.zeros(40)])
        pos = np.vstack([y.reshape(-1, 3), wall_points])
        full = np.empty((3 * pos.shape[0], 3 * pos.shape[0]))
        mobility_matrix_3d(pair_kernel(True), AllPairs(), pos, system.eps, pos.shape[0], full)
        forces = np.concatenate([work.forces.ravel(), np.zeros(3 * wall_points.shape[0])])
        u_wall = (full @ forces)[y.size:]
        wall = float(np.abs(u_wall).max() / np.abs(u).max())
        worst_wall, worst_sym = max(worst_wall, wall), max(worst_sym, sym)
        worst_product = max(worst_product, product)
        min_eig = min(min_eig, float(ev[0] / ev[-1]))
        rows.append({"geometry": label, "wall flow / max u": wall, "asymmetry": sym,
                     "product - matrix": product, "min/max eig": float(ev[0] / ev[-1])})
    # free-space limit: one leaning, curved filament lifted to height H
    lifted = []
    scene = Scene(filaments=(Filament(tilt=0.4, curvature=1.0, lean=0.3),), n_segments=n_seg)
    y, _ = scene.initial_state()
    system = scene.system()
    free = scene.system()._replace(kernel=pair_kernel(False))
    for h in heights:
        yh = y.reshape(-1, 3) + [0.0, 0.0, h]
        m_wall = mobility_3d(system, yh.ravel())
        m_free = mobility_3d(free, yh.ravel())
        lifted.append(float(np.abs(m_wall - m_free).max() / np.abs(m_free).max()))
    order = observed_order(np.asarray(heights, float) ** -1.0, np.asarray(lifted))["slope"]
    # planar limit: the 3D operator of a planar state against the planar operator
    planar_scene = Scene(filaments=(Filament(tilt=0.5, curvature=1.5),
                                    Filament(base_x=0.7, tilt=-0.3)), n_segments=n_seg)
    y2, _ = planar_scene.initial_state()
    y3, _ = replace(planar_scene, dimensions=3).initial_state()
    m3 = mobility_3d(replace(planar_scene, dimensions=3).system(), y3)
    m2 = mobility_matrix(y2.reshape(-1, 2), planar_scene.regularization)
    xz = np.array([[3 * i, 3 * i + 2] for i in range(y2.size // 2)]).ravel()
    yy = np.arange(1, y3.size, 3)
    planar_block = float(np.abs(m3[np.ix_(xz, xz)] - m2).max() / np.abs(m2).max())
    y_coupling = float(np.abs(m3[np.ix_(yy, xz)]).max())
    passed = (worst_wall <= roundoff and worst_sym == 0.0 and worst_product <= roundoff
              and min_eig > 0.0 and abs(order - 1.0) <= order_tol
              and planar_block <= roundoff and y_coupling == 0.0)
    details = (
        f"The 3D problem's mobility over {tested} filament geometries out of the x-z plane "
        f"(N = {n_seg}, eps = ds; leans {list(leans)}, tilts {list(tilts)}, curvatures "
        f"{list(curvatures)}, pairs at d {list(separations)} along x and with the second "
        f"driven about e1). No slip: the node forces' flow at 40 random points on z = 0 is "
        f"at most {worst_wall:.1e} of the largest node velocity. Reciprocity: largest "
        f"asymmetry {worst_sym:.1e} (the matrix is mirrored, so exactly 0), and the problem's "
        f"product equals the matrix times the forces to {worst_product:.1e}. Positive "
        f"definite: smallest min/max eigenvalue {min_eig:.2e}. Free-space limit: lifted to "
        f"H = {list(heights)}, the wall's correction falls as "
        f"{', '.join(f'{v:.2e}' for v in lifted)} of the free-space operator, order "
        f"{order:.2f} in 1/H (the image Stokeslet: 1). "
        f"Planar limit: the x-z block of a planar pair's 3D operator equals the planar "
        f"operator to {planar_block:.1e}, the y-x/z coupling is {y_coupling:.1e}.")
    return StudyResult(
        "operator_3d", pass_or_fail(passed), worst_wall, f"<= {roundoff:g} (and the rest)",
        details, {"geometries": rows, "lifted": [{"H": h, "wall correction": v}
                                                 for h, v in zip(heights, lifted, strict=True)],
                  "free-space order": order, "planar block": planar_block,
                  "y coupling": y_coupling},
        summary=f"wall {worst_wall:.1e}, min eig ratio {min_eig:.1e}, 1/H order {order:.2f}")
