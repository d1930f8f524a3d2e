"""Compiled dispatch from a method's scratch type to its step (the contract of :mod:`.base`).

The driver's compiled loop calls ``native_step(system, work, method_work, ...)``; numba
picks the step from the class of ``method_work`` (a :class:`~.base.MethodWork` subclass,
one per kind of step) when it compiles the loop, so a loop compiled for BDF contains BDF's
step and nothing else: a run compiles only its own method (a run-time branch over every
method compiled all of them, about half the first run's compile time), and each compiled
loop is cached on disk under its types. Rosenbrock-W methods share one step (their tables
travel in ``method_work.coefficients``), so a new table needs no line here; a new kind of
step adds one entry to :data:`STEPS` (``tests/test_registry.py`` checks every method).

The driver also calls two hooks after each step (:func:`after_accept`, :func:`after_reject`):
they are how a multistep method (BDF) commits its history and chooses its next step and
order; for the one-step methods they return the controller's factor unchanged.

Sampling: a method with a continuous extension of its last step names it in
:attr:`StepFunctions.dense_output` (BDF: its interpolating polynomial); the driver samples
inside a step with it (:func:`has_dense_output`, :func:`step_dense_output`), and with a
cubic Hermite interpolant of the step's end states and derivatives for the others.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from numba import njit
from numba.extending import overload

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below
from ..problem import direct_implementation
from .base import drop_jacobian, jacobian_was_reused
from .bdf import BDFWork, bdf_after_accept, bdf_after_reject, bdf_step, dense_output
from .euler import EulerWork, euler_step
from .rk4 import RK4Work, rk4_step
from .rosenbrock import RosenbrockWWork, rosenbrock_w_step


@njit(cache=True)
def one_step_after_accept(method_work, tols, factor):
    """A one-step method keeps the controller's factor."""
    return factor


@njit(cache=True)
def one_step_after_reject(method_work, state_ok, factor):
    """A one-step method that reused A drops it (a stale A may be why the step failed)."""
    if method_work.amat.shape[0] > 0 and jacobian_was_reused(method_work):
        drop_jacobian(method_work)
    return factor


class StepFunctions(NamedTuple):
    """The compiled functions of one kind of step. dense_output(method_work, tau, y_out):
    the method's continuous extension of its last accepted step at t_prev + tau (None: the
    method has none, and the driver samples with a cubic Hermite interpolant)."""

    step: Any
    after_accept: Any = one_step_after_accept
    after_reject: Any = one_step_after_reject
    dense_output: Any = None


#: scratch class -> its compiled step and hooks
STEPS: dict[type, StepFunctions] = {
    EulerWork: StepFunctions(euler_step),
    RK4Work: StepFunctions(rk4_step),
    RosenbrockWWork: StepFunctions(rosenbrock_w_step),
    # BDF keeps A after a reject (its Newton iteration re-forms A when it converges
    # slowly) and uses its own factor at its current order
    BDFWork: StepFunctions(bdf_step, bdf_after_accept, bdf_after_reject, dense_output),
}


def _functions(method_work_type) -> StepFunctions | None:
    return STEPS.get(getattr(method_work_type, "instance_class", None))


def method_has_dense_output(method_work_type) -> bool:
    """At compile time (in an overload): whether the method of a scratch type has a
    continuous extension (:attr:`StepFunctions.dense_output`)."""
    fns = _functions(method_work_type)
    return fns is not None and fns.dense_output is not None


# Compiled callers get the overloads below, which pick the method's function by the
# scratch type at compile time; the Python bodies pick the same one at run time
# (NUMBA_DISABLE_JIT).
# Not inlined into their callers, as the problem contract's (stokesfil/problem.py says why),
# and, like those, they return the step's own body where they can.

def native_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats):
    """err = the step of method_work's method (the contract of :mod:`.base`)."""
    return STEPS[type(method_work)].step(system, work, method_work, alpha, t, y, h, tols,
                                         y_out, stats)


def after_accept(method_work, tols, factor):
    """Step factor for the step after an accepted one without a switch event; factor is the
    controller's (:func:`.controller.factor_after_accept`). BDF commits its history here."""
    return STEPS[type(method_work)].after_accept(method_work, tols, factor)


def after_reject(method_work, state_ok, factor):
    """Step factor for the retry of a rejected step; factor is the controller's
    (:func:`.controller.factor_after_reject`)."""
    return STEPS[type(method_work)].after_reject(method_work, state_ok, factor)


def has_dense_output(method_work):
    """True when method_work's method has a continuous extension of its steps."""
    return STEPS[type(method_work)].dense_output is not None


def step_dense_output(method_work, tau, y_out):
    """y_out <- the method's continuous extension of its last accepted step at t_prev + tau
    (0 <= tau <= h); does nothing for a method without one (:func:`has_dense_output`)."""
    fn = STEPS[type(method_work)].dense_output
    if fn is not None:
        fn(method_work, tau, y_out)


@overload(native_step, strict=False)
def _native_step(system, work, method_work, alpha, t, y, h, tols, y_out, stats):
    fns = _functions(method_work)
    if fns is not None:
        step = fns.step
        return direct_implementation(
            step, lambda system, work, method_work, alpha, t, y, h, tols, y_out, stats: step(
                system, work, method_work, alpha, t, y, h, tols, y_out, stats))


@overload(after_accept, strict=False)
def _after_accept(method_work, tols, factor):
    fns = _functions(method_work)
    if fns is not None:
        hook = fns.after_accept
        return direct_implementation(
            hook, lambda method_work, tols, factor: hook(method_work, tols, factor))


@overload(after_reject, strict=False)
def _after_reject(method_work, state_ok, factor):
    fns = _functions(method_work)
    if fns is not None:
        hook = fns.after_reject
        return direct_implementation(
            hook, lambda method_work, state_ok, factor: hook(method_work, state_ok, factor))


@overload(has_dense_output, strict=False)
def _has_dense_output(method_work):
    if _functions(method_work) is not None:
        value = method_has_dense_output(method_work)
        return lambda method_work: value


@overload(step_dense_output, strict=False)
def _step_dense_output(method_work, tau, y_out):
    fns = _functions(method_work)
    if fns is None:
        return None
    fn = fns.dense_output
    if fn is None:
        return lambda method_work, tau, y_out: None
    return direct_implementation(
        fn, lambda method_work, tau, y_out: fn(method_work, tau, y_out))
