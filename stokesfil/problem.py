"""The contract between a model and the integrators: what a compiled system provides.

A *system* is an immutable ``NamedTuple`` of parameters (its class names the kind of
problem: :class:`~stokesfil.model.system.PlanarSystem` for filaments beating in the x-z
plane, :class:`~stokesfil.oscillator.model.OscillatorSystem` for the low-order model; 3D
filaments and carpets add their own). A problem registers five compiled functions for its
class with :func:`register`; the integrators and the driver call the generic names below,
and numba picks the implementation from the argument's type at compile time, so one driver
and one set of methods serve every problem at no run-time cost.

Compiled (called from ``njit`` code; shapes: y, out (n,), alpha (F,) of +-1, g (F,)):

``rhs(system, work, alpha, y, out)``
    out = dy/dt for the mode alpha (smooth in y for fixed alpha).
``rhs_and_jacobian(system, work, alpha, y, f_out, jac_out)``
    f_out = dy/dt and jac_out (n, n) = an approximation A of d(dy/dt)/dy good enough for
    a W-method (the filament model freezes the mobility; see docs/methods.md).
``switch_functions(system, alpha, y, g)``
    g_k(y, alpha) < 0 between switches; switch k flips alpha_k when g_k reaches 0.
``admissible(system, y, strain_bound) -> bool``
    False when the state is not a valid one (not finite, unbounded, over-strained): a
    fixed-step run stops there, an adaptive one rejects the step.

Optional, for problems made of weakly coupled parts (filaments):

``rhs_and_block_jacobian(system, work, alpha, y, blocks, f_out, jac_out)``
    f_out = dy/dt and the diagonal blocks of A at the offsets ``blocks`` (int64 (B + 1,));
    the rest of jac_out is left as it is. A problem without it gets the dense
    ``rhs_and_jacobian``, which fills those blocks too.

Python side: ``make_work(system)`` allocates the RHS scratch passed as ``work``;
``failure_reason(system, y, strain_bound) -> str`` says why ``admissible`` refused y;
optionally ``jacobian_blocks(system) -> (B + 1,) int64`` names the parts (one block per
filament; default one block), which a method that iterates may factor separately
(:func:`jacobian_blocks`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from numba.extending import overload


@dataclass(frozen=True)
class ProblemFunctions:
    """The implementations registered for one system class (see the module docstring)."""

    rhs: Any
    rhs_and_jacobian: Any
    switch_functions: Any
    admissible: Any
    make_work: Callable[[Any], Any]
    failure_reason: Callable[[Any, Any, float], str]
    rhs_and_block_jacobian: Any = None
    jacobian_blocks: Callable[[Any], Any] | None = None


_PROBLEMS: dict[type, ProblemFunctions] = {}


def register(system_class: type, functions: ProblemFunctions) -> None:
    """Make ``system_class`` (a NamedTuple) a problem the integrators can run."""
    _PROBLEMS[system_class] = functions


def functions_of(system: Any) -> ProblemFunctions:
    """The registered functions of a system instance (Python side)."""
    try:
        return _PROBLEMS[type(system)]
    except KeyError:
        raise TypeError(f"{type(system).__name__} is not a registered problem") from None


def make_work(system: Any) -> Any:
    return functions_of(system).make_work(system)


def failure_reason(system: Any, y: Any, strain_bound: float) -> str:
    return functions_of(system).failure_reason(system, y, strain_bound)


def jacobian_blocks(system: Any, n_unknowns: int):
    """Offsets (B + 1,) int64 of the system's weakly coupled parts among its n_unknowns
    (one per filament), or [0, n] when it names none."""
    import numpy as np

    fn = functions_of(system).jacobian_blocks
    if fn is None:
        return np.array([0, n_unknowns], dtype=np.int64)
    return np.asarray(fn(system), dtype=np.int64)


def rhs_jacobian_fd(system: Any, alpha: Any, y: Any, step: float = 1e-7):
    """Central finite-difference Jacobian (n, n) of a registered system's full RHS at y, with
    the mode alpha (tests, and a check of any problem's ``rhs_and_jacobian``)."""
    import numpy as np

    fns = functions_of(system)
    work = fns.make_work(system)
    y = np.ascontiguousarray(y, dtype=float)
    alpha = np.ascontiguousarray(alpha, dtype=float)
    n = y.size
    jac = np.empty((n, n))
    plus, minus = np.empty(n), np.empty(n)
    for j in range(n):
        yp = y.copy()
        yp[j] += step
        fns.rhs(system, work, alpha, yp, plus)
        yp[j] -= 2 * step
        fns.rhs(system, work, alpha, yp, minus)
        jac[:, j] = (plus - minus) / (2 * step)
    return jac


def _impl(system_type, name: str):
    cls = getattr(system_type, "instance_class", None)
    if cls not in _PROBLEMS:
        return None  # numba then reports that no implementation matches
    return getattr(_PROBLEMS[cls], name)


#: compile options an overload's implementation may drop: with no others, the compiled
#: function's own body can stand in for it
_PLAIN_OPTIONS = {"nopython", "boundscheck"}


def direct_implementation(fn, forward):
    """What an ``@overload`` of a generic name returns for the compiled function ``fn`` it
    resolves to: ``fn``'s own Python body when fn was compiled with no options beyond
    :data:`_PLAIN_OPTIONS`, else ``forward`` (a lambda that calls fn).

    The body compiles in place of the call, one level of compiled function fewer: numba
    optimizes and emits each level with everything it links. For the filament's bdf loop
    that is 79 s against 85 s of compile, side by side on a cold cache (measurement 3 of
    reports/compile_time.md); a pair run took the same steps and gave the same omega to the
    printed digits. A function with options of its own (``inline``, ``fastmath``) keeps them
    by being called through ``forward``. Use with ``strict=False`` on the overload: the
    bodies name their arguments their own way.
    """
    options = getattr(fn, "targetoptions", None)  # None: not a numba dispatcher
    if options is not None and set(options) <= _PLAIN_OPTIONS:
        return fn.py_func
    return forward


# Compiled callers get the overloads below, which pick the system's function at compile
# time; the Python bodies pick the same one at run time (NUMBA_DISABLE_JIT).
# They are not inlined into their callers (numba's inline="always" types the inlined
# body again at every call site): the four shared loops then compile in 148 s instead
# of 170 s (one process, cold cache), and in interleaved runs they step as fast as
# before within the host's noise of 5-10 %. Each returns the function's own body where it
# can (:func:`direct_implementation`).

def rhs(system, work, alpha, y, out):  # noqa: D103
    _PROBLEMS[type(system)].rhs(system, work, alpha, y, out)


def rhs_and_jacobian(system, work, alpha, y, f_out, jac_out):  # noqa: D103
    _PROBLEMS[type(system)].rhs_and_jacobian(system, work, alpha, y, f_out, jac_out)


def rhs_and_block_jacobian(system, work, alpha, y, blocks, f_out, jac_out):  # noqa: D103
    functions = _PROBLEMS[type(system)]
    if functions.rhs_and_block_jacobian is None:
        functions.rhs_and_jacobian(system, work, alpha, y, f_out, jac_out)
    else:
        functions.rhs_and_block_jacobian(system, work, alpha, y, blocks, f_out, jac_out)


def switch_functions(system, alpha, y, g):  # noqa: D103
    _PROBLEMS[type(system)].switch_functions(system, alpha, y, g)


def admissible(system, y, strain_bound):  # noqa: D103
    return _PROBLEMS[type(system)].admissible(system, y, strain_bound)


@overload(rhs, strict=False)
def _rhs(system, work, alpha, y, out):
    fn = _impl(system, "rhs")
    if fn is not None:
        return direct_implementation(
            fn, lambda system, work, alpha, y, out: fn(system, work, alpha, y, out))


@overload(rhs_and_jacobian, strict=False)
def _rhs_and_jacobian(system, work, alpha, y, f_out, jac_out):
    fn = _impl(system, "rhs_and_jacobian")
    if fn is not None:
        return direct_implementation(
            fn, lambda system, work, alpha, y, f_out, jac_out: fn(system, work, alpha, y,
                                                                  f_out, jac_out))


@overload(rhs_and_block_jacobian, strict=False)
def _rhs_and_block_jacobian(system, work, alpha, y, blocks, f_out, jac_out):
    fn = _impl(system, "rhs_and_block_jacobian")
    if fn is not None:
        return direct_implementation(
            fn, lambda system, work, alpha, y, blocks, f_out, jac_out: fn(
                system, work, alpha, y, blocks, f_out, jac_out))
    dense = _impl(system, "rhs_and_jacobian")  # fills every block, so any blocks
    if dense is not None:
        return lambda system, work, alpha, y, blocks, f_out, jac_out: dense(
            system, work, alpha, y, f_out, jac_out)


@overload(switch_functions, strict=False)
def _switch_functions(system, alpha, y, g):
    fn = _impl(system, "switch_functions")
    if fn is not None:
        return direct_implementation(fn, lambda system, alpha, y, g: fn(system, alpha, y, g))


@overload(admissible, strict=False)
def _admissible(system, y, strain_bound):
    fn = _impl(system, "admissible")
    if fn is not None:
        return direct_implementation(
            fn, lambda system, y, strain_bound: fn(system, y, strain_bound))
