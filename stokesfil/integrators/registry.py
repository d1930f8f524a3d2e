"""Registry of integrators: ``stokesfil run --integrator NAME`` looks names up here.

Native methods share the compiled step contract (:mod:`.base`); peers (scipy ``solve_ivp``,
SUNDIALS CVODE) run on the same compiled RHS and Jacobian through :mod:`.peers`.
"""

from __future__ import annotations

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
    try:
        return METHODS[name]
    except KeyError:
        raise ParameterError(
            f"integrator must be one of {', '.join(METHODS)}, got {name!r}"
        ) from None


def names() -> list[str]:
    return list(METHODS)
