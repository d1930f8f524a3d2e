"""A broken plugin: Heun's method with mis-weighted stages, y + h (0.6 k1 + 0.4 k2) instead
of y + h (k1 + k2) / 2 (b2 c2 = 0.4 != 1/2: only first order), which claims order 2.
verify's convergence_dt must fail it."""

from __future__ import annotations

from stokesfil.integrators.base import MethodInfo


class BrokenHeun:
    info = MethodInfo("broken-heun", 2, "explicit", False,
                      "mis-weighted Heun, order 1 claiming 2 (a test plugin)",
                      default_dt=1e-5, kind="plugin", stability_radius=2.0)

    def step(self, ode, alpha, t, y, h):
        k1 = ode.rhs(t, y, alpha)
        k2 = ode.rhs(t + h, y + h * k1, alpha)
        return y + h * (0.6 * k1 + 0.4 * k2), None


STOKESFIL_INTEGRATORS = [BrokenHeun()]
