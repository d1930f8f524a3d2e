"""Where the compiled kernels are cached on disk, keyed by the compiled source.

numba invalidates a cached function only when its own file changes, but the compiled time
loop inlines steps, forces and kernels from other files: after editing one of those a stale
cached loop would run old code. So the cache of this package's functions lives in a
directory named by a hash of every module that holds compiled code (a file that mentions
``njit`` or ``overload``); editing the CLI or a study does not recompile anything.

Only this package's functions use that directory, and no environment variable is set: a
user's ``NUMBA_CACHE_DIR`` still wins for everything, and other libraries keep numba's own
cache placement. When the directory cannot be written (a read-only home, say) this says so
once and the kernels are compiled in memory for the process.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from pathlib import Path

from numba.core import caching, config

PACKAGE_ROOT = Path(__file__).resolve().parent
_COMPILED_MARKERS = (b"njit", b"overload(")


def compiled_source_digest() -> str:
    """SHA-1 (16 hex digits) over the install location and the path and text of every
    module with compiled code (two checkouts never share, and so never overwrite, a cache:
    numba's index also records each source file's modification time)."""
    digest = hashlib.sha1(str(PACKAGE_ROOT).encode())
    for path in sorted(PACKAGE_ROOT.rglob("*.py")):
        text = path.read_bytes()
        if any(marker in text for marker in _COMPILED_MARKERS):
            digest.update(path.relative_to(PACKAGE_ROOT).as_posix().encode())
            digest.update(text)
    return digest.hexdigest()[:16]


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/stokesfil/numba-<digest>`` (``~/.cache`` without XDG_CACHE_HOME)."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "stokesfil" / f"numba-{compiled_source_digest()}"


_warned = False


def _warn_unwritable(path: Path, exc: OSError) -> None:
    global _warned
    if not _warned:
        _warned = True
        print(f"stokesfil: warning: cannot write the compile cache {path} ({exc.strerror}); "
              "kernels are compiled again in every process. Point NUMBA_CACHE_DIR at a "
              "writable directory to keep them.", file=sys.stderr)


class PackageCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba cache locator for the functions of this package only."""

    _root: Path | None = None

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        rel = Path(py_file).resolve().parent.relative_to(PACKAGE_ROOT).as_posix()
        self._cache_path = str(self.root() / (rel.replace("/", "_") or "_root"))

    @classmethod
    def root(cls) -> Path:
        if cls._root is None:
            cls._root = cache_root()
        return cls._root

    def get_cache_path(self) -> str:
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file):
        if config.CACHE_DIR:  # the user chose a cache directory: numba's own locator
            return None
        try:
            Path(py_file).resolve().relative_to(PACKAGE_ROOT)
        except ValueError:
            return None
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()
        except OSError as exc:
            _warn_unwritable(Path(self._cache_path), exc)
            return None
        return self


def install() -> None:
    """Put the package locator first in numba's list (idempotent)."""
    classes = caching.CacheImpl._locator_classes
    if PackageCacheLocator not in classes:
        classes.insert(0, PackageCacheLocator)


def cache_is_cold(dispatcher, args: tuple) -> bool:
    """True when calling a cached numba function with ``args`` compiles: no version for
    their types is in memory, nor in the function's disk index (each compiled time loop,
    one per problem and method, is a separate entry: tens of seconds the first time)."""
    sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    if sig in dispatcher.overloads:
        return False
    try:
        cache = dispatcher._cache
        index = cache._cache_file._load_index()
    except (AttributeError, OSError):  # no disk cache for it (uncacheable, or unwritable)
        return True
    return cache._index_key(sig, dispatcher.targetctx.codegen()) not in index


def load_compiled(dispatcher, args: tuple) -> float:
    """Compile, or load from the disk cache, the version of a numba function for ``args``
    without calling it; returns the seconds that took (about 0 when it is in memory
    already; 0 without numba's compiler, NUMBA_DISABLE_JIT). A run times this apart from
    its integration."""
    compile_ = getattr(dispatcher, "compile", None)
    if compile_ is None:
        return 0.0
    t0 = time.perf_counter()
    sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    if sig not in dispatcher.overloads:
        compile_(sig)
    return time.perf_counter() - t0


# on import: every module of this package that defines a cached kernel imports this module
# first (``from .. import _numba_cache``), so ``import stokesfil`` itself loads no numba
install()
