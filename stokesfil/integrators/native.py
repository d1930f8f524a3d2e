"""Compiled dispatch from a method id to its step (the contract of :mod:`.base`).

The driver's compiled loop calls ``native_step(method_id, ...)``; the branch is the same for
every step of a run, so it is free, and the loop is cached on disk for every method at once
(numba would give a step function passed as an argument a new cache entry in every process).
Each native method class names its ``step_id``. Rosenbrock-W methods share one step (their
tables travel in ``method_work.coefficients``), so a new table needs no line here; a new
kind of step adds one id and one branch (``tests/test_registry.py`` checks every method).

The driver also calls two hooks after each step (:func:`after_accept`, :func:`after_reject`):
they are how a multistep method (BDF) commits its history and chooses its next step and
order; for the one-step methods they return the controller's factor unchanged.
"""

from __future__ import annotations

from numba import njit

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below
from .base import (
    BDF_STEP,
    EULER_STEP,
    RK4_STEP,
    ROSENBROCK_W_STEP,
    drop_jacobian,
    jacobian_was_reused,
)
from .bdf import bdf_after_accept, bdf_after_reject, bdf_step
from .euler import euler_step
from .rk4 import rk4_step
from .rosenbrock import rosenbrock_w_step

#: step id -> the step function behind it
STEP_FUNCTIONS = {EULER_STEP: euler_step, RK4_STEP: rk4_step,
                  ROSENBROCK_W_STEP: rosenbrock_w_step, BDF_STEP: bdf_step}


@njit(cache=True, inline="always")
def native_step(method_id, system, work, method_work, alpha, t, y, h, tols, y_out, stats):
    if method_id == EULER_STEP:
        return euler_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats)
    if method_id == RK4_STEP:
        return rk4_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats)
    if method_id == BDF_STEP:
        return bdf_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats)
    return rosenbrock_w_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats)


@njit(cache=True)
def after_accept(method_id, method_work, tols, factor):
    """Step factor for the step after an accepted one without a switch event; factor is the
    controller's (:func:`.controller.factor_after_accept`). BDF commits its history here."""
    if method_id == BDF_STEP:
        return bdf_after_accept(method_work, tols)
    return factor


@njit(cache=True)
def after_reject(method_id, method_work, state_ok, factor):
    """Step factor for the retry of a rejected step; factor is the controller's
    (:func:`.controller.factor_after_reject`). A one-step method that reused A drops it (a
    stale A may be why the step failed); BDF keeps A (its Newton iteration re-forms A when
    it converges slowly) and uses its own factor at its current order."""
    if method_id == BDF_STEP:
        return bdf_after_reject(method_work, state_ok, factor)
    if method_work.amat.shape[0] > 0 and jacobian_was_reused(method_work):
        drop_jacobian(method_work)
    return factor
