"""Where bdf's steps go after a switch: the step sequence after an event, and how smooth the
solution is there (issue "speed where users wait", item 4: the post-switch restart).

    python benchmarks/switch_transient.py [--Mb 2] [--rtol 3.16e-6] [--events 3]

Part 1, the steps: one filament is run with bdf in pure-Python mode (a child process with
NUMBA_DISABLE_JIT, so the step hooks can be wrapped) until a few switch events have
passed; printed are, for the steps after the last restart, the step size, the order and
the scaled error estimate of every accepted (A) and rejected (R) step.

Part 2, the solution: from the state at that event (alpha flipped), an accurate Radau run
(rtol 1e-12) gives y(s) at s after the event; printed are |y - y_e - s F| / s^2 (the second
derivative an order-1 restart must resolve) and the same for w = y - delta, the solution
with the linear response delta(s) = (e^(sJ) - 1) J^-1 g of the RHS jump g =
F(y_e, alpha_after) - F(y_e, alpha_before) split off (exact per eigenmode of the Jacobian
J at the event), and |w - its two-term expansion| / s^3: a smooth w keeps these ratios
flat in s; a stiff transient makes them large at small s and fall once it has decayed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np
from scipy.integrate import solve_ivp

from stokesfil import problem
from stokesfil.integrators import integrate
from stokesfil.model.scene import single_scene

TRACE = r"""
import json, sys
from stokesfil.integrators import native
from stokesfil.integrators.base import HIST_ERR, HIST_ORDER, HIST_STEP_H, HIST_VALID
from stokesfil.integrators.bdf import BDF, BDFWork
from stokesfil.integrators.driver import integrate_native
from stokesfil.integrators.result import DEFAULTS, resolve_settings
from stokesfil.model.scene import single_scene
mb, rtol, events = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
steps = native.STEPS[BDFWork]
log = []
def step(*args):
    if args[2].history[HIST_VALID] == 0.0:
        log.append(["restart"])
    return steps.step(*args)
def hook(kind, fn):
    def wrapped(method_work, a, b):
        h = method_work.history
        log.append([kind, h[HIST_STEP_H], int(h[HIST_ORDER]), h[HIST_ERR]])
        return fn(method_work, a, b)
    return wrapped
native.STEPS[BDFWork] = native.StepFunctions(step, hook("A", steps.after_accept),
                                             hook("R", steps.after_reject))
method = BDF()
settings = resolve_settings(method.info, 5.0, None, rtol, rtol, "located", 1e-3)
settings.update(adaptive=True, max_strain=DEFAULTS["max_strain"], max_steps=10**6)
r = integrate_native(single_scene(base_moment=mb), method, settings,
                     stop_after_events=events + 1)
print(json.dumps({"log": log, "event_t": r.event_t.tolist()}))
"""


def trace(mb: float, rtol: float, events: int) -> None:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", TRACE, str(mb), str(rtol), str(events)],
                         env=env, capture_output=True, text=True, check=True)
    data = json.loads(out.stdout.strip().splitlines()[-1])
    # the first restart is the start of the run, the k-th after it follows event k
    first = [i for i, e in enumerate(data["log"]) if e[0] == "restart"][events]
    gap = data["event_t"][events] - data["event_t"][events - 1]
    steps = [e for e in data["log"][first + 1:] if e[0] in "AR"]
    print(f"Part 1: bdf rtol {rtol:g}, one filament M_b = {mb:g}: the {len(steps)} steps "
          f"from event {events} to event {events + 1} ({gap:.4f} later)")
    print("kind  h         order  scaled error")
    for kind, h, order, err in steps:
        print(f"{kind:4}  {h:.3e}  {order:5d}  {err:.3f}")


def smoothness(mb: float, events: int) -> None:
    scene = single_scene(base_moment=mb)
    run = integrate(scene, "bdf", 5.0, rtol=1e-10, atol=1e-10, stop_after_events=events)
    y_event, alpha_after = run.y[-1].copy(), run.alpha[-1].copy()
    alpha_before = -alpha_after
    system = scene.system()
    work = problem.make_work(system)
    n = y_event.size

    def rhs(y, alpha):
        out = np.zeros(n)
        problem.rhs(system, work, alpha, np.ascontiguousarray(y), out)
        return out

    f_after = np.zeros(n)
    jac = np.zeros((n, n))
    problem.rhs_and_jacobian(system, work, alpha_after, y_event, f_after, jac)
    f_before = rhs(y_event, alpha_before)
    jump = f_after - f_before
    lam, vec = np.linalg.eig(jac)
    coef = np.linalg.solve(vec, jump)

    def delta(s):
        return (vec @ (np.expm1(s * lam) / lam * coef)).real

    eps = 1e-7
    jf_after = (rhs(y_event + eps * f_after, alpha_after) - f_after) / eps
    w_second = jf_after - jac @ jump
    sol = solve_ivp(lambda t, y: rhs(y, alpha_after), (0.0, 3e-3), y_event, method="Radau",
                    rtol=1e-12, atol=1e-13, dense_output=True)
    print(f"\nPart 2: the solution after event {events} (t = {run.t[-1]:.5f}); "
          f"Jacobian eigenvalues {lam.real.min():.3g} .. {lam.real.max():.3g} "
          f"(largest imaginary part {abs(lam.imag).max():.2g})")
    print("s        |y - y_e - s F_after|/s^2  |w - y_e - s F_before|/s^2  "
          "|w - (two terms)|/s^3")
    for s in (1e-6, 3e-6, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3):
        y = sol.sol(s)
        w = y - delta(s)
        first = w - y_event - s * f_before
        print(f"{s:.0e}    {np.linalg.norm(y - y_event - s * f_after) / s**2:.3e}"
              f"                  {np.linalg.norm(first) / s**2:.3e}"
              f"                   {np.linalg.norm(first - 0.5 * s * s * w_second) / s**3:.3e}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--Mb", type=float, default=2.0)
    p.add_argument("--rtol", type=float, default=3.16e-6)
    p.add_argument("--events", type=int, default=3, help="look after this event (1, 2, ...)")
    a = p.parse_args()
    trace(a.Mb, a.rtol, a.events)
    smoothness(a.Mb, a.events)
    return 0


if __name__ == "__main__":
    sys.exit(main())
