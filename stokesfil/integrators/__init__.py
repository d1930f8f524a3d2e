"""Time integrators: one module per method, one step contract (:mod:`.base`), a registry,
and the driver that owns switch events (:mod:`.driver`)."""

from .driver import RunResult, integrate
from .registry import METHODS, get, names

__all__ = ["RunResult", "integrate", "METHODS", "get", "names"]
