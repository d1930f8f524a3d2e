"""Manufactured solutions in space: a centreline that is an exact steady solution of the
*continuum* equations of the slender models (docs/model.md §9), for code verification in N.

The continuum problem of one filament under ``rft`` or ``sbt`` (mu = B = l = 1) is

    r_t(s) = U[g_el(r)](s) + v(s),    0 < s <= 1,

U the model's mobility operator on a force density (rft: the local law of §9.1; sbt: the
local term, the subtraction A_delta and the regularized Blakelet integral of §9.2), g_el the
elastic force density the node forces tend to (below), and v a given velocity field. With

    v(s) = -U[g_el(r*)](s)

the chosen centreline r* is a steady exact solution. The discrete run adds v(s_n), computed
here once, to its right-hand side (:class:`~.manufactured.FixedSource`); its error against
r*(s_n) measures the discretization in N: the elastic forces, the node tangents and weights,
the base and tip closures and, for sbt, the trapezoid rule of the nonlocal integral. (The
time part, :mod:`.manufactured`, builds its source from the discrete F and so cannot see
any of these.)

**The elastic force density.** The limit of docs/model.md §3 as ds -> 0, derived from the
code's recursion, not assumed: the moment balance about node n - 1 tends to
M(s) = int_s^1 (r(s') - r(s)) x g(s') ds' with M = -theta_s (M_n = -(theta_n -
theta_{n-1}) / ds) and M(0) = alpha M_b; the tension penalty acts along the segment, so
g . t = T_s with T = K e (e the strain). With t = (sin theta, cos theta) and
n = (cos theta, -sin theta) in (x, z), M' = -t x F = -n . F for F(s) = int_s^1 g, so

    F = (theta_s^2 / 2 - T) t + theta_ss n,    g = -F_s,
    g . t = T_s,    g . n = -(theta_sss + theta_s^3 / 2 - T theta_s).

The theta_s^2 / 2 in F is the tension-like term the discrete moment balance carries (the
tangential forces are only the penalty's). An inextensible r* has T = 0, so
g_el = -(theta_sss + theta_s^3 / 2) n. Boundary conditions: theta_s(0) = -alpha M_b (the
base moment), and at the free tip F(1) = 0 and M(1) = 0, i.e. theta_s(1) = theta_ss(1) = 0.
``tests/test_mms_space.py`` checks that the node forces f_n / w_n at r*(s_n) tend to this
g_el at the interior nodes, at order 1: f_n's perpendicular part is normal to segment
n - 1, not to the node's tangent, an O(ds) error in the tension channel that a tension of
O(ds) cancels, so the positions still converge at order 2 (docs/verification.md).

**The centreline** (:class:`SteadyCentreline`): tangent angle (from the z axis, towards +x,
as the model's theta_b)

    theta*(s) = theta_0 + A phi(s) + kappa_0 psi(s),  phi' = s (1 - s)^2,  psi' = (1 - s)^3,

phi(0) = psi(0) = 0, kappa_0 = -alpha M_b: theta_s(1) = theta_ss(1) = 0 for any A, and
theta_s(0) = kappa_0. The base node is fixed at the scene's base; x = int sin theta,
z = int cos theta (Gauss-Legendre to round-off). theta_0 sits between the switch targets,
so no switch fires.

**The sbt integral** int_0^1 B_delta(r*(s_n), r*(s')) g_el(s') ds' is evaluated by composite
Gauss-Legendre on panels much narrower than delta (the kernel's only length scale along the
filament; the integrand is analytic, so on panels of width delta / 4 with 16 points the
rule is at round-off); :func:`quadrature_difference` measures it against twice the panels
and four more points per panel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..kernels import regularized_blakelet, regularized_stokeslet
from . import rft, sbt
from .manufactured import FixedSource, ManufacturedSystem

#: Gauss-Legendre points for the centreline's positions x(s), z(s) on [0, s]
POSITION_POINTS = 40
#: default composite rule of the sbt integral: panels per delta, points per panel
PANELS_PER_DELTA = 4
PANEL_POINTS = 16


@dataclass(frozen=True)
class SteadyCentreline:
    """theta*(s) = theta0 + bend phi(s) + kappa0 psi(s) (module docstring); base (x, z) in l,
    angles in rad, kappa0 = theta_s(0) in 1 / l."""

    theta0: float
    bend: float
    kappa0: float
    base: tuple[float, float] = (0.0, 0.0)

    def angles(self, s: np.ndarray) -> tuple[np.ndarray, ...]:
        """(theta, theta_s, theta_ss, theta_sss) at arclengths s (any shape, in [0, 1])."""
        s = np.asarray(s, dtype=float)
        u = 1.0 - s
        phi = s * s / 2 - 2 * s ** 3 / 3 + s ** 4 / 4
        psi = (1.0 - u ** 4) / 4
        a, k = self.bend, self.kappa0
        return (self.theta0 + a * phi + k * psi, a * s * u * u + k * u ** 3,
                a * (1 - 4 * s + 3 * s * s) - 3 * k * u * u, a * (6 * s - 4) + 6 * k * u)

    def frame(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit tangent t and normal n = (cos theta, -sin theta), each shape (len(s), 2)."""
        theta = self.angles(np.ravel(s))[0]
        return (np.column_stack([np.sin(theta), np.cos(theta)]),
                np.column_stack([np.cos(theta), -np.sin(theta)]))

    def positions(self, s: np.ndarray) -> np.ndarray:
        """r*(s), shape (len(s), 2) (x, z) in l."""
        s = np.ravel(np.asarray(s, dtype=float))
        x, w = np.polynomial.legendre.leggauss(POSITION_POINTS)
        q = 0.5 * s[:, None] * (x[None, :] + 1.0)  # (len(s), P) points on [0, s]
        theta = self.angles(q)[0]
        weights = 0.5 * s[:, None] * w[None, :]
        return np.column_stack([self.base[0] + np.sum(weights * np.sin(theta), axis=1),
                                self.base[1] + np.sum(weights * np.cos(theta), axis=1)])

    def force_density(self, s: np.ndarray) -> np.ndarray:
        """g_el(s) = -(theta_sss + theta_s^3 / 2) n, shape (len(s), 2), force per length the
        filament exerts on the fluid (B / l^3)."""
        s = np.ravel(np.asarray(s, dtype=float))
        _, t1, _, t3 = self.angles(s)
        return -(t3 + 0.5 * t1 ** 3)[:, None] * self.frame(s)[1]


def rft_velocity(centreline: SteadyCentreline, s: np.ndarray, radius: float) -> np.ndarray:
    """U[g_el](s) of rft (docs/model.md §9.1), shape (len(s), 2) in l / T."""
    xi_perp, xi_par = rft.drag_coefficients(radius)
    g = centreline.force_density(s)
    t = centreline.frame(s)[0]
    g_t = np.sum(g * t, axis=1)[:, None] * t
    return (g - g_t) / xi_perp + g_t / xi_par


def gauss_panels(panels: int, points: int) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes and weights on [0, 1]: ``panels`` equal panels of
    ``points`` points each, shapes (panels * points,)."""
    x, w = np.polynomial.legendre.leggauss(points)
    edges = np.linspace(0.0, 1.0, panels + 1)
    half = 0.5 * np.diff(edges)
    nodes = (edges[:-1, None] + half[:, None] * (x[None, :] + 1.0)).ravel()
    return nodes, (half[:, None] * w[None, :]).ravel()


def default_panels(radius: float) -> int:
    """Panels of the default sbt rule: PANELS_PER_DELTA per delta = 2 a, at least 16."""
    return max(16, math.ceil(PANELS_PER_DELTA / sbt.regularization(radius)))


def nonlocal_integral(centreline: SteadyCentreline, s: np.ndarray, radius: float, wall: bool,
                      panels: int | None = None, points: int = PANEL_POINTS) -> np.ndarray:
    """int_0^1 B_delta(r*(s), r*(s')) g_el(s') ds' (the regularized Blakelet with ``wall``,
    else the free-space regularized Stokeslet, blob delta = sbt.regularization(radius)) at
    the arclengths s, shape (len(s), 2) in l / T; composite Gauss-Legendre (module
    docstring), ``panels`` default :func:`default_panels`."""
    delta = sbt.regularization(radius)
    nodes, weights = gauss_panels(default_panels(radius) if panels is None else panels, points)
    targets = _in_plane(centreline.positions(s))
    sources = _in_plane(centreline.positions(nodes))
    density = _in_plane(centreline.force_density(nodes)) * weights[:, None]
    kernel = regularized_blakelet if wall else regularized_stokeslet
    out = np.empty((targets.shape[0], 2))
    for i, x in enumerate(targets):  # one target at a time: (Q, 3, 3) tensors
        u = np.einsum("qij,qj->i", kernel(x[None, :], sources, delta), density)
        out[i] = u[[0, 2]]
    return out


def _in_plane(xz: np.ndarray) -> np.ndarray:
    """(P, 2) points or vectors (x, z) as (P, 3) with y = 0."""
    out = np.zeros((xz.shape[0], 3))
    out[:, 0] = xz[:, 0]
    out[:, 2] = xz[:, 1]
    return out


def sbt_velocity(centreline: SteadyCentreline, s: np.ndarray, radius: float, wall: bool,
                 panels: int | None = None, points: int = PANEL_POINTS) -> np.ndarray:
    """U[g_el](s) of sbt (docs/model.md §9.2), shape (len(s), 2) in l / T:
    [Lambda(t) - A_delta(s)] g / (8 pi) + the nonlocal integral."""
    s = np.ravel(np.asarray(s, dtype=float))
    lam_perp, lam_par = sbt.local_coefficients(radius)
    a_perp, a_par = sbt.subtraction(s, sbt.regularization(radius))
    g = centreline.force_density(s)
    t = centreline.frame(s)[0]
    g_t = np.sum(g * t, axis=1)[:, None] * t
    local = ((lam_perp - a_perp)[:, None] * (g - g_t) + (lam_par - a_par)[:, None] * g_t)
    return local / (8.0 * math.pi) + nonlocal_integral(centreline, s, radius, wall, panels,
                                                       points)


def continuum_velocity(scene: Any, centreline: SteadyCentreline, s: np.ndarray,
                       panels: int | None = None, points: int = PANEL_POINTS) -> np.ndarray:
    """U[g_el(r*)](s) of the scene's hydrodynamic model, shape (len(s), 2) (l / T)."""
    if scene.hydrodynamics == "rft":
        return rft_velocity(centreline, s, scene.radius)
    if scene.hydrodynamics == "sbt":
        return sbt_velocity(centreline, s, scene.radius, scene.wall, panels, points)
    raise ParameterError(f"the space manufactured solution is built for hydrodynamics = rft "
                         f"or sbt, got {scene.hydrodynamics!r}")


def quadrature_difference(scene: Any, centreline: SteadyCentreline, s: np.ndarray) -> float:
    """max over s of |default rule - a rule of twice the panels and 4 more points| of the
    sbt integral (l / T): the quadrature's error bound for the source (0 for rft)."""
    if scene.hydrodynamics != "sbt":
        return 0.0
    coarse = nonlocal_integral(centreline, s, scene.radius, scene.wall)
    fine = nonlocal_integral(centreline, s, scene.radius, scene.wall,
                             2 * default_panels(scene.radius), PANEL_POINTS + 4)
    return float(np.max(np.abs(coarse - fine)))


#: the default centreline: base angle between the paper's targets -+0.15 pi, bend A (rad)
THETA0 = 0.2
BEND = 3.0


@dataclass(frozen=True)
class SpaceManufacturedScene:
    """One filament of ``scene`` (hydrodynamics rft or sbt, alpha = +1 from its initial
    state) with the steady :class:`SteadyCentreline` of angle ``theta0`` at the base and
    bend ``bend`` as its exact solution; integrate() runs it like any scene, from r*(s_n).
    The source is computed on construction of :meth:`system` (for sbt N quadratures)."""

    scene: Any
    theta0: float = THETA0
    bend: float = BEND

    @property
    def n_filaments(self) -> int:
        return 1

    def centreline(self) -> SteadyCentreline:
        s = self.scene
        if s.n_filaments != 1 or s.hydrodynamics not in ("rft", "sbt"):
            raise ParameterError("the space manufactured solution needs one filament under "
                                 "hydrodynamics = rft or sbt")
        f = s.filaments[0]
        alpha = float(s.initial_state()[1][0])
        if not f.theta_left < self.theta0 < f.theta_right:
            raise ParameterError(f"the manufactured base angle {self.theta0:g} must lie "
                                 f"between the switch targets ({f.theta_left:g}, "
                                 f"{f.theta_right:g}) so that no switch fires")
        return SteadyCentreline(self.theta0, self.bend, -alpha * f.base_moment,
                                (float(f.base_x), float(s.base_height)))

    def nodes(self) -> np.ndarray:
        """Arclengths s_n = n / N of the free nodes, shape (N,)."""
        n = self.scene.n_segments
        return np.arange(1, n + 1) / n

    def exact_state(self) -> np.ndarray:
        """y* = r*(s_n) in the planar state layout, shape (2 N,)."""
        return self.centreline().positions(self.nodes()).ravel()

    def solution(self) -> FixedSource:
        c = self.centreline()
        source = -continuum_velocity(self.scene, c, self.nodes()).ravel()
        return FixedSource(state=self.exact_state(), source=np.ascontiguousarray(source))

    def system(self) -> ManufacturedSystem:
        return ManufacturedSystem(inner=self.scene.system(), solution=self.solution())

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(y* with the time entry 0, alpha0)."""
        return (np.append(self.exact_state(), 0.0),
                np.asarray(self.scene.initial_state()[1], dtype=float))
