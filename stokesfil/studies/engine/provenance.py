"""Where and how a report was made: machine, load, versions, source commit, command, time."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

#: tracked paths whose modification makes a report "dirty" (generated reports excluded)
SOURCE_PATHS = ("stokesfil", "pyproject.toml", "verification")


def checkout_root() -> Path | None:
    """The source checkout the package was imported from, or None when it is installed
    outside one (the directory above ``stokesfil/`` holding ``pyproject.toml``)."""
    root = Path(__file__).resolve().parents[3]
    return root if (root / "pyproject.toml").is_file() else None


def cpu_model() -> str:
    """The CPU model name (Linux: /proc/cpuinfo; elsewhere what platform reports)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


#: the instruction-set features that decide how the compiled loops vectorize
VECTOR_FEATURES = ("sse4.2", "avx", "avx2", "fma", "avx512f")


def cpu_target() -> str:
    """What numba compiles for on this machine: LLVM's name of the host CPU (or
    NUMBA_CPU_NAME) and which of VECTOR_FEATURES it has, e.g. ``znver1: sse4.2 avx avx2 fma,
    no avx512f``. The same source runs at different speeds per CPU mostly through these
    (how wide the mobility loops vectorize)."""
    import llvmlite.binding as ll
    from numba.core import config

    name = config.CPU_NAME or ll.get_host_cpu_name()
    features = config.CPU_FEATURES or ll.get_host_cpu_features().flatten()
    have = {f[1:] for f in features.split(",") if f.startswith("+")}
    yes = [f for f in VECTOR_FEATURES if f in have]
    no = [f for f in VECTOR_FEATURES if f not in have]
    return f"{name}: {' '.join(yes) or 'none of ' + ' '.join(VECTOR_FEATURES)}" + (
        f", no {' '.join(no)}" if no and yes else "")


def load_average() -> list[float] | None:
    """1, 5 and 15 minute load averages, or None where the OS has none."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def versions() -> dict[str, str]:
    """Versions of the interpreter and the libraries that set the numbers and the speed."""
    import numba
    import numpy
    import scipy

    from ... import __version__

    return {"stokesfil": __version__, "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__,
            "numba": numba.__version__}


def source_revision(root: Path | None = None) -> tuple[str | None, bool | None]:
    """(git commit, whether tracked source files differ from it); (None, None) outside a
    git checkout."""
    root = checkout_root() if root is None else root
    if root is None:
        return None, None
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                 *SOURCE_PATHS], cwd=root, capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None, None
    return commit, bool(status)


@dataclass
class Provenance:
    """The provenance record of one report (the ``provenance`` entry of its JSON).

    Make it with :meth:`start` before the studies run and call :meth:`finish` after them:
    the load average is read at both ends, since on a shared machine it moves.
    """

    command: str
    started: str
    cpu: str
    cores: int | None
    cpu_target: str
    platform: str
    versions: dict[str, str]
    commit: str | None
    dirty: bool | None
    load_start: list[float] | None
    load_end: list[float] | None = None
    wall_seconds: float | None = None
    notes: dict[str, Any] = field(default_factory=dict)
    _t0: float = field(default=0.0, repr=False)

    @classmethod
    def start(cls, command: str, **notes: Any) -> Provenance:
        """Record the machine, versions and commit now; ``notes`` are extra facts (e.g.
        the BLAS threads the run limited)."""
        commit, dirty = source_revision()
        return cls(command=command, started=time.strftime("%Y-%m-%d %H:%M:%S %Z"),
                   cpu=cpu_model(), cores=os.cpu_count(), cpu_target=cpu_target(),
                   platform=platform.platform(),
                   versions=versions(), commit=commit, dirty=dirty,
                   load_start=load_average(), notes=dict(notes), _t0=time.perf_counter())

    def finish(self) -> Provenance:
        """Set the wall time and the load average at the end; returns self."""
        self.wall_seconds = time.perf_counter() - self._t0
        self.load_end = load_average()
        return self

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("_t0")
        return out

    def markdown(self) -> str:
        """One paragraph for the head of a report."""
        v = self.versions
        wall = "?" if self.wall_seconds is None else f"{self.wall_seconds:.0f}"
        commit = f"`{self.commit[:12]}`" if self.commit else "unknown"
        if self.dirty:
            commit += " (with modified tracked files)"
        return (f"Generated by `{self.command}` at commit {commit}, {self.started}; "
                f"{wall} s wall time on {self.cpu} (compiled for {self.cpu_target}), "
                f"{self.cores} cores, load average "
                f"{_load(self.load_start)} at start and {_load(self.load_end)} at end; "
                f"Python {v.get('python')}, numpy {v.get('numpy')}, scipy {v.get('scipy')}, "
                f"numba {v.get('numba')}.")


def _load(load: list[float] | None) -> str:
    return "n/a" if load is None else "/".join(f"{x:.2f}" for x in load)
