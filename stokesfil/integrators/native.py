"""Compiled dispatch from a method id to its step (the contract of :mod:`.base`).

The driver's compiled loop calls ``native_step(method_id, ...)``; the branch is the same for
every step of a run, so it is free, and the loop is cached on disk for every method at once.
Rosenbrock-W methods share one step (their tables travel in ``mwork.coefficients``).
A new native method adds its step here and its class to :mod:`.registry`.
"""

from __future__ import annotations

from numba import njit

from .euler import euler_step
from .rk4 import rk4_step
from .rosenbrock import rosenbrock_w_step

EULER, RK4, ROSENBROCK_W = 0, 1, 2
#: method name -> id used by :func:`native_step`
NATIVE_IDS = {"euler": EULER, "rk4": RK4, "semi-implicit": ROSENBROCK_W,
              "ros2": ROSENBROCK_W, "ros34pw2": ROSENBROCK_W}


@njit(cache=True, inline="always")
def native_step(method_id, system, work, mwork, alpha, t, y, h, tols, y_out, stats):
    if method_id == EULER:
        return euler_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats)
    if method_id == RK4:
        return rk4_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats)
    return rosenbrock_w_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats)
