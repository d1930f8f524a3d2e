"""Registry of integrators: ``stokesfil run --integrator NAME`` looks names up here.

Native methods share the compiled step contract (:mod:`.base`); peers (scipy ``solve_ivp``,
SUNDIALS CVODE) run on the same compiled RHS and Jacobian through :mod:`.peers`; plugins
(a user's own methods, the contract of :mod:`.plugins`) are registered without editing the
package: :func:`load_plugin` (``--plugin MODULE_OR_FILE``; also every source in the
environment variable :data:`PLUGINS_ENV`, so that worker processes load them too) and the
entry-point group :data:`ENTRY_POINT_GROUP`, both loaded by :func:`load_plugins`.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from .base import MethodInfo
from .bdf import BDF
from .euler import Euler
from .result import DEFAULTS, SCENE_SIZES, default_method
from .rk4 import RK4
from .rosenbrock import ROS2, ROS34PW2, SEMI_IMPLICIT

_NATIVE = {m.info.name: m for m in (Euler(), RK4(), SEMI_IMPLICIT, ROS2, ROS34PW2,
                                       BDF())}


class PeerMethod:
    """A method run by an external library; see :mod:`stokesfil.integrators.peers`."""

    def __init__(self, info: MethodInfo):
        self.info = info


_PEERS = {
    m.info.name: m
    for m in (
        PeerMethod(MethodInfo("scipy-bdf", 5, "implicit", True,
                              "scipy solve_ivp BDF (orders 1-5), analytic Jacobian M J_f",
                              default_rtol=1e-6, kind="peer")),
        PeerMethod(MethodInfo("scipy-radau", 5, "implicit", True,
                              "scipy solve_ivp Radau IIA (order 5), analytic Jacobian M J_f",
                              default_rtol=1e-6, kind="peer")),
        PeerMethod(MethodInfo("scipy-lsoda", 5, "implicit", True,
                              "scipy solve_ivp LSODA (Adams/BDF switching), Jacobian M J_f",
                              default_rtol=1e-6, kind="peer")),
        PeerMethod(MethodInfo("cvode", 5, "implicit", True,
                              "SUNDIALS CVODE BDF via scikit-sundae, dense Jacobian M J_f",
                              default_rtol=1e-6, kind="peer", requires="peers")),
        PeerMethod(MethodInfo("cvode-compiled", 5, "implicit", True,
                              "SUNDIALS CVODE BDF, compiled RHS/Jacobian/roots, no Python "
                              "in its loop", default_rtol=1e-6, kind="peer",
                              requires="peers")),
        PeerMethod(MethodInfo("lsoda-compiled", 12, "implicit", True,
                              "LSODA via numbalsoda, compiled RHS (FD Jacobian), switches by "
                              "bisection on restarts", default_rtol=1e-6, kind="peer",
                              requires="lsoda")),
    )
}
#: CVODE's Adams-Moulton (Newton iteration on the same dense Jacobian), compiled like
#: cvode-compiled. Measured, not listed: not competitive on this stiff problem (2.2x the
#: time of cvode-compiled on one filament, 1.6x its steps on the pair;
#: reports/peers/compiled.md), so it is not offered by name; benchmarks/compiled_peers.py
#: runs it as this object.
CVODE_ADAMS_COMPILED = PeerMethod(MethodInfo(
    "cvode-adams-compiled", 12, "implicit", True,
    "SUNDIALS CVODE Adams-Moulton (Newton, dense Jacobian), compiled", default_rtol=1e-6,
    kind="peer", requires="peers"))
#: peers whose whole run is compiled (:mod:`.cvode_compiled`), by name
COMPILED_PEERS = ("cvode-compiled", CVODE_ADAMS_COMPILED.info.name)
#: the peer run by :mod:`.lsoda_compiled`
LSODA_COMPILED = "lsoda-compiled"

METHODS = {**_NATIVE, **_PEERS}
#: what ``stokesfil run`` uses for one filament (pairs: :func:`default_for`); the cheapest
#: setting at omega error <= 1e-3 in reports/work_precision.md
DEFAULT_INTEGRATOR = DEFAULTS["integrator"]


def default_for(n_filaments: int) -> tuple[str, float | None]:
    """(integrator, rtol) used when no method is given, for a scene of n_filaments."""
    return default_method(n_filaments)


def defaults_by_size() -> dict[str, tuple[str, float | None]]:
    """scene size ('single', 'pair') -> (integrator, rtol): what ``stokesfil integrators``
    prints."""
    return {size: DEFAULTS["scene_defaults"][size] for size in SCENE_SIZES}


def get(name: str):
    """The method registered as ``name`` (ParameterError listing the names otherwise)."""
    if name not in METHODS:
        load_plugins()
    try:
        return METHODS[name]
    except KeyError:
        raise ParameterError(
            f"integrator must be one of {', '.join(METHODS)}, got {name!r}"
        ) from None


#: the module each optional extra of :attr:`MethodInfo.requires` provides
EXTRA_IMPORTS = {"peers": "sksundae", "lsoda": "numbalsoda"}


def missing_extra(name: str) -> str | None:
    """Why method ``name`` cannot run on this installation (the optional extra it requires
    is not installed), or None when it can."""
    requires = get(name).info.requires
    if requires is None:
        return None
    module = EXTRA_IMPORTS.get(requires, requires)
    if importlib.util.find_spec(module) is None:
        return f"{name} needs the optional extra '{requires}' ({module} is not installed)"
    return None


def names() -> list[str]:
    """Every registered name, the installed and listed plugins' included."""
    load_plugins()
    return list(METHODS)


#: entry-point group of installed plugins: each entry point names a method object (the
#: contract of :mod:`.plugins`) or a list of them
ENTRY_POINT_GROUP = "stokesfil.integrators"
#: environment variable of plugin sources (module names or .py files, os.pathsep-separated)
PLUGINS_ENV = "STOKESFIL_PLUGINS"
_LOADED_SOURCES: set[str] = set()
_ENTRY_POINTS_LOADED = [False]


def register(method: Any) -> None:
    """Add a plugin method (the contract of :mod:`.plugins`) to the registry; a one-line
    ParameterError when it does not follow the contract or its name is taken."""
    info = getattr(method, "info", None)
    if not isinstance(info, MethodInfo) or info.kind != "plugin":
        raise ParameterError(f"plugin method {method!r} must have an info = MethodInfo(..., "
                             "kind='plugin')")
    stretch = callable(getattr(method, "stretch", None))
    if not stretch and not callable(getattr(method, "step", None)):
        raise ParameterError(f"plugin method {info.name} must have a step(ode, alpha, t, y, "
                             "h) method (or stretch(ode, alpha, t, y, t_end, t_eval))")
    if stretch and not info.adaptive:
        raise ParameterError(f"plugin method {info.name} has stretch(): its library chooses "
                             "its steps, so its MethodInfo needs adaptive=True")
    if info.adaptive and info.default_rtol is None:
        raise ParameterError(f"plugin method {info.name} is adaptive: its MethodInfo needs "
                             "default_rtol")
    if not info.adaptive and info.default_dt is None:
        raise ParameterError(f"plugin method {info.name} has a fixed step: its MethodInfo "
                             "needs default_dt")
    existing = METHODS.get(info.name)
    if existing is not None and existing is not method:
        if type(existing).__qualname__ == type(method).__qualname__ and \
                existing.info == info:
            return  # the same plugin loaded again (from the environment, say)
        raise ParameterError(f"plugin integrator name {info.name!r} is already registered")
    METHODS[info.name] = method


def _import_source(source: str):
    """The module of a plugin source: a .py file path or an importable module name."""
    path = Path(source)
    if source.endswith(".py") or path.is_file():
        if not path.is_file():
            raise ParameterError(f"--plugin must be an importable module or a .py file, got "
                                 f"{source!r} (no such file)")
        name = "stokesfil_plugin_" + path.stem
        spec = importlib.util.spec_from_file_location(name, path.resolve())
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module
    try:
        return importlib.import_module(source)
    except ImportError as exc:
        raise ParameterError(f"--plugin must be an importable module or a .py file, got "
                             f"{source!r} ({exc})") from None


def load_plugin(source: str) -> list[str]:
    """Register the methods of a plugin source (module or .py file: its list
    ``STOKESFIL_INTEGRATORS``) and add it to :data:`PLUGINS_ENV` for worker processes;
    returns the names registered."""
    key = str(Path(source).resolve()) if source.endswith(".py") else source
    module = _import_source(source)
    methods = getattr(module, "STOKESFIL_INTEGRATORS", None)
    if not isinstance(methods, list | tuple) or not methods:
        raise ParameterError(f"plugin {source} must define STOKESFIL_INTEGRATORS, a list of "
                             "method objects")
    for method in methods:
        register(method)
    _LOADED_SOURCES.add(key)
    listed = [s for s in os.environ.get(PLUGINS_ENV, "").split(os.pathsep) if s]
    if key not in listed:
        os.environ[PLUGINS_ENV] = os.pathsep.join([*listed, key])
    return [m.info.name for m in methods]


def load_plugins() -> None:
    """Register the installed plugins (entry points of :data:`ENTRY_POINT_GROUP`, once) and
    the sources listed in :data:`PLUGINS_ENV` not loaded yet."""
    for source in os.environ.get(PLUGINS_ENV, "").split(os.pathsep):
        if source and source not in _LOADED_SOURCES:
            load_plugin(source)
    if _ENTRY_POINTS_LOADED[0]:
        return
    _ENTRY_POINTS_LOADED[0] = True
    from importlib.metadata import entry_points

    for entry in entry_points(group=ENTRY_POINT_GROUP):
        loaded = entry.load()
        for method in loaded if isinstance(loaded, list | tuple) else [loaded]:
            register(method)
