"""Start states that a preset asks for and that take a run to make: the ``limit-cycle-start``
preset's filaments 2.. start from the single filament's late-time beat at their phase.

Apart from :mod:`.presets` (which is data) because making such a start integrates a scene:
this module sits above the integrators, presets below the scene.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .. import observables as obs
from ..errors import ParameterError
from ..integrators import integrate
from . import presets
from .scene import Scene


def prepare(scene: Scene) -> Scene:
    """The scene with its preset's start applied (unchanged for a straight start)."""
    p = presets.get(scene.preset)
    if p.start == "limit-cycle" and scene.n_filaments > 1:
        return limit_cycle_start(scene)
    return scene


#: late-time window of the single-filament run that provides the limit-cycle shapes
LIMIT_CYCLE_BEATS = 6


def limit_cycle_shapes(scene, filament: int = 1):
    """Samples of one late-time beat of filament ``filament`` of the scene run alone:
    (phases (S,), alphas (S,), segment angles (S, N)) on the same N, K, eps, wall and base
    height, with the filament's own M_b and switch targets, from a straight start."""
    f = scene.filaments[filament]
    alone = replace(scene, filaments=(replace(f, base_x=0.0, base_y=0.0, phase=None,
                                              tilt=f.mean_angle, alpha=1,
                                              segment_angles=None),),
                    preset=presets.DEFAULT_PRESET)
    assert isinstance(alone, Scene)
    # a first run finds the period; the beat has settled after a few periods
    probe = integrate(alone, "ros34pw2", 4.0, stop_after_events=8)
    period = obs.beat_period_estimate(probe) or 4.0
    t_end = (LIMIT_CYCLE_BEATS + 2) * period
    run = integrate(alone, "ros34pw2", t_end, sample_dt=min(1e-3, period / 400))
    late = run.t >= t_end - 1.05 * period
    nodes = obs.node_positions(run, 0)[late]
    angles = obs.segment_angles(nodes)
    phases = obs.phases(run)[late, 0]
    return phases, run.alpha[late, 0], np.asarray(angles)


def limit_cycle_start(scene):
    """Filaments 2.. start from the limit-cycle shape at their phase (filament 1 unchanged).

    The sample of the single filament's late beat nearest in phase (with the same alpha) gives
    the segment angles; the filament keeps its phase, so alpha and dphi(0) are unchanged.
    """
    filaments = list(scene.filaments)
    for k in range(1, len(filaments)):
        f = filaments[k]
        if f.phase is None:
            raise ParameterError(f"preset {scene.preset} needs filament {k + 1} to be given "
                                 "a phase (a pair scene sets it from dphi0)")
        phases, alphas, angles = limit_cycle_shapes(scene, k)
        _, alpha = f.initial_tilt_alpha()
        dist = np.abs((phases - f.phase + 0.5) % 1.0 - 0.5)
        dist[alphas != alpha] = math.inf
        i = int(np.argmin(dist))
        shape = angles[i]
        # the base segment must not start past its target: the nearest sample sits at most a
        # sampling step from the phase, so shift the shape rigidly onto the phase's base angle
        tilt, _ = f.initial_tilt_alpha()
        shape = shape - shape[0] + tilt
        filaments[k] = replace(f, segment_angles=tuple(float(a) for a in shape))
    return replace(scene, filaments=tuple(filaments))
