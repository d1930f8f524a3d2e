"""Observables of a carpet of filaments (bases anywhere on the wall plane): the phase field,
the metachronal wave vector, the Kuramoto order parameter and when the carpet locks.

Pure functions of each filament's left-switch times (one per beat) and the base positions
(F, 2) = (x, y) on the wall, built on :mod:`.row` (the event phase, its time grid, wrapping,
circular means, R and the lock test are those of a row). Conventions:

- the phase field is the event phase phi_k(t) of every filament on the grid of
  :func:`.row.phase_grid` (40 samples per mean beat over the span where every filament has
  one);
- a metachronal (plane) wave is phi_k(t) = theta(t) - k . x_k with k = (kx, ky) in cycles
  per l: its crests travel along +k, its wavelength is 1 / |k| and its direction is the
  angle of k from the beat direction +x (the beat plane is x-z), in degrees in (-180, 180]
  (0: crests travel with the beat, 180: against it, +-90: across the beat plane). A row
  along x with kappa > 0 in :func:`.row.row_observables` is the wave k = (kappa, 0);
- on a lattice (bases m a1 + n a2 with integer m, n) the phases only see k modulo the
  reciprocal lattice (k and k + b_j give the same phase at every base): the fit reports
  the shortest equivalent k (the first Brillouin zone), so the aliasing limit of a square
  lattice of spacing d is |kx|, |ky| < 1 / (2 d). A row (collinear bases) only sees the
  component of k along the row; the perpendicular one is reported as 0 and a note says so.

How k is fitted, at each sample of the window (phases are circular data, so an ordinary
least-squares plane through phases in [0, 1) would be wrong wherever they wrap):

1. a grid search maximizing the resultant |sum_k exp(2 pi i (phi_k + k . x_k))| over
   candidate k (the reciprocal cell of a lattice, or a box |kx|, |ky| <= 1 / (2 d_min) for
   scattered bases), with a step of a quarter of the resultant's peak width 1 / (extent), so
   that the best grid point lies on the main peak and never on an alias or a side lobe (on
   a lattice the grid is the FFT of the phases over the lattice coordinates);
2. a Gauss-Newton refinement: the residual phases r_k = wrap(phi_k + k . x_k - theta), small
   and unwrapped once k is on its peak, are fitted by least squares to d_theta - dk . x_k,
   five times; the refined k is kept only where it does not lower the resultant.

The fit quality is the resultant length R_fit = |mean_k exp(2 pi i r_k)| of the residual
phases: 1 for a perfect plane wave; for random phases the largest of M nearly independent
resultants of F unit vectors, whose median is sqrt((ln M - ln ln 2) / F) with M between F
and 8 F (0.27 to 0.32 at F = 64). Over the window k(t) is averaged as a circular mean
of its lattice components k . a_j (which are minus the mean phase lags along the lattice
axes) or, for scattered bases, as an ordinary mean; its spread is the standard deviation of
k(t) - mean (reduced to the first zone). The carpet carries a wave when R_fit (window mean)
is at least ``WAVE_FIT_MIN`` and above the level random phases reach on the same bases
(:func:`null_fit_level`: the 99th percentile over 200 seeded draws; about 0.89 on a 3 x 3
lattice, 0.74 on 4 x 4, 0.40 on 8 x 8), and there are at least two more filaments than
fitted parameters; it is in phase when the phase difference the wave puts across the whole carpet,
|k| times the largest base separation, is below ``LOCK_TOLERANCE``. The carpet has locked at
the earliest sample after which the phase lag of every neighbour bond (lattice bonds along
a1 and a2; Delaunay edges for scattered bases) stays within ``LOCK_TOLERANCE`` of its window
mean (:func:`.row.lock_time`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from .row import (
    LOCK_TOLERANCE,
    circular_mean,
    circular_spread,
    kuramoto,
    lock_time,
    phase_grid,
    wrap,
)

#: a plane wave is claimed only when the window mean of R_fit reaches this (a residual
#: circular standard deviation of sqrt(-2 ln 0.9) / (2 pi) = 0.073 cycles)
WAVE_FIT_MIN = 0.9
#: random phase sets fitted for the null level of R_fit, and the quantile taken of them
NULL_DRAWS = 200
NULL_QUANTILE = 0.99
#: grid points per peak width 1 / extent of the resultant in the grid search
GRID_POINTS_PER_PEAK = 4
#: Gauss-Newton steps of the refinement
REFINE_STEPS = 5
#: relative tolerance of the lattice test (integer lattice coordinates, parallel vectors)
LATTICE_TOLERANCE = 1e-6
#: window samples fitted per block of the grid search (bounds its memory)
_BLOCK = 256


@dataclass(frozen=True)
class CarpetGeometry:
    """What the fit needs to know of the base positions (F, 2), lengths in l.

    ``kind`` is "square lattice", "hexagonal lattice", "lattice", "row" (collinear, evenly
    spaced), "line" (collinear, uneven) or "scattered"; ``axes`` (D, 2) the primitive
    lattice vectors (D = 1 for a row, 2 for a lattice; None otherwise), ``index`` (F, D)
    the integer lattice coordinates of each base, ``reciprocal`` (D, 2) the vectors b_j with
    a_i . b_j = delta_ij (cycles per l); ``direction`` (2,) the unit vector of a collinear
    set; ``grid`` (G, 2) the candidate wave vectors of the grid search; ``bonds`` (B, 2) the
    neighbour pairs of the lock test; ``spacing`` the smallest base separation and
    ``extent`` the largest."""

    bases: np.ndarray
    kind: str
    axes: np.ndarray | None
    index: np.ndarray | None
    reciprocal: np.ndarray | None
    direction: np.ndarray | None
    grid: np.ndarray
    bonds: np.ndarray
    spacing: float
    extent: float

    @property
    def n_parameters(self) -> int:
        """Parameters of a plane-wave fit: theta and one (collinear) or two components of k."""
        return 2 if self.direction is not None else 3

    def reduce(self, k: np.ndarray) -> np.ndarray:
        """The shortest wave vector equivalent to k (..., 2) at the bases: k itself for
        scattered bases, k minus the nearest reciprocal-lattice vector for a lattice."""
        k = np.asarray(k, dtype=float)
        if self.reciprocal is None:
            return k
        if self.reciprocal.shape[0] == 1:
            b = self.reciprocal[0]
            return k - np.round(k @ self.axes[0])[..., None] * b
        # the reduced basis's zone lies within |m|, |n| <= 2 of the lattice-coordinate round
        base = k - np.round(k @ self.axes.T) @ self.reciprocal
        shifts = np.array([(m, n) for m in range(-2, 3) for n in range(-2, 3)],
                          dtype=float) @ self.reciprocal
        cand = base[..., None, :] - shifts
        best = np.argmin(np.einsum("...ij,...ij->...i", cand, cand), axis=-1)
        return np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]


def _shortest_first(vectors: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The shortest of vectors (P, 2) (ties within LATTICE_TOLERANCE broken by the
    smallest counterclockwise angle from ``reference``), signed to make that angle in
    [0, 180) degrees."""
    lengths = np.hypot(vectors[:, 0], vectors[:, 1])
    short = vectors[lengths <= lengths.min() * (1 + LATTICE_TOLERANCE)]
    short = np.concatenate([short, -short])
    angle = np.mod(np.arctan2(short[:, 1], short[:, 0])
                   - math.atan2(reference[1], reference[0]) + 1e-9, 2 * math.pi)
    return short[np.argmin(angle)]


def _fft_shape(index: np.ndarray) -> tuple[int, ...]:
    """Grid points per lattice axis of the grid search: GRID_POINTS_PER_PEAK per peak width
    1 / (sites along the axis), even, so that p / n for p = 0 .. n - 1 is the grid
    [-0.5, 0.5) in steps of 1 / n modulo 1."""
    return tuple(GRID_POINTS_PER_PEAK * max(2, int(np.ptp(index[:, c])) + 1)
                 for c in range(index.shape[1]))


def _checked_bases(bases: np.ndarray) -> np.ndarray:
    """bases as a float array (F, 2) of finite positions, else ParameterError."""
    try:
        x = np.asarray(bases, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("bases must be an array of positions (x, y)") from None
    if x.ndim != 2 or x.shape[1] != 2:
        raise ParameterError(f"bases must have shape (F, 2), got {x.shape}")
    if not np.isfinite(x).all():
        raise ParameterError("bases must be finite positions (x, y)")
    return x


def carpet_geometry(bases: np.ndarray) -> CarpetGeometry:
    """The lattice (if any), grid of candidate wave vectors and neighbour bonds of the
    base positions ``bases`` (F, 2), F >= 2 distinct points (lengths in l)."""
    x = _checked_bases(bases)
    f = x.shape[0]
    if f < 2:
        raise ParameterError(f"bases must hold two or more positions (x, y), got {f}")
    i, j = np.triu_indices(f, 1)
    diffs = x[j] - x[i]
    lengths = np.hypot(diffs[:, 0], diffs[:, 1])
    if lengths.min() <= 0.0:
        p = int(np.argmin(lengths))
        raise ParameterError(f"bases must be distinct, got filaments {i[p] + 1} and "
                             f"{j[p] + 1} both at ({x[i[p], 0]:g}, {x[i[p], 1]:g})")
    spacing, extent = float(lengths.min()), float(lengths.max())
    a1 = _shortest_first(diffs, np.array([1.0, -1e-6]))  # the shortest, nearest to +x
    cross = diffs[:, 0] * a1[1] - diffs[:, 1] * a1[0]
    off_line = np.abs(cross) > LATTICE_TOLERANCE * lengths * np.hypot(*a1)
    if not off_line.any():  # collinear: only k along the line is seen
        e = a1 / np.hypot(*a1)
        s = (x - x[0]) @ e
        order = np.argsort(s)
        coord = s / np.hypot(*a1)
        regular = np.allclose(coord - coord.min(), np.round(coord - coord.min()),
                              atol=LATTICE_TOLERANCE * max(1.0, np.ptp(coord)))
        steps = GRID_POINTS_PER_PEAK * max(2, int(round(np.ptp(s) / spacing)) + 1)
        half = 0.5 / spacing
        grid = np.linspace(-half, half, steps, endpoint=False)[:, None] * e
        bonds = np.stack([order[:-1], order[1:]], axis=1)
        if regular:
            index = np.round(coord - coord.min()).astype(int)[:, None]
            (steps,) = _fft_shape(index)
            grid = (np.arange(steps) / steps - 0.5)[:, None] * (a1 / (a1 @ a1))
            return CarpetGeometry(x, "row", a1[None, :], index,
                                  (a1 / (a1 @ a1))[None, :], e, grid, bonds, spacing, extent)
        return CarpetGeometry(x, "line", None, None, None, e, grid, bonds, spacing, extent)
    a2 = _shortest_first(diffs[off_line], a1)
    axes = np.stack([a1, a2])
    coord = np.linalg.solve(axes.T, (x - x[0]).T).T  # x = x_0 + m a1 + n a2
    is_lattice = np.allclose(coord, np.round(coord),
                             atol=LATTICE_TOLERANCE * max(1.0, np.abs(coord).max()))
    if is_lattice:
        index = np.round(coord).astype(int)
        index -= index.min(axis=0)
        reciprocal = np.linalg.inv(axes).T  # rows b_j: a_i . b_j = delta_ij
        u, v = (np.arange(n) / n - 0.5 for n in _fft_shape(index))
        uv = np.stack(np.meshgrid(u, v, indexing="ij"), axis=-1).reshape(-1, 2)
        grid = uv @ reciprocal
        cos = abs(a1 @ a2) / (a1 @ a1)
        same = abs(np.hypot(*a2) / np.hypot(*a1) - 1) < 1e-6
        kind = ("square lattice" if same and cos < 1e-6 else
                "hexagonal lattice" if same and abs(cos - 0.5) < 1e-6 else "lattice")
        at = {(int(m), int(n)): p for p, (m, n) in enumerate(index)}
        pairs = [(p, at[(int(m) + dm, int(n) + dn)]) for dm, dn in ((1, 0), (0, 1))
                 for p, (m, n) in enumerate(index) if (int(m) + dm, int(n) + dn) in at]
        bonds = np.array(pairs, dtype=int).reshape(-1, 2)
        return CarpetGeometry(x, kind, axes, index, reciprocal, None, grid, bonds, spacing,
                              extent)
    span = np.ptp(x, axis=0)
    half = 0.5 / spacing
    counts = [min(256, GRID_POINTS_PER_PEAK * max(2, int(math.ceil(2 * half * s)) + 1))
              for s in span]
    kx, ky = (np.linspace(-half, half, n, endpoint=False) for n in counts)
    grid = np.stack(np.meshgrid(kx, ky, indexing="ij"), axis=-1).reshape(-1, 2)
    # imported here: scipy.spatial costs every run 0.1 s of start-up, and only scattered
    # bases need it
    from scipy.spatial import Delaunay

    edges = {tuple(sorted((int(s[a]), int(s[b])))) for s in Delaunay(x).simplices
             for a, b in ((0, 1), (1, 2), (0, 2))}
    bonds = np.array(sorted(edges), dtype=int).reshape(-1, 2)
    return CarpetGeometry(x, "scattered", None, None, None, None, grid, bonds, spacing,
                          extent)


def fit_wave_vector(phases: np.ndarray,
                    geometry: CarpetGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plane-wave fit phi_k = theta - k . (x_k - centroid) at every sample (module
    docstring: grid search, then Gauss-Newton on the unwrapped residuals). phases (S, F) in
    cycles. Returns k (S, 2) in cycles per l (reduced to the first zone), theta (S,) in
    cycles (the wave's phase at the centroid) and R_fit (S,), the resultant length of the
    residual phases."""
    ph = np.asarray(phases, dtype=float)
    xc = geometry.bases - geometry.bases.mean(axis=0)
    z = np.exp(2j * np.pi * ph)  # (S, F)
    k = np.empty((ph.shape[0], 2))
    if geometry.index is not None:  # the same grid by an FFT over the lattice coordinates
        shape = _fft_shape(geometry.index)
        axes = tuple(range(1, len(shape) + 1))
        cells = (slice(None),) + tuple(geometry.index.T)
        for lo in range(0, ph.shape[0], _BLOCK):
            block = np.zeros((z[lo:lo + _BLOCK].shape[0],) + shape, dtype=complex)
            block[cells] = z[lo:lo + _BLOCK]
            # ifft: sum_f z_f exp(+2 pi i (p m_f / n_m + ...)); the centroid's offset is a
            # common phase factor, which does not change the resultant's length
            power = np.abs(np.fft.ifftn(block, axes=axes)).reshape(block.shape[0], -1)
            peak = np.unravel_index(np.argmax(power, axis=1), shape)
            lattice = np.stack([wrap(p / n) for p, n in zip(peak, shape, strict=True)],
                               axis=1)
            k[lo:lo + _BLOCK] = lattice @ geometry.reciprocal
    else:
        plane = np.exp(2j * np.pi * (geometry.grid @ xc.T))  # (G, F)
        for lo in range(0, ph.shape[0], _BLOCK):
            resultant = np.abs(z[lo:lo + _BLOCK] @ plane.T)  # (s, G)
            k[lo:lo + _BLOCK] = geometry.grid[np.argmax(resultant, axis=1)]

    def resultant_of(k_: np.ndarray) -> np.ndarray:
        return (z * np.exp(2j * np.pi * (k_ @ xc.T))).mean(axis=1)

    design = np.column_stack([np.ones(len(xc)), -xc])  # (F, 3): d_theta, dk
    if geometry.direction is not None:  # collinear: dk along the line only
        design = np.column_stack([np.ones(len(xc)), -(xc @ geometry.direction)])
    solve = np.linalg.pinv(design)  # (P, F)
    best = resultant_of(k)
    refined = k.copy()
    for _ in range(REFINE_STEPS):
        theta = np.angle(resultant_of(refined)) / (2 * np.pi)
        residual = wrap(ph + refined @ xc.T - theta[:, None])
        step = residual @ solve.T  # (S, P)
        if geometry.direction is not None:
            refined = refined + step[:, 1:2] * geometry.direction
        else:
            refined = refined + step[:, 1:]
    r_refined = resultant_of(refined)
    keep = np.abs(r_refined) >= np.abs(best)
    k[keep] = refined[keep]
    best = np.where(keep, r_refined, best)
    return geometry.reduce(k), np.angle(best) / (2 * np.pi), np.abs(best)


def null_fit_level(geometry: CarpetGeometry, draws: int = NULL_DRAWS,
                   quantile: float = NULL_QUANTILE, seed: int = 0) -> float:
    """The ``quantile`` of R_fit over ``draws`` sets of independent uniform random phases at
    the same bases (a fixed seed: the same level on every call): the fit quality that
    phases with no wave at all reach by chance, higher the fewer the filaments."""
    phases = np.random.default_rng(seed).random((draws, geometry.bases.shape[0]))
    return float(np.quantile(fit_wave_vector(phases, geometry)[2], quantile))


def mean_wave_vector(k: np.ndarray, geometry: CarpetGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Window mean (2,) and spread (2,) (standard deviation of each component) of k (S, 2):
    on a lattice the circular mean of the lattice components k . a_j (the zone is periodic),
    else the ordinary mean; the spread of k - mean reduced to the first zone."""
    if geometry.axes is not None:
        lattice = circular_mean(k @ geometry.axes.T, axis=0)
        mean = geometry.reduce(np.atleast_1d(lattice) @ geometry.reciprocal)
    else:
        mean = k.mean(axis=0)
    return mean, geometry.reduce(k - mean).std(axis=0)


def bond_lags(phases: np.ndarray, geometry: CarpetGeometry) -> np.ndarray:
    """Phase lags phi_q - phi_p of the neighbour bonds (p, q), wrapped, shape (S, B)."""
    p, q = geometry.bonds.T
    return wrap(phases[:, q] - phases[:, p])


def _angle_deg(k: np.ndarray) -> np.ndarray:
    """Angle of k (..., 2) from the beat direction +x, degrees in (-180, 180]."""
    a = np.degrees(np.arctan2(k[..., 1], k[..., 0]))
    return np.where(a <= -180.0, a + 360.0, a)


#: the keys of :func:`carpet_observables`, all None when the carpet was not measured
CARPET_KEYS = (
    "lattice", "lattice_vectors", "wave_vector", "wave_vector_spread", "wave_angle_deg",
    "wave_angle_spread_deg", "wavelength", "wave_state", "fit_resultant",
    "fit_resultant_min", "fit_null_level", "axis_lags", "kuramoto_mean", "kuramoto_end",
    "locked_from_t", "window")


def carpet_observables(switch_times: list[np.ndarray], bases: np.ndarray, t_from: float,
                       t_end: float) -> dict[str, Any]:
    """What summary.json reports for a carpet over the window [t_from, t_end] (module
    docstring). switch_times: each filament's left-switch times (times in T); bases: their
    positions (F, 2) on the wall (x, y) in l. Keys (JSON-serializable):

    ``lattice`` (kind of base set), ``lattice_vectors`` (the primitive vectors, or None),
    ``wave_vector`` [kx, ky] (cycles per l; window mean) and ``wave_vector_spread``,
    ``wave_angle_deg`` (angle of k from the beat direction +x) and its spread,
    ``wavelength`` (1 / |k|, l), ``wave_state`` ("metachronal wave", "in phase",
    "no plane wave" or "not tested: ..."), ``fit_resultant`` (window mean of R_fit), its
    minimum and ``fit_null_level`` (what random phases reach, :func:`null_fit_level`),
    ``axis_lags`` (the circular mean phase lag along each lattice vector, pooled over the
    bonds and the window: minus k . a_j for a wave), ``kuramoto_mean`` /
    ``kuramoto_end`` (R over the window, at its end), ``locked_from_t``, ``window``, and a
    ``note``. The angle and wavelength are None unless the state is "metachronal wave"
    (``wave_vector`` is then the best-fitting plane, not a wave claimed). Values not
    measured are None, every one of them with the note when the filaments do not all switch twice
    in a common span reaching into the window."""
    x = _checked_bases(bases)
    if len(switch_times) != x.shape[0]:
        raise ParameterError(f"bases must hold one position per filament: "
                             f"{len(switch_times)} filaments, {x.shape[0]} bases")
    none = {**dict.fromkeys(CARPET_KEYS), "lock_tolerance": LOCK_TOLERANCE,
            "wave_fit_min": WAVE_FIT_MIN, "wave_vector_units": "cycles per l",
            "phase": "event phase (linear between left switches)"}
    if x.shape[0] < 2:
        return {**none, "note": "not measured: a carpet needs two or more filaments"}
    t, ph, window = phase_grid(list(switch_times), t_from, t_end)
    if window.sum() < 2:
        return {**none, "note": (
            "not measured: every filament must switch at least twice, with a common span "
            f"of event phases reaching into [T*, T] = [{t_from:.4g}, {t_end:.4g}]")}
    geometry = carpet_geometry(x)
    k_t, _, r_fit = fit_wave_vector(ph[window], geometry)
    k, k_spread = mean_wave_vector(k_t, geometry)
    k_norm = float(np.hypot(*k))
    fit = float(r_fit.mean())
    dof = x.shape[0] - geometry.n_parameters
    null_level = null_fit_level(geometry)
    in_phase = k_norm * geometry.extent < LOCK_TOLERANCE
    if dof < 2:
        state = (f"not tested: {x.shape[0]} filaments leave {dof} degrees of freedom to a "
                 f"plane-wave fit of {geometry.n_parameters} parameters")
    elif fit < max(WAVE_FIT_MIN, null_level):
        state = "no plane wave"
    else:
        state = "in phase" if in_phase else "metachronal wave"
    lags = bond_lags(ph, geometry)
    axis_lags = None
    if geometry.index is not None:
        axis_lags = []
        for c in range(geometry.index.shape[1]):
            along = [b for b, (p, q) in enumerate(geometry.bonds)
                     if (geometry.index[q] - geometry.index[p])[c] == 1]
            axis_lags.append(float(circular_mean(lags[window][:, along].ravel())))
    notes = []
    if geometry.direction is not None:
        notes.append("collinear bases: only the component of k along the line is measured "
                     "(the perpendicular one is reported as 0)")
    angle = angle_spread = wavelength = None
    if state == "metachronal wave":  # a direction and a wavelength only for a wave
        angle = float(_angle_deg(k))
        # each sample's alias nearest to the mean: a wave at the zone's edge, whose samples
        # fall on either side of it, has one direction and not two opposite ones
        spread = circular_spread(_angle_deg(k + geometry.reduce(k_t - k)) / 360.0)
        angle_spread = float(360.0 * spread) if math.isfinite(spread) else None
        wavelength = 1.0 / k_norm
    r = kuramoto(ph)
    return {
        **none,
        "lattice": geometry.kind,
        "lattice_vectors": (None if geometry.axes is None else
                            [[float(v) for v in a] for a in geometry.axes]),
        "wave_vector": [float(v) for v in k],
        "wave_vector_spread": [float(v) for v in k_spread],
        "wave_angle_deg": angle,
        "wave_angle_spread_deg": angle_spread,
        "wavelength": wavelength,
        "wave_state": state,
        "fit_resultant": fit,
        "fit_resultant_min": float(r_fit.min()),
        "fit_null_level": null_level,
        "axis_lags": axis_lags,
        "kuramoto_mean": float(np.mean(r[window])),
        "kuramoto_end": float(r[-1]),
        "locked_from_t": lock_time(t, lags, window),
        "window": [float(t[window][0]), float(t[window][-1])],
        "note": "; ".join(notes) or None,
    }
