"""Heun's method with the Euler step as its embedded order-1 estimate: an adaptive plugin
``heun-euler`` (the contract of stokesfil.integrators.plugins), its step chosen by the
package's controller from |y_heun - y_euler|. Explicit: it is not graded by convergence_dt
(whose fixed steps T / n for adaptive methods are beyond an explicit method's stability
limit), but runs in run, work-precision and sweep.

    stokesfil run --plugin tests/plugins/heun_euler.py --integrator heun-euler --rtol 1e-6
"""

from __future__ import annotations

import numpy as np

from stokesfil.integrators.base import MethodInfo


class HeunEuler:
    info = MethodInfo("heun-euler", 2, "explicit", True,
                      "Heun's method with an embedded Euler estimate (a test plugin)",
                      default_dt=1e-5, default_rtol=1e-5, kind="plugin", error_order=1,
                      constant_step=False)

    def step(self, ode, alpha, t, y, h):
        k1 = ode.rhs(t, y, alpha)
        y_euler = y + h * k1
        y_new = y + 0.5 * h * (k1 + ode.rhs(t + h, y_euler, alpha))
        rtol, atol = ode.tolerances
        scale = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
        return y_new, float(np.sqrt(np.mean(((y_new - y_euler) / scale) ** 2)))


STOKESFIL_INTEGRATORS = [HeunEuler()]
