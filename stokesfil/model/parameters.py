"""The allowed range of every scene parameter, stated once.

``stokesfil run`` (flags and scene files, through :meth:`Scene.validate`), the sweep kinds'
grid checks (:class:`stokesfil.sweep.kinds.Param`) and the help texts all read these
bounds, so a value that one of them accepts is accepted by all (a range that depends on
another parameter, eps against ds, is checked by :meth:`Scene.validate`, which every sweep
kind calls when it resolves a point, before anything runs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import check_range


@dataclass(frozen=True)
class Bounds:
    """An interval of allowed values: (low, high), each end open or closed."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = True
    high_open: bool = True

    def check(self, name: str, value: Any) -> float:
        """float(value), or a one-line ParameterError naming ``name`` and the interval."""
        return check_range(name, value, self.low, self.high, low_open=self.low_open,
                           high_open=self.high_open)

    def kwargs(self) -> dict[str, Any]:
        """The bounds as keyword arguments of a sweep :class:`Param`."""
        return {"low": self.low, "high": self.high, "low_open": self.low_open,
                "high_open": self.high_open}

    def text(self) -> str:
        """The interval as the error messages write it, e.g. ``(0, inf)``."""
        return (f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}"
                f"{')' if self.high_open else ']'}")


#: the most filaments a scene may have (a row of 64 is 2 x 64 x N unknowns: 2560 at N = 20)
MAX_FILAMENTS = 64
#: bases closer than this can touch during a beat (docs/model.md §1: "d > 0.4")
MIN_SEPARATION = 0.4

#: M_b (B / l); 0 is an undriven filament (it relaxes and never switches: no beat to measure)
BASE_MOMENT = Bounds(0.0, low_open=False)
#: N, segments per filament
SEGMENTS = Bounds(2, 2000, low_open=False, high_open=False)
#: K (B / l^2)
STIFFNESS = Bounds(0.0)
#: Theta, the symmetric half-width of the switch (rad)
HALF_WIDTH = Bounds(0.0, math.pi / 2)
#: theta_L, theta_R, signed switch targets (rad)
TARGET_ANGLE = Bounds(-math.pi / 2, math.pi / 2)
#: d, base separation of neighbouring filaments (l)
SEPARATION = Bounds(MIN_SEPARATION)
#: dphi(0), initial phase difference of a pair (cycles)
PHASE_DIFFERENCE = Bounds(-1.0, 1.0, low_open=False, high_open=False)
#: psi, the angle (rad) of a pair's bond to the beat plane x-z: 0 along x (the paper's
#: pair), pi/2 side by side across the beat plane; the mirror y -> -y makes -psi a copy
PAIR_ANGLE = Bounds(-math.pi, math.pi, low_open=False, high_open=False)
#: the axes a row of filaments may stand along (the beat plane is x-z)
ROW_AXES = ("x", "y")
#: the lattices of a carpet: square (a1 = d e1, a2 = d e2) and hexagonal (a1 = d e1,
#: a2 = d (1/2, sqrt(3)/2))
LATTICES = ("square", "hex")
