"""BLAS threads: one per process for stokesfil's matrix sizes.

The integrators factor and multiply dense blocks of 2N unknowns (40 to a few hundred). At
those sizes OpenBLAS's threads only add synchronisation, and on a shared 2-core machine
they spin against other processes: a (160, 160) product took 45 ms threaded against 1 ms on
one thread, and the LU of a 160 x 160 iteration matrix 73 ms against 0.31 ms, which made
N >= 80 runs 20-30x slower. The commands that integrate set one thread
(:func:`limit_blas_threads`); the Python API leaves the choice to its caller.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
import importlib.util
import re
import sys
from pathlib import Path

_OPENBLAS_SETTERS = ("openblas_set_num_threads", "scipy_openblas_set_num_threads",
                     "scipy_openblas_set_num_threads64_", "openblas_set_num_threads64_")


def limit_blas_threads(threads: int = 1) -> list[str]:
    """Set the thread count of every OpenBLAS loaded in this process (scipy's, which
    numba's LAPACK calls use, loaded first); returns their names. Linux only (reads
    /proc/self/maps); elsewhere it does nothing."""
    load_cython_linalg()  # loads scipy's OpenBLAS, which numba's calls use

    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return []
    libs = sorted({line.split()[-1] for line in maps.splitlines()
                   if re.search(r"openblas[^/]*\.so", line.split()[-1])})
    return [Path(path).name for path in libs if set_openblas_threads(path, threads)]


def set_openblas_threads(path: str | Path, threads: int) -> bool:
    """Set the thread count of the OpenBLAS shared library at path (loaded if it is not
    yet); False when it cannot be loaded or has no known setter."""
    try:
        lib = ctypes.CDLL(str(path))
    except OSError:
        return False
    for symbol in _OPENBLAS_SETTERS:
        setter = getattr(lib, symbol, None)
        if setter is not None:
            setter.argtypes = [ctypes.c_int]
            setter(int(threads))
            return True
    return False


#: the scipy extension modules numba's BLAS and LAPACK bindings import at their first call
CYTHON_LINALG = ("scipy.linalg.cython_blas", "scipy.linalg.cython_lapack")


def load_cython_linalg() -> None:
    """Load scipy's ``cython_blas`` and ``cython_lapack`` extension modules (and with them
    scipy's OpenBLAS), each by itself where scipy's layout allows it.

    numba's bindings (the LU of :mod:`stokesfil.integrators.linalg`, ``np.dot`` and
    ``np.linalg`` in compiled code) import these modules at their first call, and importing
    them by name runs the package ``scipy.linalg`` first: 0.18 s on a Zen 5 (its array-API
    layer imports numpy.f2py and unittest), about a sixth of a pair run's start-up and of a
    sweep's serial part, for Python functions no compiled code calls. The two modules need
    only ``scipy._lib``; once in ``sys.modules``, numba's import finds them there, and a later
    ``import scipy.linalg`` works as usual. A module that cannot be loaded so (another
    layout) is imported by name, as before: afterwards both are loaded either way.
    """
    missing = [name for name in CYTHON_LINALG if name not in sys.modules]
    if not missing:
        return
    try:
        spec = importlib.util.find_spec("scipy")
        folder = Path(spec.origin).parent / "linalg" if spec and spec.origin else None
    except (ImportError, ValueError):
        folder = None
    for name in missing:
        stem = name.rsplit(".", 1)[1]
        found = [] if folder is None else [
            folder / (stem + suffix) for suffix in importlib.machinery.EXTENSION_SUFFIXES
            if (folder / (stem + suffix)).is_file()]
        try:
            if found:
                module_spec = importlib.util.spec_from_file_location(name, found[0])
                module = importlib.util.module_from_spec(module_spec)
                module_spec.loader.exec_module(module)
                sys.modules[name] = module
                continue
        except (ImportError, OSError):
            sys.modules.pop(name, None)
        importlib.import_module(name)  # by name, through scipy.linalg
