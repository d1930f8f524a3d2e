"""The compiled entry points of a problem: C functions a compiled solver calls with no Python
in its loop (what ``sf.ode(scene).compiled()`` returns).

:func:`compile_problem` turns a registered system (:mod:`stokesfil.problem`) into three
numba ``cfunc`` callbacks with one C signature each (``n`` unknowns, ``F`` switches; every
pointer is to contiguous doubles):

.. code-block:: c

    /* dy/dt for the mode alpha: ydot[0..n) */
    int rhs(double t, const double *y, const double *alpha, double *ydot);
    /* the Jacobian approximation A (n, n) of d(dy/dt)/dy, COLUMN-MAJOR (LAPACK / SUNDIALS
       dense layout): jac[i + n*j] = A[i][j] */
    int jac(double t, const double *y, const double *alpha, double *jac);
    /* the switch functions g_k(y, alpha), g[0..F): switch k flips alpha_k when g_k
       reaches 0 from below */
    int switch_(double t, const double *y, const double *alpha, double *g);

Each returns 0, or 1 when its output is not finite (a recoverable failure in the SUNDIALS
convention: the solver retries with a smaller step). ``t`` is unused: the problem is
autonomous within a mode. ``alpha`` (F,) of +-1 is the mode; the caller flips alpha_k at a
root of g_k and restarts its method there (the RHS is discontinuous across a switch).

How the callbacks reach the problem: the system (a NamedTuple of parameters) is frozen into
the compiled code as a constant, and the problem's scratch (``make_work(system)``, plus a
dense (n, n) Jacobian and an (n,) vector) is owned by the :class:`CompiledProblem` and read
by its fixed addresses. So the callbacks are specific to one system instance (a new scene
compiles anew: about 2 s with the problem's kernels in numba's disk cache, 30-90 s on a
cold cache; numba cannot cache a function that holds such constants), and they
are **not reentrant**: one solve at a time per CompiledProblem. The CompiledProblem keeps
its cfuncs and scratch alive; the addresses are valid while it is.
"""

from __future__ import annotations

import ctypes
import hashlib
import itertools
import pickle
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numba import carray, cfunc, njit, types
from numba.extending import intrinsic

from .. import problem as problem_contract

#: the C signature shared by the three entry points (module docstring)
ENTRY_SIGNATURE = types.intc(types.float64, types.CPointer(types.float64),
                             types.CPointer(types.float64), types.CPointer(types.float64))
#: the same as a ctypes prototype, pointers as addresses (same calling convention)
ENTRY_PROTOTYPE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_double, ctypes.c_size_t,
                                   ctypes.c_size_t, ctypes.c_size_t)
#: the same with typed pointers (for a caller that holds ``double *``, as a cfunc does)
_DOUBLES = ctypes.POINTER(ctypes.c_double)
ENTRY_POINTER_PROTOTYPE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_double, _DOUBLES, _DOUBLES,
                                           _DOUBLES)


@intrinsic
def pointer_at(typingctx, address, dtype):
    """A typed pointer (CPointer(dtype)) to the memory at an integer address; dtype is a
    numpy scalar class such as np.float64. For :func:`numba.carray` over foreign memory."""
    target = dtype.instance_type
    sig = types.CPointer(target)(address, dtype)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

    return sig, codegen


def _scratch_loader(work: Any):
    """An njit function of no arguments returning ``work`` rebuilt from its arrays'
    addresses (the same NamedTuple classes, the same shapes and dtypes, the same memory).
    A field may itself be a NamedTuple of arrays (a wrapped problem's scratch, such as the
    manufactured solution's ``inner``): it is rebuilt the same way.

    The loader is generated as source because a NamedTuple of arrays of different ranks
    cannot be assembled field by field in a loop in compiled code.
    """
    namespace: dict[str, Any] = {"carray": carray, "pointer_at": pointer_at}
    counter = itertools.count()

    def expression(value: Any, name: str) -> str:
        if isinstance(value, tuple) and hasattr(value, "_fields"):
            class_name = f"class_{next(counter)}"
            namespace[class_name] = type(value)
            fields = (expression(v, f"{name}.{f}")
                      for f, v in zip(value._fields, value, strict=True))
            return f"{class_name}(" + ", ".join(fields) + ")"
        if not (isinstance(value, np.ndarray) and value.flags.c_contiguous):
            raise TypeError(f"scratch field {name} is neither a C-contiguous array nor a "
                            f"NamedTuple of them")
        i = next(counter)
        namespace[f"dtype_{i}"] = value.dtype.type
        namespace[f"address_{i}"] = value.ctypes.data
        return f"carray(pointer_at(address_{i}, dtype_{i}), {tuple(value.shape)!r})"

    source = "def load_scratch():\n    return " + expression(work, "work") + "\n"
    exec(compile(source, f"<scratch loader of {type(work).__name__}>", "exec"), namespace)
    return njit(namespace["load_scratch"])


@njit(inline="always")
def _all_finite(values):
    for v in values:
        if not np.isfinite(v):
            return False
    return True


class JacobianScratch(NamedTuple):
    """The Jacobian entry point's own scratch: a (n, n) row-major A, f (n,) dy/dt."""

    a: np.ndarray
    f: np.ndarray


@dataclass
class CompiledProblem:
    """The compiled entry points of one system (module docstring) and what they use.

    n_unknowns, n_switches : n and F; rhs_address, jac_address, switch_address : the C
    function addresses (signature in the module docstring), valid while this object lives.
    """

    system: Any
    n_unknowns: int
    n_switches: int
    rhs_address: int
    jac_address: int
    switch_address: int
    _keep: tuple = field(repr=False, default=())
    #: what a library's adapter compiled around these entry points, by library (the CVODE
    #: callbacks: compiled once per problem, not at every run), freed with this object
    adapters: dict = field(repr=False, default_factory=dict)

    def adapter(self, library: str, build: Callable[[CompiledProblem], Any]) -> Any:
        """The adapter ``library`` compiled around these entry points: ``build(self)`` the
        first time, kept in :attr:`adapters` after that (adapters hold the entry points'
        addresses as constants, so numba cannot cache them on disk)."""
        kept = self.adapters.get(library)
        if kept is None:
            kept = self.adapters[library] = build(self)
        return kept

    def as_ctypes(self) -> tuple[Any, Any, Any]:
        """(rhs, jac, switch) as ctypes functions, pointers passed as addresses (tests, and
        a check of the entry points from Python)."""
        return (ENTRY_PROTOTYPE(self.rhs_address), ENTRY_PROTOTYPE(self.jac_address),
                ENTRY_PROTOTYPE(self.switch_address))


def compile_problem(system: Any, n_unknowns: int, n_switches: int) -> CompiledProblem:
    """Compile the three entry points of a registered system (module docstring).

    n_unknowns, n_switches : the sizes n of y and F of alpha (the scene's initial state).
    Each call compiles anew (about 2 s for a filament scene whose kernels are in the disk
    cache, 30-90 s on a cold cache).
    """
    fns = problem_contract.functions_of(system)
    n = int(n_unknowns)
    n_g = int(n_switches)
    work = fns.make_work(system)
    jac_rows = np.zeros((n, n))  # A, row-major, before the transpose into the caller's
    f_scratch = np.zeros(n)
    load_work = _scratch_loader(work)
    load_jac = _scratch_loader(JacobianScratch(jac_rows, f_scratch))
    rhs_fn, jac_fn, switch_fn = fns.rhs, fns.rhs_and_jacobian, fns.switch_functions
    frozen = system  # a constant of the compiled code

    @cfunc(ENTRY_SIGNATURE, nopython=True)
    def rhs(t, y_ptr, alpha_ptr, out_ptr):
        y = carray(y_ptr, (n,))
        alpha = carray(alpha_ptr, (n_g,))
        out = carray(out_ptr, (n,))
        rhs_fn(frozen, load_work(), alpha, y, out)
        return 0 if _all_finite(out) else 1

    @cfunc(ENTRY_SIGNATURE, nopython=True)
    def jac(t, y_ptr, alpha_ptr, out_ptr):
        y = carray(y_ptr, (n,))
        alpha = carray(alpha_ptr, (n_g,))
        columns = carray(out_ptr, (n, n))  # row j of this view is column j of A
        buffers = load_jac()
        jac_fn(frozen, load_work(), alpha, y, buffers.f, buffers.a)
        a = buffers.a
        for i in range(n):
            for j in range(n):
                columns[j, i] = a[i, j]
        return 0 if _all_finite(a.ravel()) else 1

    @cfunc(ENTRY_SIGNATURE, nopython=True)
    def switch_(t, y_ptr, alpha_ptr, g_ptr):
        y = carray(y_ptr, (n,))
        alpha = carray(alpha_ptr, (n_g,))
        g = carray(g_ptr, (n_g,))
        switch_fn(frozen, alpha, y, g)
        return 0 if _all_finite(g) else 1

    return CompiledProblem(system, n, n_g, rhs.address, jac.address, switch_.address,
                           _keep=(rhs, jac, switch_, work, jac_rows, f_scratch))


#: compiled problems of this process, by system parameters (a scene compiles once)
_COMPILED: dict[tuple, CompiledProblem] = {}
MAX_KEPT = 8


def compiled_problem_for(system: Any, n_unknowns: int, n_switches: int) -> CompiledProblem:
    """:func:`compile_problem`, kept per process for each distinct system (its class and the
    digest of its parameters), so repeated runs of one scene compile once; at most
    :data:`MAX_KEPT` are kept (the oldest is dropped)."""
    key = (type(system).__qualname__, hashlib.sha1(pickle.dumps(tuple(system))).hexdigest(),
           int(n_unknowns), int(n_switches))
    if key not in _COMPILED:
        if len(_COMPILED) >= MAX_KEPT:
            _COMPILED.pop(next(iter(_COMPILED)))
        _COMPILED[key] = compile_problem(system, n_unknowns, n_switches)
    return _COMPILED[key]
