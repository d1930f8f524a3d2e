"""``hydrodynamics = "sbt"``: nonlocal slender-body theory above the wall (docs/model.md §9.2).

The force density g(s) on the fluid moves the centreline with (mu = 1, l = 1, a the radius)

    8 pi u(s) = Lambda(t) g(s) - A_delta(s) g(s) + 8 pi int_0^1 B_delta(r(s), r(s')) g(s') ds',

    Lambda      = (2 ln(1/a) + 1) (I - t t) + (4 ln(1/a) - 2) t t
                = -c (I + t t) + 2 (I - t t),  c = ln(a^2 e)   [Tornberg 2004]
    A_delta(s)  = int_0^1 8 pi S_delta((s - s') t(s)) ds'
                = P(s) (I - t t) + (P(s) + Q(s)) t t,

B_delta the regularized Blakelet of docs/model.md §4 (blob delta = :data:`DELTA_PER_RADIUS`
a, the wall through the Ainley-Smith image system; the free-space Stokeslet S_delta without
the wall). A_delta subtracts, exactly, the integral of the free-space kernel along the
tangent line with the local density, so the last two terms are the delta-regularized form
of the Keller-Rubinow / Tornberg-Shelley integral operator K[g]: as delta -> 0 they tend to
int [(I + RR/R^2)/R g(s') - (I + t t)/|s - s'| g(s)] ds' plus the wall's images.

    P(s) = F_P(s) + F_P(1 - s),  F_P(x) = asinh(x / delta) + x / sqrt(x^2 + delta^2)
    P + Q = 2 [asinh(s / delta) + asinh((1 - s) / delta)]

Discretized at the nodes with the trapezoid weights w_n (:func:`.slender.node_weights`),
f_n = w_n g_n: the integral is the regularized-Stokeslet mobility of today's model at
eps = delta applied to the node forces, and the rest is a local 2 x 2 block per node,

    dr_n/dt = [Lambda(t_n) - A_delta(s_n)] f_n / (8 pi w_n) + sum_m B_delta(r_n, r_m) f_m.

The choice of delta: for a straight filament the symbol of the operator at wavenumbers
k >> 1/delta tends to Lambda - A_delta (the kernel term decays), which is positive in both
directions at every s only for delta > a e^{1/2} = 1.65 a (at s = 1/2: ln(delta^2/a^2) - 1
perpendicular, 2 ln(delta^2/a^2) - 2 parallel). Classical SBT (delta -> 0) goes negative at
k a ~ 1 and is ill posed under refinement; at delta = 2 a the short modes keep a positive
local mobility and are damped like k^4, so the problem is well posed at every N and the
discretization converges.

``nonlocal_part = False`` drops the integral and its subtraction A_delta: the local law
u = Lambda g / (8 pi), of the rft form with xi_perp = 8 pi / (2 ln(1/a) + 1) =
4 pi / (ln(1/a) + 1/2) and xi_par = 8 pi / (4 ln(1/a) - 2) = 2 pi / (ln(1/a) - 1/2).
"""

from __future__ import annotations

import math

import numpy as np

from .slender import SlenderPlanarSystem, common_checks, node_weights, slender_system

#: delta / a, the blob of the nonlocal integral in filament radii (module docstring: > e^0.5)
DELTA_PER_RADIUS = 2.0


def local_coefficients(radius: float) -> tuple[float, float]:
    """(Lambda_perp, Lambda_par): 8 pi times the local mobility per unit force density
    (dimensionless) of a filament of radius a = ``radius`` (l)."""
    log = math.log(1.0 / radius)
    return 2.0 * log + 1.0, 4.0 * log - 2.0


def subtraction(s: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """(P(s), P(s) + Q(s)) of the module docstring at arclengths s (any shape, in [0, 1]):
    the perpendicular and parallel integrals of 8 pi S_delta along the tangent line."""
    s = np.asarray(s, dtype=float)

    def f_p(x):
        return np.arcsinh(x / delta) + x / np.sqrt(x * x + delta * delta)

    perp = f_p(s) + f_p(1.0 - s)
    par = 2.0 * (np.arcsinh(s / delta) + np.arcsinh((1.0 - s) / delta))
    return perp, par


def regularization(radius: float) -> float:
    """delta (l) of the nonlocal integral for a filament of radius ``radius`` (l)."""
    return DELTA_PER_RADIUS * float(radius)


def check(scene) -> None:
    """ParameterError (one line) for a scene sbt cannot represent."""
    common_checks(scene, "sbt")


def local_mobilities(scene, nonlocal_part: bool = True) -> tuple[np.ndarray, np.ndarray,
                                                                  float, bool]:
    """(p, q, delta, nonlocal_part) of a validated scene under sbt: the perpendicular and
    parallel local mobilities per unit node force (F * N,), the blob of the nonlocal integral
    and whether it is on (``nonlocal_part`` False: the local law alone, module docstring).
    The planar and the 3D problem (:mod:`.slender3d`) share them."""
    n = scene.n_segments
    delta = regularization(scene.radius)
    lam_perp, lam_par = local_coefficients(scene.radius)
    perp = np.full(n, lam_perp)
    par = np.full(n, lam_par)
    if nonlocal_part:
        a_perp, a_par = subtraction(np.arange(1, n + 1) / n, delta)
        perp -= a_perp
        par -= a_par
    scale = 1.0 / (8.0 * math.pi * node_weights(n))
    return (np.tile(perp * scale, scene.n_filaments), np.tile(par * scale, scene.n_filaments),
            delta, bool(nonlocal_part))


def build_system(scene, nonlocal_part: bool = True) -> SlenderPlanarSystem:
    """The compiled-system parameters of a validated scene under sbt (``nonlocal_part``
    False: the local law alone, module docstring)."""
    perp, par, delta, nonlocal_part = local_mobilities(scene, nonlocal_part)
    fields = scene.planar_fields()
    fields["eps"] = delta
    return slender_system(fields, perp, par, nonlocal_part)
