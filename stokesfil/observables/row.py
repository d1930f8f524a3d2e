"""Observables of a row of filaments (many oscillators): phase lags, the metachronal wave,
the Kuramoto order parameter and when the row locks.

Pure functions of each filament's left-switch times (one per beat) and the base positions
(F,), so this module imports nothing of the package. The phase used is the *event phase*:
phi_k rises by exactly 1 from one left switch of filament k to the next, linearly in time
(the shape phase of :func:`stokesfil.observables.phases` is not uniform in time within a
beat, so lags between it would oscillate within every beat). Conventions:

- lag_k = phi_{k+1} - phi_k wrapped to [-0.5, 0.5) cycles (k = 1 .. F - 1, filaments in the
  order of their bases along x), averaged over the window as a circular mean;
- a metachronal wave phi(x, t) = omega t - kappa x has lag = -kappa d, so its wave number
  is kappa = -mean lag / d (cycles per l) and its crests travel towards +x when kappa > 0;
- the Kuramoto order parameter R(t) = |mean_k exp(2 pi i phi_k(t))| is 1 when all filaments
  have one phase and 0 for phases spread evenly (a wave of a whole number of wavelengths);
- the row has locked at the earliest sample after which every lag stays within
  ``LOCK_TOLERANCE`` cycles of its circular mean over the window;
- a pair's *locked phase lag* (:func:`phase_lag`) is the same lag phi_2 - phi_1 of its two
  filaments: its circular mean and circular standard deviation over the window, the means
  over the window's third and fourth quarters (their difference is the drift), and whether
  it is locked: spread and drift both below ``LAG_LOCK_SPREAD``. Unlike Q it tells a lag of
  0.3 cycles from a mixture of in- and anti-phase beats that happens to give the same Q.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: a lag that stays within this many cycles of its window mean counts as locked
LOCK_TOLERANCE = 0.02
#: a pair's lag is locked when its circular standard deviation over the window and its drift
#: (the change of its circular mean from the window's third to its fourth quarter) are both
#: below this many cycles
LAG_LOCK_SPREAD = 0.02
#: locked lags of one (d, M_b) from different starts belong to one cluster when they are
#: joined by gaps of at most this many cycles round the circle (2.5 times the lock bound)
LAG_CLUSTER_GAP = 0.05


def wrap(x: np.ndarray) -> np.ndarray:
    """Phase differences wrapped to [-0.5, 0.5) cycles."""
    return (np.asarray(x, dtype=float) + 0.5) % 1.0 - 0.5


def circular_mean(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """Circular mean of phases x (cycles) along axis, in [-0.5, 0.5)."""
    z = np.exp(2j * np.pi * np.asarray(x, dtype=float)).mean(axis=axis)
    return wrap(np.angle(z) / (2 * np.pi))


def circular_spread(x: np.ndarray) -> float:
    """Circular standard deviation sqrt(-2 ln R) / (2 pi) of phases x (cycles), R the length
    of their mean resultant: 0 for identical phases, about the ordinary standard deviation
    for a narrow spread, infinite for phases spread evenly round the circle."""
    r = float(np.abs(np.exp(2j * np.pi * np.asarray(x, dtype=float)).mean()))
    return math.inf if r <= 0.0 else math.sqrt(max(0.0, -2.0 * math.log(min(r, 1.0)))) / (
        2 * math.pi)


def neighbour_lags(phases: np.ndarray) -> np.ndarray:
    """lag_k(t) = phi_{k+1} - phi_k, wrapped, shape (S, F - 1)."""
    return wrap(np.diff(phases, axis=1))


def kuramoto(phases: np.ndarray) -> np.ndarray:
    """R(t) = |mean_k exp(2 pi i phi_k)|, shape (S,)."""
    return np.abs(np.exp(2j * np.pi * phases).mean(axis=1))


def lock_time(t: np.ndarray, lags: np.ndarray, window: np.ndarray,
              tolerance: float = LOCK_TOLERANCE) -> float | None:
    """Earliest sample time after which every lag stays within ``tolerance`` of its circular
    mean over the ``window`` samples (bool (S,)); None if the lags still wander at the end."""
    if lags.shape[1] == 0 or not window.any():
        return None
    mean = circular_mean(lags[window], axis=0)
    off = np.abs(wrap(lags - mean)).max(axis=1) > tolerance
    bad = np.flatnonzero(off)
    if bad.size == 0:
        return float(t[0])
    if bad[-1] == t.size - 1:
        return None
    return float(t[bad[-1] + 1])


#: samples per mean beat of the event-phase grid
SAMPLES_PER_BEAT = 40


def event_phases(t: np.ndarray, switch_times: list[np.ndarray]) -> np.ndarray:
    """phi_k(t) (S, F) in cycles, unwrapped: k's left switches at phi = 0, 1, 2, ... and
    linear in between; NaN before the first and after the last switch of a filament."""
    out = np.full((np.size(t), len(switch_times)), np.nan)
    for k, times in enumerate(switch_times):
        times = np.asarray(times, dtype=float)
        if times.size >= 2:
            inside = (t >= times[0]) & (t <= times[-1])
            out[inside, k] = np.interp(t[inside], times, np.arange(times.size, dtype=float))
    return out


def phase_grid(switch_times: list[np.ndarray], t_from: float,
               t_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t (S,), event phases (S, F), window (S,) bool: t >= t_from) on a uniform grid over
    the span where every filament has an event phase (between the latest first switch and
    the earliest last one), SAMPLES_PER_BEAT per mean beat; empty when there is none."""
    firsts = [np.asarray(s)[0] for s in switch_times if np.size(s) >= 2]
    lasts = [np.asarray(s)[-1] for s in switch_times if np.size(s) >= 2]
    if len(firsts) < len(switch_times):
        return np.zeros(0), np.zeros((0, len(switch_times))), np.zeros(0, bool)
    lo, hi = max(firsts), min(lasts, default=t_end)
    beats = np.mean([np.diff(np.asarray(s)).mean() for s in switch_times])
    if not hi > lo:
        return np.zeros(0), np.zeros((0, len(switch_times))), np.zeros(0, bool)
    t = np.linspace(lo, hi, max(3, int(SAMPLES_PER_BEAT * (hi - lo) / beats) + 1))
    return t, event_phases(t, switch_times), t >= t_from


def row_observables(switch_times: list[np.ndarray], bases: np.ndarray, t_from: float,
                    t_end: float) -> dict[str, Any]:
    """What summary.json reports for a row over the window [t_from, T] (module docstring):
    per-neighbour mean lags and their drift over time, the wave number and its spread
    over the neighbours, the wave's direction, mean and final Kuramoto R, the lock time.
    switch_times: each filament's left-switch times; bases: their x (F,)."""
    order = np.argsort(bases)
    x = np.asarray(bases, dtype=float)[order]
    t, ph, window = phase_grid([switch_times[k] for k in order], t_from, t_end)
    if ph.shape[1] < 2 or window.sum() < 2:
        return {"note": "not measured: the row needs every filament to switch at least "
                        "twice, with a common span of event phases inside [T*, T]"}
    lags = neighbour_lags(ph)
    mean_lags = circular_mean(lags[window], axis=0)
    lag_drift = np.abs(wrap(lags[window] - mean_lags)).max(axis=0)
    spacing = np.diff(x)
    kappa = -mean_lags / spacing
    mean_kappa = float(np.mean(kappa))
    r = kuramoto(ph)
    direction = ("none (in phase)" if abs(mean_kappa) < 1e-3 else
                 "+x" if mean_kappa > 0 else "-x")
    return {
        "filament_order": [int(k) for k in order],
        "neighbour_lags": [float(v) for v in mean_lags],
        "neighbour_lag_drift": [float(v) for v in lag_drift],
        "wave_number": mean_kappa,
        "wave_number_spread": float(np.std(kappa)),
        "wave_number_units": "cycles per l (kappa = -lag / d)",
        "wavelength": (math.inf if mean_kappa == 0 else float(1.0 / abs(mean_kappa))),
        "wave_direction": direction,
        "kuramoto_mean": float(np.mean(r[window])),
        "kuramoto_end": float(r[-1]),
        "locked_from_t": lock_time(t, lags, window),
        "lock_tolerance": LOCK_TOLERANCE,
        "phase": "event phase (linear between left switches)",
        "window": [float(t[window][0]), float(t[window][-1])],
    }


def phase_lag(first: np.ndarray, second: np.ndarray, t_from: float,
              t_end: float) -> dict[str, Any]:
    """The locked phase lag of two filaments over the window [t_from, t_end] (module
    docstring): ``first``, ``second`` their left-switch times. Keys: ``lag_mean`` (circular
    mean of phi_2 - phi_1, cycles in [-0.5, 0.5); 0 in phase, -0.5 anti-phase), ``lag_spread``
    (circular standard deviation, cycles), ``lag_q3`` / ``lag_q4`` (circular means over the
    window's third and fourth quarters), ``lag_drift`` (their wrapped difference),
    ``lag_locked`` (spread and |drift| below LAG_LOCK_SPREAD), ``lag_locked_from_t`` (earliest
    time after which the lag stays within LOCK_TOLERANCE of its window mean, or None). With a
    note and every value None when the two filaments do not both switch twice in a common
    span reaching into the window: nothing is reported that was not measured."""
    t, ph, window = phase_grid([first, second], t_from, t_end)
    keys = ("lag_mean", "lag_spread", "lag_q3", "lag_q4", "lag_drift", "lag_locked",
            "lag_locked_from_t")
    quarter = 0.25 * (t_end - t_from)
    q3 = window & (t >= t_from + 2 * quarter) & (t < t_from + 3 * quarter)
    q4 = window & (t >= t_from + 3 * quarter)
    if window.sum() < 2 or q3.sum() < 2 or q4.sum() < 2:
        return {**dict.fromkeys(keys), "lag_note": (
            "lag not measured: both filaments must switch at least twice, with a common span "
            f"of event phases covering the last half of [T*, T] = [{t_from:.4g}, {t_end:.4g}]")}
    lag = neighbour_lags(ph)[:, 0]
    mean = float(circular_mean(lag[window]))
    spread = circular_spread(lag[window])
    lag_q3, lag_q4 = float(circular_mean(lag[q3])), float(circular_mean(lag[q4]))
    drift = float(wrap(lag_q4 - lag_q3))
    return {"lag_mean": mean, "lag_spread": spread, "lag_q3": lag_q3, "lag_q4": lag_q4,
            "lag_drift": drift,
            "lag_locked": bool(spread < LAG_LOCK_SPREAD and abs(drift) < LAG_LOCK_SPREAD),
            "lag_locked_from_t": lock_time(t, lag[:, None], window), "lag_note": None}


def lag_clusters(lags: np.ndarray, gap: float = LAG_CLUSTER_GAP) -> list[dict[str, Any]]:
    """The distinct lags among ``lags`` (cycles, e.g. the locked lags of one (d, M_b) from
    many starts): sorted round the circle, split wherever two neighbours are more than
    ``gap`` apart (single linkage on the circle). Each cluster as {"lag": circular mean,
    "count", "spread": circular standard deviation}, most populated first; [] for none.
    Two clusters of two or more starts each mean more than one lag is stable there."""
    x = np.sort(wrap(np.asarray(lags, dtype=float).ravel()))
    if x.size == 0:
        return []
    gaps = np.diff(np.concatenate([x, [x[0] + 1.0]]))  # the last gap wraps round
    cuts = np.flatnonzero(gaps > gap)
    if cuts.size == 0:
        groups = [x]
    else:  # start after the first cut so that no cluster straddles the wrap
        start = int(cuts[0]) + 1
        order, after = np.roll(x, -start), np.roll(gaps, -start)  # after[i]: gap after order[i]
        groups = np.split(order, np.flatnonzero(after[:-1] > gap) + 1)
    out = [{"lag": float(circular_mean(g)), "count": int(g.size),
            "spread": circular_spread(g)} for g in groups if g.size]
    return sorted(out, key=lambda c: (-c["count"], c["lag"]))
