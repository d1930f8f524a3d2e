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
import re
from pathlib import Path

_OPENBLAS_SETTERS = ("openblas_set_num_threads", "scipy_openblas_set_num_threads",
                     "scipy_openblas_set_num_threads64_", "openblas_set_num_threads64_")


def limit_blas_threads(threads: int = 1) -> list[str]:
    """Set the thread count of every OpenBLAS loaded in this process (scipy's, which
    numba's LAPACK calls use, loaded first); returns their names. Linux only (reads
    /proc/self/maps); elsewhere it does nothing."""
    import scipy.linalg.cython_blas  # noqa: F401  (loads scipy's OpenBLAS, which numba uses)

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
