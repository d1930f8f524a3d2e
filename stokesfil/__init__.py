"""stokesfil: elastic microfilaments in Stokes flow above a no-slip wall.

The model is Guo, Fauci, Shelley & Kanso (J. Fluid Mech. 2018) as stated in MODEL.md:
filaments driven at the base by a moment that flips sign at target base angles, coupled by
regularized Stokeslets with the Ainley et al. (2008) / Smith (2009) wall image system.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__version__ = "0.1.0"


def _numba_cache_dir() -> str:
    """A numba cache directory keyed by a hash of this package's source.

    numba invalidates a cached function only when its own file changes, but the compiled
    time loop inlines the steps, forces and kernels of other files: after editing one of
    those, a stale cached loop would run old code. Keying the whole cache by the source of
    every module makes any edit start from a clean cache.
    """
    digest = hashlib.sha1()
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "stokesfil" / f"numba-{digest.hexdigest()[:16]}")


# before any module imports numba; a cache directory chosen by the user wins
os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_dir())
