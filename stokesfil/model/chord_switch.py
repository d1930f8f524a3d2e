"""The switch read at a fixed arclength (Scene.switch_arclength): a candidate discretization
whose switch does not depend on N.

docs/model.md §5 switches on theta_b, the angle of the first segment, whose length ds
shrinks with N. Here the switch angle is that of the chord from the base r_0 to the point
r(s*) at arclength s* of the discrete filament, interpolated linearly between the nodes
(x* = s* / ds = j + w, 0 <= w < 1: r(s*) = (1 - w) r_j + w r_{j+1}):

    theta_s* = arcsin((r(s*) - r_0) . e1 / |r(s*) - r_0|),   g_k = alpha_k (theta_s* - target_k).

For s* <= ds it is the literal switch (the point lies on the first segment), at any N.
Forces, mobility and the RHS are those of the literal system (the same compiled functions,
specialised for this system type); only the switch functions differ. The phase observables
still read the first segment.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .. import (
    _numba_cache,  # noqa: F401 - installs the cache locator before the njit below
    problem,
)
from .system import (
    PlanarSystem,
    failure_reason,
    filament_blocks,
    make_system_work,
    system_admissible,
    system_rhs,
    system_rhs_and_block_jacobian,
    system_rhs_and_jacobian,
)

#: :class:`~.system.PlanarSystem` plus switch_position, x* = s* / ds in (0, N]: the point
#: whose chord angle the switch reads, in units of ds (an integer is node x*)
ChordSwitchSystem = NamedTuple("ChordSwitchSystem", [*PlanarSystem.__annotations__.items(),
                                                     ("switch_position", "float")])


@njit(cache=True)
def chord_switch_functions(system, alpha, y, out):
    """g_k = alpha_k (theta_s*,k - target_k); filament k must flip when out[k] >= 0."""
    n = system.n_segments
    # x* = j + w with node j + 1 <= N: the point is on segment j (w = 1 at the tip)
    j = min(int(np.floor(system.switch_position)), n - 1)
    w = system.switch_position - j
    for k in range(system.n_filaments):
        i = 2 * (k * n + j)  # node j + 1; node j is the base for j = 0
        if j == 0:
            lx, lz = system.base[k, 0], system.base[k, 1]
        else:
            lx, lz = y[i - 2], y[i - 1]
        dx = lx + w * (y[i] - lx) - system.base[k, 0]
        dz = lz + w * (y[i + 1] - lz) - system.base[k, 1]
        angle = np.arcsin(dx / np.sqrt(dx * dx + dz * dz))
        target = system.theta_right[k] if alpha[k] > 0 else system.theta_left[k]
        out[k] = alpha[k] * (angle - target)


problem.register(ChordSwitchSystem, problem.ProblemFunctions(
    rhs=system_rhs, rhs_and_jacobian=system_rhs_and_jacobian,
    switch_functions=chord_switch_functions, admissible=system_admissible,
    make_work=make_system_work, failure_reason=failure_reason,
    rhs_and_block_jacobian=system_rhs_and_block_jacobian, jacobian_blocks=filament_blocks,
))
