"""Compiled dispatch from a method id to its step (the contract of :mod:`.base`).

The driver's compiled loop calls ``native_step(method_id, ...)``; the branch is the same for
every step of a run, so it is free, and the loop is cached on disk for every method at once.
A new native method adds its step here and its class to :mod:`.registry`.
"""

from __future__ import annotations

from numba import njit

from .euler import euler_step
from .rk4 import rk4_step
from .ros2 import ros2_step
from .semi_implicit import linearly_implicit_euler_step

#: method name -> id used by :func:`native_step`
NATIVE_IDS = {"euler": 0, "rk4": 1, "semi-implicit": 2, "ros2": 3}


@njit(cache=True, inline="always")
def native_step(method_id, system, work, mwork, alpha, t, y, h, tols, y_out, stats):
    if method_id == 0:
        return euler_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats)
    if method_id == 1:
        return rk4_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats)
    if method_id == 2:
        return linearly_implicit_euler_step(system, work, mwork, alpha, t, y, h, tols, y_out,
                                            stats)
    return ros2_step(system, work, mwork, alpha, t, y, h, tols, y_out, stats)
