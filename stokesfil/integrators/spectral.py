"""Spectral estimate of an explicit method's largest stable step: the step at which some
eigenvalue lambda of the RHS Jacobian leaves the method's stability region, |R(h lambda)| <= 1.
"""

from __future__ import annotations

import numpy as np

from .. import problem

#: stability polynomials R(z) of the explicit methods, by name
STABILITY_POLYNOMIALS = {
    "euler": np.polynomial.Polynomial([1.0, 1.0]),
    "rk4": np.polynomial.Polynomial([1.0, 1.0, 1 / 2, 1 / 6, 1 / 24]),
}


def rhs_eigenvalues(system, alpha, y) -> np.ndarray:
    """Eigenvalues of the Jacobian A the registered problem hands the methods at y (for
    the filament models the RHS Jacobian with the mobility frozen, M J_f; each hydrodynamic
    model its own: this once called the Stokeslet model's Jacobian for every system, which
    gave slender-body scenes the Stokeslet limit, 5.4e-5 instead of 4.6e-7 at N = 40)."""
    fns = problem.functions_of(system)
    work = fns.make_work(system)
    y = np.ascontiguousarray(y, dtype=float)
    n = y.size
    f, jac = np.empty(n), np.empty((n, n))
    fns.rhs_and_jacobian(system, work, np.ascontiguousarray(alpha, dtype=float), y, f, jac)
    return np.linalg.eigvals(jac)


def ray_limit(poly: np.polynomial.Polynomial, lam: complex) -> float:
    """Largest h with |R(s lambda)| <= 1 for all 0 < s <= h (first exit along the ray)."""
    if lam == 0:
        return np.inf
    scale = 1.0 / abs(lam)
    grid = np.linspace(0.0, 8.0, 1601)[1:] * scale
    vals = np.abs(poly(grid * lam))
    bad = np.flatnonzero(vals > 1.0 + 1e-12)
    if bad.size == 0:
        return np.inf
    hi = grid[bad[0]]
    lo = grid[bad[0] - 1] if bad[0] > 0 else 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if abs(poly(mid * lam)) > 1.0 + 1e-12:
            hi = mid
        else:
            lo = mid
    return lo


def spectral_dt_limit(system, alpha, y=None, info=None, method: str | None = None) -> float | None:
    """Min over decaying eigenvalues of the ray limit; None if the method is not explicit.

    y defaults to the straight initial state of the system's filaments (normal to the wall;
    x, y, z for a system of the 3D problem, whose ``base`` is (F, 3): docs/model.md §10).
    """
    name = method if method is not None else getattr(info, "name", None)
    poly = STABILITY_POLYNOMIALS.get(name)
    if poly is None:
        return None
    if y is None:
        n = system.n_segments
        dim = system.base.shape[1]  # 2: (x, z) of the planar problem; 3: (x, y, z)
        y = np.empty((system.n_filaments, n, dim))
        for k in range(system.n_filaments):
            y[k, :, :] = system.base[k]
            y[k, :, dim - 1] += system.ds * np.arange(1, n + 1)
        y = y.ravel()
    lams = rhs_eigenvalues(system, alpha, y)
    # modes with Re(lambda) >= 0 grow in the exact solution too (the drive); they do not
    # limit the step, so only decaying modes count
    decaying = lams[lams.real < -1e-9 * np.abs(lams).max()]
    return float(min(ray_limit(poly, lam) for lam in decaying))
