"""Carpet observables (stokesfil/observables/carpet.py) and the carpet figure on synthetic
switch times: plane waves of known wave vector on square and hexagonal lattices, a row,
scattered bases; an in-phase carpet; random phases; too few switches; a wave settling from
random phases. Pure numpy: nothing is compiled."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stokesfil.errors import ParameterError
from stokesfil.observables.carpet import (
    CARPET_KEYS,
    WAVE_FIT_MIN,
    carpet_geometry,
    carpet_observables,
    fit_wave_vector,
)
from stokesfil.observables.row import (
    LOCK_TOLERANCE,
    event_phases,
    phase_grid,
    row_observables,
)
from stokesfil.plotting.carpet import carpet_figure

#: a synthetic plane wave has exact (linear) event phases: its k is recovered to round-off
K_TOLERANCE = 1e-7  # cycles per l
T_FROM, T_END = 6.0, 12.0


def square(nx: int, ny: int, d: float) -> np.ndarray:
    return np.array([(i * d, j * d) for j in range(ny) for i in range(nx)], dtype=float)


def hexagonal(nx: int, ny: int, d: float) -> np.ndarray:
    """Rows along x, every other row shifted by d / 2, rows d sqrt(3) / 2 apart."""
    return np.array([(i * d + 0.5 * d * (j % 2), j * d * math.sqrt(3) / 2)
                     for j in range(ny) for i in range(nx)], dtype=float)


def plane_wave(bases: np.ndarray, k, period: float = 1.0, offsets=None,
               t_end: float = T_END) -> list[np.ndarray]:
    """Left-switch times of phi_f(t) = t / period - k . x_f + offset_f: phi_f integer."""
    k = np.asarray(k, dtype=float)
    offsets = np.zeros(len(bases)) if offsets is None else np.asarray(offsets)
    out = []
    for x, c in zip(bases, offsets, strict=True):
        p0 = c - k @ x  # phase at t = 0
        n = np.arange(math.ceil(p0), p0 + t_end / period + 1.0)
        out.append((n - p0) * period)
    return out


def settling_wave(bases: np.ndarray, k, offsets: np.ndarray, tau: float,
                  t_end: float) -> list[np.ndarray]:
    """phi_f(t) = t - k . x_f + offset_f exp(-t / tau): random phases relaxing to a wave
    (monotone for |offset| < tau); the switch times by inverting phi_f on a fine grid."""
    t = np.linspace(0.0, t_end, 30_001)
    out = []
    for x, c in zip(bases, offsets, strict=True):
        phi = t - np.asarray(k) @ x + c * np.exp(-t / tau)
        out.append(np.interp(np.arange(math.ceil(phi[0]), math.floor(phi[-1]) + 1), phi, t))
    return out


def assert_wave(summary: dict, k) -> None:
    k = np.asarray(k, dtype=float)
    assert summary["wave_state"] == "metachronal wave"
    assert summary["wave_vector"] == pytest.approx(k, abs=K_TOLERANCE)
    assert summary["wave_vector_spread"] == pytest.approx([0, 0], abs=K_TOLERANCE)
    assert summary["fit_resultant"] == pytest.approx(1.0, abs=1e-9)
    assert summary["wavelength"] == pytest.approx(1 / np.hypot(*k), rel=1e-6)
    assert summary["wave_angle_deg"] == pytest.approx(
        math.degrees(math.atan2(k[1], k[0])), abs=1e-4)
    assert summary["note"] is None


D = 0.7
#: (name, bases, k): along x, along y, diagonal, and close to the aliasing limit (square:
#: |kx|, |ky| < 1 / (2 d); hexagonal: the zone's corner at 2 / (3 d) along x, its edge at
#: 1 / (sqrt(3) d) along y)
WAVES = [
    ("square", square(6, 5, D), (0.2 / D, 0.0)),
    ("square", square(6, 5, D), (0.0, -0.25 / D)),
    ("square", square(6, 5, D), (0.15 / D, 0.15 / D)),
    ("square", square(6, 5, D), (0.47 / D, 0.0)),
    ("square", square(6, 5, D), (-0.46 / D, 0.44 / D)),
    ("hexagonal", hexagonal(6, 6, D), (0.2 / D, 0.0)),
    ("hexagonal", hexagonal(6, 6, D), (0.0, 0.3 / D)),
    ("hexagonal", hexagonal(6, 6, D), (-0.2 / D, -0.2 / D)),
    ("hexagonal", hexagonal(6, 6, D), (0.63 / D, 0.0)),
    ("hexagonal", hexagonal(6, 6, D), (0.0, 0.55 / D)),
]


@pytest.mark.parametrize("name, bases, k", WAVES)
def test_plane_wave_on_a_lattice_is_recovered(name, bases, k):
    switch = plane_wave(bases, k)
    summary = carpet_observables(switch, bases, T_FROM, T_END)
    assert summary["lattice"] == f"{name} lattice"
    assert_wave(summary, k)
    # the mean lag along each lattice vector is minus k . a_j (a row's kappa = -lag / d)
    axes = np.asarray(summary["lattice_vectors"])
    assert summary["axis_lags"] == pytest.approx(
        ((-(axes @ np.asarray(k))) + 0.5) % 1.0 - 0.5, abs=1e-9)
    assert summary["kuramoto_mean"] < 0.5  # a wave of these k spreads the phases
    # locked from the start of the phase grid: the latest first switch
    assert summary["locked_from_t"] == pytest.approx(max(s[0] for s in switch))
    json.dumps(summary, allow_nan=False)


def test_a_wave_beyond_the_aliasing_limit_is_reported_as_its_shortest_alias():
    bases = square(6, 6, D)
    summary = carpet_observables(plane_wave(bases, (0.6 / D, 0.0)), bases, T_FROM, T_END)
    assert_wave(summary, (-0.4 / D, 0.0))  # k - b1: the same phase at every base
    hexa = hexagonal(6, 6, D)
    b2 = np.array([0.0, 2 / math.sqrt(3) / D])  # a reciprocal vector of the hexagonal lattice
    k = np.array([0.1 / D, 0.2 / D])
    assert_wave(carpet_observables(plane_wave(hexa, k + b2), hexa, T_FROM, T_END), k)


def test_a_noisy_wave_at_the_zone_edge_has_one_mean_and_a_small_spread():
    bases = square(6, 6, D)
    k = np.array([0.498 / D, 0.0])  # 0.002 cycles per lattice step inside the zone's edge
    rng = np.random.default_rng(2)
    switch = [np.sort(s + rng.normal(0.0, 0.03, s.size)) for s in plane_wave(bases, k)]
    t, ph, window = phase_grid(switch, T_FROM, T_END)
    k_t = fit_wave_vector(ph[window], carpet_geometry(bases))[0]
    assert 0.05 < np.mean(k_t[:, 0] < 0) < 0.95  # samples on both sides of the edge
    summary = carpet_observables(switch, bases, T_FROM, T_END)
    assert summary["wave_state"] == "metachronal wave"
    # least squares on 36 filaments with 0.03-cycle jitter: sd(k . a) ~ 0.0015 cycles
    assert abs(summary["wave_vector"][0]) * D == pytest.approx(0.498, abs=0.005)
    assert np.all(np.asarray(summary["wave_vector_spread"]) * D < 0.005)
    assert abs(summary["wave_angle_deg"]) % 180 == pytest.approx(0.0, abs=1.0)
    assert summary["wave_angle_spread_deg"] < 1.0  # not the 180-degree flips of the aliases


def test_lattice_recognition_and_bonds():
    g = carpet_geometry(square(4, 3, 0.5))
    assert g.kind == "square lattice" and g.axes.tolist() == [[0.5, 0.0], [0.0, 0.5]]
    assert len(g.bonds) == 3 * 3 + 4 * 2  # bonds along x and along y
    g = carpet_geometry(hexagonal(4, 4, 1.0))
    assert g.kind == "hexagonal lattice"
    assert g.axes == pytest.approx(np.array([[1.0, 0.0], [0.5, math.sqrt(3) / 2]]))
    assert carpet_geometry(square(4, 3, 0.5) * [1.0, 1.5]).kind == "lattice"  # rectangular
    assert carpet_geometry(square(5, 1, 0.5)).kind == "row"


def test_row_along_x_agrees_with_the_row_observables_and_along_y_reports_ky():
    bases = square(8, 1, D)
    k = (0.3 / D, 0.0)
    switch = plane_wave(bases, k)
    summary = carpet_observables(switch, bases, T_FROM, T_END)
    assert_wave({**summary, "note": None}, k)
    assert "collinear" in summary["note"]
    row = row_observables(switch, bases[:, 0], T_FROM, T_END)
    assert summary["wave_vector"][0] == pytest.approx(row["wave_number"], abs=K_TOLERANCE)
    column = square(1, 8, D)
    summary = carpet_observables(plane_wave(column, (0.0, -0.2 / D)), column, T_FROM, T_END)
    assert_wave({**summary, "note": None}, (0.0, -0.2 / D))
    assert summary["wave_angle_deg"] == pytest.approx(-90.0)


def test_scattered_bases():
    rng = np.random.default_rng(4)
    bases = np.stack(np.meshgrid(np.arange(6.0), np.arange(6.0)), -1).reshape(-1, 2)
    bases = D * (bases + rng.uniform(-0.2, 0.2, bases.shape))  # no lattice
    k = (0.25 / D, -0.1 / D)
    summary = carpet_observables(plane_wave(bases, k), bases, T_FROM, T_END)
    assert summary["lattice"] == "scattered" and summary["lattice_vectors"] is None
    assert summary["axis_lags"] is None
    assert_wave(summary, k)


def test_noisy_wave_is_recovered_within_its_noise():
    bases = square(8, 8, D)
    k = np.array([0.12 / D, 0.2 / D])
    sigma = 0.02  # cycles of phase noise per filament (a fixed offset)
    offsets = np.random.default_rng(7).normal(0.0, sigma, len(bases))
    summary = carpet_observables(plane_wave(bases, k, offsets=offsets), bases, T_FROM, T_END)
    assert summary["wave_state"] == "metachronal wave"
    # least squares: sd(k) = sigma / (sqrt(F) sd(x)) = 0.02 / (8 * 1.6) ~ 0.0016 per l
    assert summary["wave_vector"] == pytest.approx(k, abs=0.005)
    assert summary["fit_resultant"] == pytest.approx(math.exp(-2 * math.pi**2 * sigma**2),
                                                     abs=0.005)


@pytest.mark.parametrize("bases", [square(8, 8, D), hexagonal(6, 6, D)])
def test_synchronized_carpet(bases):
    summary = carpet_observables(plane_wave(bases, (0.0, 0.0), period=0.8), bases, T_FROM,
                                 T_END)
    assert summary["wave_state"] == "in phase"
    assert summary["wave_vector"] == pytest.approx([0.0, 0.0], abs=K_TOLERANCE)
    assert summary["kuramoto_mean"] == pytest.approx(1.0, abs=1e-12)
    assert summary["kuramoto_end"] == pytest.approx(1.0, abs=1e-12)
    assert summary["fit_resultant"] == pytest.approx(1.0, abs=1e-12)
    assert summary["wave_angle_deg"] is None and summary["wavelength"] is None
    assert summary["axis_lags"] == pytest.approx([0.0, 0.0], abs=1e-12)


@pytest.mark.parametrize("bases", [square(4, 4, D), square(8, 8, D), hexagonal(8, 8, D)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_phases_claim_no_wave(bases, seed):
    rng = np.random.default_rng(seed)
    offsets = rng.random(len(bases))
    periods = 1.0 + 0.05 * rng.standard_normal(len(bases))  # and slowly drifting apart
    switch = [plane_wave(bases[i:i + 1], (0, 0), period=p, offsets=[c])[0]
              for i, (p, c) in enumerate(zip(periods, offsets, strict=True))]
    summary = carpet_observables(switch, bases, T_FROM, T_END)
    assert summary["wave_state"] == "no plane wave"
    assert summary["wave_angle_deg"] is None and summary["wavelength"] is None
    assert summary["fit_resultant"] < min(WAVE_FIT_MIN, 0.75)
    # the 99th percentile of R_fit of random phases: 0.74 at F = 16, 0.40 at F = 64
    assert summary["fit_null_level"] < (0.8 if len(bases) == 16 else 0.45)
    assert summary["kuramoto_mean"] < 0.5
    assert summary["locked_from_t"] is None  # the lags drift
    json.dumps(summary, allow_nan=False)


def test_fit_of_random_phases_is_the_best_plane_and_near_its_null_level():
    bases = square(8, 8, D)
    geometry = carpet_geometry(bases)
    phases = np.random.default_rng(11).random((400, 64))
    r_fit = fit_wave_vector(phases, geometry)[2]
    # at least as good as the best of the 64 discrete Fourier modes of the lattice
    m = np.arange(8) / 8 / D
    modes = np.stack(np.meshgrid(m, m), -1).reshape(-1, 2)
    dft = np.abs(np.exp(2j * np.pi * (phases[:, None, :] + (modes @ bases.T)[None])).mean(-1))
    assert np.all(r_fit >= dft.max(axis=1) - 1e-12)
    # the largest of M nearly independent resultants of F unit vectors, M between F and 8 F:
    # F |mean|^2 is exponential of mean 1, so the median of the largest is
    # sqrt((ln M - ln ln 2) / F): 0.266 for M = F, 0.321 for M = 8 F
    f = len(bases)
    level = [math.sqrt((math.log(m) - math.log(math.log(2))) / f) for m in (f, 8 * f)]
    assert level[0] < np.median(r_fit) < level[1]


def test_too_few_switches_report_nothing():
    bases = square(3, 3, D)
    switch = plane_wave(bases, (0.1, 0.0))
    switch[4] = switch[4][:1]  # one filament switches once
    for summary in (carpet_observables(switch, bases, T_FROM, T_END),
                    # every filament stops switching before the window
                    carpet_observables([s[s < 3.0] for s in plane_wave(bases, (0.1, 0))],
                                       bases, T_FROM, T_END),
                    carpet_observables(switch[:1], bases[:1], T_FROM, T_END)):
        assert all(summary[key] is None for key in CARPET_KEYS)
        assert summary["note"].startswith("not measured")
        json.dumps(summary, allow_nan=False)


@pytest.mark.parametrize("bases, message", [
    (np.zeros((3, 3)), "bases must have shape (F, 2), got (3, 3)"),
    ([[0.0, 0.0], [1.0, np.nan], [2.0, 0.0]], "bases must be finite positions (x, y)"),
    ([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]],
     "bases must be distinct, got filaments 1 and 3 both at (0, 0)"),
    ([[0.0, 0.0], [1.0, 0.0]], "bases must hold one position per filament: 3 filaments, "
                               "2 bases"),
])
def test_bad_bases_are_refused_in_one_line(bases, message):
    switch = plane_wave(np.zeros((3, 2)), (0.0, 0.0))
    with pytest.raises(ParameterError) as info:
        carpet_observables(switch, bases, T_FROM, T_END)
    assert str(info.value) == message


def test_a_two_by_two_carpet_is_not_tested_for_a_wave():
    bases = square(2, 2, D)
    summary = carpet_observables(plane_wave(bases, (0.1, 0.2)), bases, T_FROM, T_END)
    assert summary["wave_state"].startswith("not tested: 4 filaments leave 1 degrees")
    assert summary["wave_vector"] == pytest.approx([0.1, 0.2], abs=K_TOLERANCE)  # still its lags
    assert summary["wave_angle_deg"] is None and summary["wavelength"] is None


def test_lock_time_of_a_wave_settling_from_random_phases():
    bases = square(5, 4, D)
    k, tau = np.array([0.15 / D, -0.1 / D]), 2.0
    offsets = np.random.default_rng(5).uniform(-0.25, 0.25, len(bases))
    t_end = 30.0
    summary = carpet_observables(settling_wave(bases, k, offsets, tau, t_end), bases, 20.0,
                                 t_end)
    assert summary["wave_vector"] == pytest.approx(k, abs=1e-6)
    # the lag of bond (p, q) is off its final value by (o_q - o_p) exp(-t / tau)
    geometry = carpet_geometry(bases)
    p, q = geometry.bonds.T
    expected = tau * math.log(np.abs(offsets[q] - offsets[p]).max() / LOCK_TOLERANCE)
    # within a tenth of a beat: event phases are chords of the exponential between switches
    assert summary["locked_from_t"] == pytest.approx(expected, abs=0.1)
    assert summary["kuramoto_end"] == pytest.approx(np.abs(np.exp(
        -2j * np.pi * (bases @ k)).mean()), abs=1e-3)


def test_event_phase_field_is_the_row_one():
    # the phase field of a carpet is the event phase of every filament (row.event_phases)
    bases = square(3, 2, D)
    switch = plane_wave(bases, (0.1, 0.3))
    t = np.array([4.0, 4.25])
    ph = event_phases(t, switch)
    assert np.diff(ph, axis=0) == pytest.approx(np.full((1, 6), 0.25))
    assert ph[0] - ph[0, 0] == pytest.approx(-(bases - bases[0]) @ np.array([0.1, 0.3]))


@pytest.mark.parametrize("bases, k", [(square(6, 6, D), (0.2, 0.1)),
                                      (hexagonal(6, 6, D), (0.0, 0.3)),
                                      (square(6, 1, D), (0.3, 0.0))])
def test_carpet_figure_is_written(tmp_path, bases, k):
    offsets = np.random.default_rng(1).uniform(-0.2, 0.2, len(bases))
    switch = settling_wave(bases, np.asarray(k), offsets, 1.5, T_END)
    path = carpet_figure(switch, bases, tmp_path / "carpet.png", T_FROM, T_END, title="test")
    assert path.exists() and path.stat().st_size > 20_000


def test_carpet_figure_of_an_unmeasured_carpet_is_written(tmp_path):
    bases = square(2, 2, D)
    switch = [s[:1] for s in plane_wave(bases, (0.0, 0.0))]
    path = carpet_figure(switch, bases, tmp_path / "carpet.png", T_FROM, T_END)
    assert path.exists() and path.stat().st_size > 0
