"""A user's own integrator, written outside the package: Heun's method (explicit
trapezoidal rule, order 2) at a fixed step, registered as the plugin ``heun`` (the contract
of stokesfil.integrators.plugins). tests/plugins/heun_euler.py adds the adaptive variant.

    stokesfil run --plugin tests/plugins/heun.py --integrator heun --T 0.5
"""

from __future__ import annotations

from stokesfil.integrators.base import MethodInfo


def heun_step(ode, alpha, t, y, h, b=(0.5, 0.5)):
    """One Heun step; returns (y_new, y_euler). b: the weights of the two stages."""
    k1 = ode.rhs(t, y, alpha)
    y_euler = y + h * k1
    k2 = ode.rhs(t + h, y_euler, alpha)
    return y + h * (b[0] * k1 + b[1] * k2), y_euler


class Heun:
    info = MethodInfo("heun", 2, "explicit", False, "Heun's method (a test plugin)",
                      default_dt=1e-5, kind="plugin", stability_radius=2.0)

    def step(self, ode, alpha, t, y, h):
        y_new, _ = heun_step(ode, alpha, t, y, h)
        return y_new, None


STOKESFIL_INTEGRATORS = [Heun()]
