"""The SUNDIALS libraries inside the scikit-sundae wheel, through ctypes: found, loaded once
and shared by the compiled CVODE peer (:mod:`.cvode_compiled`) and the counters and linear
solver choice of the Python-callback ``cvode`` peer (:mod:`.peers`).

The wheel bundles the shared libraries ``libsundials_core``, ``_nvecserial``,
``_sunmatrixdense``, ``_sunlinsoldense``, ``_cvode`` and (optional here) the LAPACK dense
solver ``_sunlinsollapackdense`` with its own OpenBLAS. The core is loaded first, every one
with ``RTLD_GLOBAL``; in that build ``sunrealtype`` is double, ``sunindextype`` 32-bit and
``SUNComm`` an int (0: none).
"""

from __future__ import annotations

import ctypes
import importlib.util
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..blas import set_openblas_threads
from ..errors import IntegrationError

_P = ctypes.c_size_t  # every pointer is passed as its address (same calling convention)
_I, _D, _L = ctypes.c_int, ctypes.c_double, ctypes.c_long
#: CVODE's own work counters: (the package's stat name, CVODE's getter), in the order both
#: CVODE peers read them (each counts since the last CVodeInit or CVodeReInit)
COUNTERS = (("steps", "CVodeGetNumSteps"), ("rhs_evals", "CVodeGetNumRhsEvals"),
            ("jacobian_evals", "CVodeGetNumJacEvals"),
            ("lu_decompositions", "CVodeGetNumLinSolvSetups"),
            ("error_test_fails", "CVodeGetNumErrTestFails"),
            ("convergence_fails", "CVodeGetNumNonlinSolvConvFails"),
            ("g_evals", "CVodeGetNumGEvals"))
#: (library, function, restype, argtypes)
_API = (
    ("core", "SUNContext_Create", _I, (_I, _P)),
    ("core", "SUNContext_Free", _I, (_P,)),
    ("core", "SUNContext_ClearErrHandlers", _I, (_P,)),
    ("core", "N_VGetArrayPointer", _P, (_P,)),
    ("core", "N_VDestroy", None, (_P,)),
    ("core", "SUNMatDestroy", None, (_P,)),
    ("core", "SUNLinSolFree", _I, (_P,)),
    ("nvecserial", "N_VMake_Serial", _P, (ctypes.c_int32, _P, _P)),
    ("sunmatrixdense", "SUNDenseMatrix", _P, (ctypes.c_int32, ctypes.c_int32, _P)),
    ("sunmatrixdense", "SUNDenseMatrix_Data", _P, (_P,)),
    ("sunlinsoldense", "SUNLinSol_Dense", _P, (_P, _P, _P)),
    ("cvode", "CVodeCreate", _P, (_I, _P)),
    ("cvode", "CVodeInit", _I, (_P, _P, _D, _P)),
    ("cvode", "CVodeReInit", _I, (_P, _D, _P)),
    ("cvode", "CVodeSStolerances", _I, (_P, _D, _D)),
    ("cvode", "CVodeSetLinearSolver", _I, (_P, _P, _P)),
    ("cvode", "CVodeSetJacFn", _I, (_P, _P)),
    ("cvode", "CVodeSetUserData", _I, (_P, _P)),
    ("cvode", "CVodeSetMaxNonlinIters", _I, (_P, _I)),
    ("cvode", "CVodeSetMaxConvFails", _I, (_P, _I)),
    ("cvode", "CVodeRootInit", _I, (_P, _I, _P)),
    ("cvode", "CVodeSetRootDirection", _I, (_P, _P)),
    ("cvode", "CVodeSetInitStep", _I, (_P, _D)),
    ("cvode", "CVodeSetMaxOrd", _I, (_P, _I)),
    ("cvode", "CVodeSetMaxNumSteps", _I, (_P, _L)),
    ("cvode", "CVodeSetStopTime", _I, (_P, _D)),
    ("cvode", "CVode", _I, (_P, _D, _P, _P, _I)),
    ("cvode", "CVodeGetDky", _I, (_P, _D, _I, _P)),
    ("cvode", "CVodeGetRootInfo", _I, (_P, _P)),
    *(("cvode", getter, _I, (_P, _P)) for _, getter in COUNTERS),
    ("cvode", "CVodeFree", None, (_P,)),
)
_LIBRARIES = ("core", "nvecserial", "sunmatrixdense", "sunlinsoldense", "cvode")
#: optional: SUNDIALS' LAPACK dense solver (the wheel links it to its own OpenBLAS)
_LAPACK_LIBRARY = "sunlinsollapackdense"
#: from this many unknowns on, the dense linear solver is SUNDIALS' LAPACK one (blocked
#: LU from OpenBLAS, on one thread) instead of its own unblocked LU; the choice of the
#: ``cvode`` peer too (scikit-sundae's ``linsolver``), so that both take the same steps.
#: Measured on the Zen 5 (issue 35): see docs/methods.md.
LAPACK_FROM = 100
MISSING = ("integrator {name} needs the SUNDIALS libraries of scikit-sundae: "
           "pip install -e '.[peers]'")


def library_directory() -> Path | None:
    """Where the installed scikit-sundae keeps the SUNDIALS shared libraries (None: not
    installed, or a build without them)."""
    spec = importlib.util.find_spec("sksundae")
    if spec is None or spec.origin is None:
        return None
    package = Path(spec.origin).parent
    for folder in (package.parent / "scikit_sundae.libs", package, package / ".libs"):
        if any(folder.glob("libsundials_cvode*.so*")):
            return folder
    return None


@lru_cache(maxsize=1)
def api() -> Any:
    """The SUNDIALS functions as ctypes functions (a namespace), or None when absent."""
    folder = library_directory()
    if folder is None:
        return None
    libraries = {}
    for name in _LIBRARIES:
        matches = sorted(folder.glob(f"libsundials_{name}*.so*"))
        if not matches:
            return None
        libraries[name] = ctypes.CDLL(str(matches[0]), mode=ctypes.RTLD_GLOBAL)
    namespace = type("SundialsApi", (), {})()
    for library, function, restype, argtypes in _API:
        fn = getattr(libraries[library], function)
        fn.restype, fn.argtypes = restype, list(argtypes)
        setattr(namespace, function, fn)
    namespace.SUNLinSol_LapackDense = None
    lapack = sorted(folder.glob(f"libsundials_{_LAPACK_LIBRARY}*.so*"))
    if lapack:
        libraries[_LAPACK_LIBRARY] = ctypes.CDLL(str(lapack[0]), mode=ctypes.RTLD_GLOBAL)
        fn = libraries[_LAPACK_LIBRARY].SUNLinSol_LapackDense
        fn.restype, fn.argtypes = _P, [_P, _P, _P]
        namespace.SUNLinSol_LapackDense = fn
        # its LU sizes (tens to a few thousand unknowns) gain nothing from threads: the
        # package's rule for BLAS (stokesfil/blas.py)
        for blas in folder.glob("libopenblas*.so*"):
            set_openblas_threads(blas, 1)
    namespace.libraries = libraries
    return namespace


def uses_lapack(n_unknowns: int) -> bool:
    """Whether CVODE's dense linear solver for n unknowns is SUNDIALS' LAPACK one
    (:data:`LAPACK_FROM`); both CVODE peers ask this."""
    return (n_unknowns >= LAPACK_FROM and available()
            and api().SUNLinSol_LapackDense is not None)


def available() -> bool:
    """True when the SUNDIALS libraries can be loaded."""
    return api() is not None


def check(flag: int, what: str) -> None:
    """Raise an IntegrationError naming the call when a SUNDIALS flag is an error (< 0)."""
    if flag < 0:
        raise IntegrationError(f"SUNDIALS {what} failed with flag {flag}")


def cvode_library() -> Any:
    """The CVODE shared library (ctypes), or None when the libraries cannot be loaded."""
    loaded = api()
    return None if loaded is None else loaded.libraries["cvode"]
