"""``hydrodynamics = "rft"``: local resistive-force theory (docs/model.md §9.1).

Each point of the filament moves with the local drag law

    u(s) = [(1 / xi_perp) (I - t t) + (1 / xi_par) t t] g(s),
    xi_perp = 4 pi mu / ln(2 l / a),   xi_par = xi_perp / 2,

g the force density the filament exerts on the fluid and a its radius: the coefficient of
[Guo 2018]'s Sperm number. There is no wall and no interaction between filaments in this
law, so a scene of several filaments must say ``coupled = false`` (it is refused
otherwise: the filaments would silently not interact). Node n moves with
dr_n/dt = L_n f_n, L_n = the law above divided by the node's weight w_n (f_n = g_n w_n;
:func:`.slender.node_weights`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from .slender import SlenderPlanarSystem, common_checks, node_weights, slender_system

#: the law has no wall: a scene under rft records wall = False, whatever it was given
#: (Scene.__post_init__; a scene file that says wall = true is refused)
HAS_WALL = False
#: xi_par / xi_perp of the law (the paper's slender-rod ratio)
PARALLEL_RATIO = 0.5


def drag_coefficients(radius: float) -> tuple[float, float]:
    """(xi_perp, xi_par) in mu (l = 1) for a filament of radius a = ``radius`` (l)."""
    xi_perp = 4.0 * math.pi / math.log(2.0 / radius)
    return xi_perp, PARALLEL_RATIO * xi_perp


def check(scene) -> None:
    """ParameterError (one line) for a scene rft cannot represent."""
    common_checks(scene, "rft")
    if scene.needs_coupling:
        raise ParameterError("hydrodynamics = rft has no coupling between filaments: a scene "
                             "of several filaments needs coupled = false (--no-coupling)")


def local_mobilities(scene) -> tuple[np.ndarray, np.ndarray, float, bool]:
    """(p, q, eps, nonlocal_part) of a validated scene under rft: the local mobilities per
    unit node force (F * N,), the radius (no blob: eps only sets the contact gap) and False
    (no nonlocal part). The planar and the 3D problem (:mod:`.slender3d`) share them."""
    xi_perp, xi_par = drag_coefficients(scene.radius)
    w = np.tile(node_weights(scene.n_segments), scene.n_filaments)
    return 1.0 / (xi_perp * w), 1.0 / (xi_par * w), float(scene.radius), False


def build_system(scene) -> SlenderPlanarSystem:
    """The compiled-system parameters of a validated scene under rft."""
    perp, par, radius, _ = local_mobilities(scene)
    fields = scene.planar_fields()
    fields["eps"] = radius
    return slender_system(fields, perp, par, False)
