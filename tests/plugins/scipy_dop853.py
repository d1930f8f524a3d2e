"""A wrapper of another library through sf.ode: scipy's DOP853 (explicit Runge-Kutta of
order 8, Dormand-Prince, its own step-size control and dense output) as the stretch plugin
``scipy-dop853`` (the contract of stokesfil.integrators.plugins). Each stretch between
switches is one ``solve_ivp`` call with the switch functions as terminal events of
direction +1 (scipy locates them on its dense output); the package flips alpha and calls
again from the event state.

    stokesfil run --plugin tests/plugins/scipy_dop853.py --integrator scipy-dop853 \\
        --rtol 1e-8 --Mb 2 --N 8 --T 2
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import DOP853, solve_ivp

from stokesfil.integrators.base import MethodInfo
from stokesfil.integrators.plugins import Stretch


def counting(solver_class, counter: list[int]):
    """solver_class with its accepted steps (successful OdeSolver.step calls) counted in
    counter[0]."""

    class Counting(solver_class):
        def step(self):
            message = super().step()
            if self.status != "failed":
                counter[0] += 1
            return message

    return Counting


class ScipyDOP853:
    info = MethodInfo("scipy-dop853", 8, "explicit", True,
                      "scipy DOP853 through sf.ode, one solve_ivp call per stretch (a test "
                      "plugin)", default_rtol=1e-8, kind="plugin", error_order=7,
                      constant_step=False)

    def stretch(self, ode, alpha, t, y, t_end, t_eval):
        rtol, atol = ode.tolerances

        def event(k):
            def g_k(t, y):
                return float(ode.switch(y, alpha)[k])

            g_k.terminal, g_k.direction = True, float(ode.direction)
            return g_k

        steps = [0]
        sol = solve_ivp(lambda t, y: ode.rhs(t, y, alpha), (t, t_end), y,
                        method=counting(DOP853, steps), t_eval=t_eval, rtol=rtol, atol=atol,
                        events=[event(k) for k in range(ode.n_switches)])
        if sol.status == -1:
            raise RuntimeError(f"DOP853 failed after t={t:g}: {sol.message}")
        t_samples = np.asarray(sol.t, dtype=float)
        y_samples = np.reshape(np.asarray(sol.y, dtype=float), (y.size, t_samples.size)).T
        counts = {"steps": steps[0]}
        if sol.status == 1:  # the earliest terminal event
            t_event, k = min((te[0], k) for k, te in enumerate(sol.t_events) if te.size)
            return Stretch(float(t_event), np.array(sol.y_events[k][0]), int(k), t_samples,
                           y_samples, counts)
        return Stretch(t_end, y_samples[-1].copy(), None, t_samples, y_samples, counts)


STOKESFIL_INTEGRATORS = [ScipyDOP853()]
