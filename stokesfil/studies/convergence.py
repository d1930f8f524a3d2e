"""Observed order of convergence on a refinement sequence.

Used by the integrator tests and the verification studies (one implementation of the idea).
:func:`observed_order` works from errors against a reference and follows DiffEqDevTools
(mean of log ratios over successive halvings) and diffrax (least-squares slope of log error
against log step); both are returned. :func:`grid_convergence` works without a reference,
from the values on the three finest levels: apparent order, Richardson extrapolation and the
grid convergence index (Celik et al. 2008).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def observed_order(steps, errors) -> dict[str, float | list[float]]:
    """Orders from steps h_i (any ratio) and errors e_i.

    Returns {"local": [log(e_i/e_{i+1}) / log(h_i/h_{i+1})], "mean": mean of local,
    "slope": least-squares slope of log e against log h}.
    """
    h = np.asarray(steps, dtype=float)
    e = np.asarray(errors, dtype=float)
    if h.size != e.size or h.size < 2:
        raise ValueError("need at least two (step, error) pairs of equal length")
    if np.any(e <= 0) or not np.all(np.isfinite(e)):
        raise ValueError(f"errors must be finite and positive, got {e}")
    local = np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])
    slope = float(np.polyfit(np.log(h), np.log(e), 1)[0])
    return {"local": local.tolist(), "mean": float(local.mean()), "slope": slope}


def state_difference(y_a: np.ndarray, y_b: np.ndarray) -> float:
    """Max-norm difference of two states (node positions in units of l)."""
    return float(np.max(np.abs(np.asarray(y_a) - np.asarray(y_b))))


#: the criterion of the status "converging" (:func:`grid_convergence`): the differences
#: shrink monotonically, the fine level's GCI is at most this fraction ...
CONVERGED_MAX_GCI = 0.1
#: ... and the asymptotic ratio GCI_32 / (r21^p GCI_21) is within this of 1 (the three
#: levels are in the asymptotic range, where the extrapolation and the GCI hold)
ASYMPTOTIC_TOLERANCE = 0.1


def criterion_text(max_gci: float = CONVERGED_MAX_GCI,
                   asymptotic_tolerance: float = ASYMPTOTIC_TOLERANCE) -> str:
    """The criterion of "converging", as the study outputs state it."""
    return (f"an observable is \"converging\" when the differences between the three finest "
            f"levels shrink monotonically, GCI(fine) <= {100 * max_gci:g} % and the asymptotic "
            f"ratio is within {asymptotic_tolerance:g} of 1; differences that shrink without "
            f"meeting the rest are \"shrinking\", not converging")


@dataclass(frozen=True)
class GridConvergence:
    """Three-level solution verification of one observable (Celik et al., J. Fluids Eng.
    130, 078001, 2008: Richardson extrapolation with Roache's grid convergence index).

    Levels are numbered from the finest: h1 < h2 < h3 with values phi1, phi2, phi3.
    status : "converging" (the criterion of :func:`criterion_text`: differences shrink
        monotonically, GCI_21 <= max_gci, asymptotic ratio within asymptotic_tolerance of
        1), "shrinking" (they shrink monotonically but miss the rest of the criterion),
        "oscillatory" (they shrink and change sign), "not converging" (they do not shrink),
        "unchanged" (all three values equal: the observable does not depend on the parameter)
    order : apparent order p (None unless converging, shrinking or oscillatory)
    extrapolated : phi_ext = (r21^p phi1 - phi2) / (r21^p - 1)
    relative_error : e_a = |(phi1 - phi2) / phi1|; extrapolated_error = |(phi_ext - phi1) /
        phi_ext|
    gci_fine : GCI_21 = F_s e_a / (r21^p - 1), the fine level's uncertainty as a fraction
    asymptotic_ratio : GCI_32 / (r21^p GCI_21), near 1 in the asymptotic range
    growth : |phi1 - phi2| / |phi2 - phi3| (> 1 means the differences grow per level)
    """

    h: tuple[float, float, float]
    values: tuple[float, float, float]
    status: str
    order: float | None
    extrapolated: float | None
    relative_error: float | None
    extrapolated_error: float | None
    gci_fine: float | None
    asymptotic_ratio: float | None
    growth: float | None
    safety_factor: float
    message: str


def grid_convergence(h, values, safety_factor: float = 1.25, max_iterations: int = 100,
                     max_gci: float = CONVERGED_MAX_GCI,
                     asymptotic_tolerance: float = ASYMPTOTIC_TOLERANCE) -> GridConvergence:
    """The three-level procedure of Celik et al. (2008) on the three finest levels.

    h : level sizes (step, 1/N, ...), any order, at least three; values : the observable at
    each. The ratios r21 = h2/h1 and r32 = h3/h2 need not be equal (the apparent order is
    then found by fixed-point iteration, as in the reference). Never divides by zero: equal
    values give status "unchanged", growing differences "not converging" with their growth.
    """
    h = np.asarray(h, dtype=float)
    phi = np.asarray(values, dtype=float)
    if h.size != phi.size or h.size < 3:
        raise ValueError("need at least three (h, value) pairs of equal length")
    order_idx = np.argsort(h)[:3]
    (h1, h2, h3), (f1, f2, f3) = h[order_idx], phi[order_idx]
    if not (0 < h1 < h2 < h3) or not np.all(np.isfinite([f1, f2, f3])):
        raise ValueError(f"levels must be distinct, positive and finite, got h={h}, {phi}")
    r21, r32 = h2 / h1, h3 / h2
    e21, e32 = f2 - f1, f3 - f2
    base = dict(h=(float(h1), float(h2), float(h3)), values=(float(f1), float(f2), float(f3)),
                safety_factor=float(safety_factor))
    none = dict(order=None, extrapolated=None, relative_error=None, extrapolated_error=None,
                gci_fine=None, asymptotic_ratio=None)
    if e21 == 0.0 and e32 == 0.0:
        return GridConvergence(**base, **none, status="unchanged", growth=0.0,
                               message="unchanged: the three finest levels give equal values")
    if e32 == 0.0 or abs(e21) >= abs(e32):
        growth = math.inf if e32 == 0.0 else abs(e21 / e32)
        return GridConvergence(
            **base, **none, status="not converging", growth=growth,
            message=f"not converging: differences grow by {growth:.3g}x per level")
    ratio = e32 / e21
    sign = 1.0 if ratio > 0 else -1.0
    p = _apparent_order(ratio, r21, r32, sign, max_iterations)
    extrapolated = (r21 ** p * f1 - f2) / (r21 ** p - 1.0)
    e_a = abs(e21 / f1) if f1 != 0 else math.inf
    e_ext = abs((extrapolated - f1) / extrapolated) if extrapolated != 0 else math.inf
    gci21 = safety_factor * e_a / (r21 ** p - 1.0)
    gci32 = safety_factor * (abs(e32 / f2) if f2 != 0 else math.inf) / (r32 ** p - 1.0)
    asymptotic = gci32 / (r21 ** p * gci21) if gci21 > 0 else None
    missed = []  # the parts of the criterion of "converging" that these levels miss
    if not gci21 <= max_gci:
        missed.append(f"GCI(fine) = {100 * gci21:.3g} % > {100 * max_gci:g} %")
    if asymptotic is None or not abs(asymptotic - 1.0) <= asymptotic_tolerance:
        shown = "undefined" if asymptotic is None else f"{asymptotic:.3g}"
        missed.append(f"asymptotic ratio {shown} not within {asymptotic_tolerance:g} of 1")
    if sign < 0:
        status = "oscillatory"
    else:
        status = "shrinking" if missed else "converging"
    return GridConvergence(
        **base, status=status, order=p, extrapolated=extrapolated, relative_error=e_a,
        extrapolated_error=e_ext, gci_fine=gci21, asymptotic_ratio=asymptotic,
        growth=abs(e21 / e32),
        message=f"{status}: p = {p:.3g}, extrapolated {extrapolated:.6g}, "
                f"GCI(fine) = {100 * gci21:.3g} %"
                + (f" (not converging by the criterion: {'; '.join(missed)})"
                   if status == "shrinking" else ""))


def _apparent_order(ratio: float, r21: float, r32: float, sign: float,
                    max_iterations: int) -> float:
    """Solve p ln r21 = |ln|e32/e21| + ln((r21^p - s) / (r32^p - s))| (Celik et al. eq. 3).

    The reference's fixed-point iteration converges for near-equal ratios (one step when
    r21 = r32); for very unequal ratios it can cycle, so the root is then bracketed and
    found by Brent's method.
    """
    def residual(p: float) -> float:
        q = math.log((r21 ** p - sign) / (r32 ** p - sign))
        return p * math.log(r21) - abs(math.log(abs(ratio)) + q)

    p = math.log(abs(ratio)) / math.log(r21)
    for _ in range(max_iterations):
        q = math.log((r21 ** p - sign) / (r32 ** p - sign))
        p_new = abs(math.log(abs(ratio)) + q) / math.log(r21)
        if abs(p_new - p) < 1e-13 * max(1.0, p):
            return p_new
        p = p_new
    from scipy.optimize import brentq

    grid = np.geomspace(1e-3, 50.0, 200)
    values = [residual(x) for x in grid]
    for a, b, fa, fb in zip(grid, grid[1:], values, values[1:], strict=False):
        if fa == 0.0:
            return float(a)
        if fa * fb < 0:
            return float(brentq(residual, a, b, xtol=1e-14))
    raise ValueError("no apparent order found in (0, 50]: the levels are not in a "
                     "power-law regime")
