"""Run kinds ``filament-pair`` (the paper's pair, docs/model.md §6) and ``filament`` (one
filament: the single-filament omega the pair figures compare with).

The pair is :func:`stokesfil.model.scene.pair_scene`: filament 1 at x = 0 straight with
alpha = +1 (phase 0.25), filament 2 at x = d placed so that phi_2(0) - phi_1(0) = dphi0.
A run integrates to T with the default integrator of :data:`stokesfil.integrators.result.
DEFAULTS` unless ``--integrator`` says otherwise and reports Q over [T*, T] (exact, from the
switch events), each filament's omega over [T*, T], the phase difference at T and the work.
"""

from __future__ import annotations

import math
from typing import Any

from ..integrators.result import (
    DEFAULTS,
    EVENT_POLICIES,
    MAX_T,
    default_method,
    resolve_settings,
)
from ..model import presets
from ..model.parameters import (
    BASE_MOMENT,
    HALF_WIDTH,
    MIN_SEPARATION,
    PAIR_ANGLE,
    PHASE_DIFFERENCE,
    SEGMENTS,
    SEPARATION,
    STIFFNESS,
    TARGET_ANGLE,
)
from ..model.scene import (
    HYDRODYNAMICS,
    MAX_EPS,
    MAX_RADIUS,
    MIN_EPS_PER_DS,
    PAPER_RADIUS,
    has_wall,
)
from .kinds import Column, MonteCarlo, Param, RunKind, canonical_float, register_kind

#: sampling interval of a sweep run: Q and omega come from the exact switch events, the
#: samples only give the phase difference at T and the strain check
SAMPLE_DT = 0.01
#: bumped when the same parameters would give different results
MODEL_VERSION = "1"
#: the runs on the 3D problem (a scene the planar problem cannot represent): "2" since the
#: motor at the base is projected normal to the tangent at s = 0 (it was the tangent at
#: ds / 2: an O(ds) error off the plane); the planar runs are unchanged and keep "1"
MODEL_VERSION_3D = "2"
PAPER_THETA = 0.15 * math.pi


def _integrator_names() -> tuple[str, ...]:
    from ..integrators.registry import names

    return tuple(names())


SCENE_PARAMS = (
    Param("Mb", float, 1.0, "base moment M_b (B / l)", **BASE_MOMENT.kwargs()),
    Param("N", int, 20, "segments per filament", **SEGMENTS.kwargs()),
    Param("K", float, 5000.0, "tensile stiffness K", **STIFFNESS.kwargs()),
    Param("eps", float, None, f"Stokeslet regularization (default ds = 1/N; allowed "
          f"[{MIN_EPS_PER_DS:g} ds, {MAX_EPS:g}])", low=0.0, high=MAX_EPS, high_open=False),
    Param("theta", float, PAPER_THETA, "symmetric switch half-width Theta (rad)",
          **HALF_WIDTH.kwargs()),
    Param("theta_left", float, None, "signed left target theta_L (rad; default -theta)",
          **TARGET_ANGLE.kwargs()),
    Param("theta_right", float, None, "signed right target theta_R (rad; default +theta)",
          **TARGET_ANGLE.kwargs()),
    Param("no_wall", bool, False, "free space instead of the wall", sweepable=False),
    Param("hydrodynamics", str, "stokeslets", "hydrodynamic model (docs/model.md §4, §9)",
          choices=HYDRODYNAMICS),
    Param("a", float, PAPER_RADIUS, "filament radius a (l) of the slender models rft / sbt",
          low=0.0, high=MAX_RADIUS, high_open=False),
    Param("preset", str, presets.DEFAULT_PRESET, "named reading (stokesfil presets); it sets "
          "the parameters left at their defaults", choices=tuple(presets.PRESETS)),
)
RUN_PARAMS = (
    Param("T", float, DEFAULTS["T"], "end time (units of l^4 mu / B)", low=0.0, high=MAX_T,
          high_open=False),
    Param("Tstar", float, None, "start of the window of Q and omega (default 0.75 T)",
          low=0.0, low_open=False),
    Param("integrator", str, None, "integrator (stokesfil integrators; default the fastest "
          "at omega error <= 1e-3 for the scene size, with its rtol)",
          choices=None),
    Param("dt", float, None, "time step (fixed-step) or first step (adaptive)", low=0.0,
          high=1.0),
    Param("rtol", float, None, "relative tolerance (adaptive methods; default the method's)",
          low=0.0, high=1.0),
    Param("atol", float, None, "absolute tolerance (default rtol)", low=0.0, high=1.0),
    Param("events", str, DEFAULTS["events"], "switch policy", choices=EVENT_POLICIES),
    Param("max_strain", float, DEFAULTS["max_strain"], "strain bound of a step", low=0.0),
)
PAIR_PARAMS = (
    SCENE_PARAMS[:1]
    + (Param("d", float, 0.7, f"base separation d (l), > {MIN_SEPARATION:g} so the filaments "
             "cannot touch", **SEPARATION.kwargs()),
       Param("dphi0", float, 0.49, "initial phase difference phi_2(0) - phi_1(0)",
             **PHASE_DIFFERENCE.kwargs()),
       Param("psi", float, 0.0, "angle (rad) of the pair's bond to the beat plane: filament "
             "2 at (d cos psi, d sin psi); 0 along x, pi/2 side by side (a 3D run)",
             **PAIR_ANGLE.kwargs()))
    + SCENE_PARAMS[1:]
    + (Param("no_coupling", bool, False, "no hydrodynamic coupling between the filaments",
             sweepable=False),)
    + RUN_PARAMS
)
FILAMENT_PARAMS = SCENE_PARAMS + RUN_PARAMS
SCENE_DEFAULTS = {p.name: p.default for p in SCENE_PARAMS}
RUN_DEFAULTS = {p.name: p.default for p in RUN_PARAMS}

WORK_COLUMNS = (
    Column("steps", "accepted steps", "d"),
    Column("rejected_steps", "rejected steps", "d"),
    Column("rhs_evals", "right-hand-side evaluations", "d"),
    Column("integrate_seconds", "wall time in the integration loop (s)", ".3g"),
)


def resolve_common(params: dict[str, Any]) -> dict[str, Any]:
    """Fill the defaults that depend on other parameters; the canonical parameters of a run
    (switch targets as theta_left/right, eps, T*, the integrator's dt and tolerances)."""
    from ..errors import ParameterError

    p = _with_preset(dict(params))
    if p.get("preset") == presets.DEFAULT_PRESET:
        # the literal reading is the model itself: its runs keep the keys they had before
        # presets existed, so stores made then are still reused
        del p["preset"]
    theta = p.pop("theta")
    p["theta_left"] = -theta if p.get("theta_left") is None else p["theta_left"]
    p["theta_right"] = theta if p.get("theta_right") is None else p["theta_right"]
    if not p["theta_left"] < p["theta_right"]:
        raise ParameterError(f"--theta-left must be below --theta-right, got "
                             f"{p['theta_left']:g} and {p['theta_right']:g}")
    p["eps"] = canonical_float(1.0 / p["N"]) if p.get("eps") is None else p["eps"]
    p["wall"] = not p.pop("no_wall")
    if not has_wall(p.get("hydrodynamics", "stokeslets")):
        p["wall"] = False  # rft has no wall: its key says what runs (Scene records it too)
    if p.get("hydrodynamics", "stokeslets") == "stokeslets":
        # today's model does not read the radius: its runs keep the keys they had before
        # the slender models existed, so the committed stores are still reused
        p.pop("hydrodynamics", None)
        if p.pop("a", PAPER_RADIUS) != PAPER_RADIUS:  # refused, not dropped (Scene.validate)
            raise ParameterError("--a (filament radius) is read by rft and sbt only; "
                                 "hydrodynamics = stokeslets uses --eps")
    if "no_coupling" in p:
        p["coupled"] = not p.pop("no_coupling")
    # the default geometry (a pair along x, a row along x) keeps the keys it had before
    # psi and row_axis existed, so the committed stores are still reused
    if p.get("psi") == 0.0:
        del p["psi"]
    if p.get("row_axis") == "x":
        del p["row_axis"]
    # the checks of `stokesfil run` and of a scene file, before any run
    _scene(p, start=False).validate()
    return resolve_run(p, p.get("filaments", 2 if "d" in p else 1))


def resolve_run(p: dict[str, Any], n_filaments: int) -> dict[str, Any]:
    """The run parameters of ``p`` in canonical form, in place: T* (default 0.75 T, below T),
    the integrator (default: the one for this many filaments, with its rtol), its dt and
    tolerances as the run will use them. Shared by every kind that integrates a scene."""
    from ..errors import ParameterError
    from ..integrators.registry import get

    t_end = p["T"]
    p["Tstar"] = canonical_float(0.75 * t_end) if p.get("Tstar") is None else p["Tstar"]
    if not p["Tstar"] < t_end:
        raise ParameterError(f"--Tstar must be below --T, got Tstar={p['Tstar']:g}, T={t_end:g}")
    if p.get("integrator") is None:  # the default of this scene size, and its tolerance
        p["integrator"], default_rtol = default_method(n_filaments)
        if p.get("rtol") is None:
            p["rtol"] = default_rtol
    info = get(p["integrator"]).info
    settings = resolve_settings(info, t_end, p.get("dt"), p.get("rtol"), p.get("atol"),
                                p["events"], SAMPLE_DT)
    # None where the method has no such setting: no tolerances at a fixed step, no first
    # step of ours under a library's own step control (the peers)
    for key in ("dt", "rtol", "atol"):
        value = settings.get(key)
        p[key] = None if value is None else canonical_float(value)
    return p


def _with_preset(p: dict[str, Any]) -> dict[str, Any]:
    """The preset's K, eps and run options where the parameter is at its default."""
    reading = presets.get(p.get("preset", presets.DEFAULT_PRESET))
    over = reading.scene_overrides(p["N"])
    if "stiffness" in over and p["K"] == SCENE_DEFAULTS["K"]:
        p["K"] = canonical_float(over["stiffness"])
    if "eps" in over and p.get("eps") is None:
        p["eps"] = canonical_float(over["eps"])
    for key, value in reading.run.items():
        if key in RUN_DEFAULTS and p.get(key) == RUN_DEFAULTS[key]:
            p[key] = value
    return p


def _scene(p: dict[str, Any], start: bool = True):
    """The scene of resolved parameters; ``start`` False leaves out a preset's start state
    (the limit-cycle start integrates the filament alone: not for checking a point)."""
    from ..model.scene import pair_scene, row_scene, single_scene
    from ..model.starts import prepare

    # the preset's fields that are not sweep parameters (base height, Stokeslet placement,
    # switch arclength, tension model)
    own = ("base_height", "stokeslets", "switch_arclength", "tension", "wall_mobility",
           "motor_length", "preset")
    extra = {k: v for k, v in presets.get(p.get("preset", presets.DEFAULT_PRESET))
             .scene_overrides(p["N"]).items() if k in own}
    options = dict(n_segments=p["N"], stiffness=p["K"], eps=p["eps"], wall=p["wall"],
                   theta_left=p["theta_left"], theta_right=p["theta_right"], **extra)
    if "hydrodynamics" in p:
        options.update(hydrodynamics=p["hydrodynamics"], radius=p["a"])
    if "filaments" in p:
        return row_scene(p["filaments"], p["d"], p["dphi0"], base_moment=p["Mb"],
                         phases=start_phases(p["filaments"], p.get("start_seed")),
                         axis=p.get("row_axis", "x"), coupled=p["coupled"], **options)
    if "d" in p:
        scene = pair_scene(separation=p["d"], phase_difference=p["dphi0"],
                           base_moment=p["Mb"], psi=p.get("psi", 0.0), coupled=p["coupled"],
                           **options)
        return prepare(scene) if start else scene
    return single_scene(base_moment=p["Mb"], **options)


def start_phases(n: int, seed: int | None):
    """Random start phases of a row (filament 1 at 0, the others ~ U(-0.5, 0.5) from a
    generator seeded with ``seed``), or None (then phi_k(0) = 0.25 + k dphi0)."""
    if seed is None:
        return None
    import numpy as np

    phases = np.random.default_rng(int(seed)).uniform(-0.5, 0.5, int(n))
    phases[0] = 0.0
    return phases


def _integrate(p: dict[str, Any], t_end: float):
    from ..integrators import integrate

    return integrate(_scene(p), p["integrator"], t_end, dt=p["dt"], rtol=p["rtol"],
                     atol=p["atol"], events=p["events"], sample_dt=SAMPLE_DT,
                     max_strain=p["max_strain"])


def _work(result) -> dict[str, Any]:
    return {"steps": result.stats["steps"], "rejected_steps": result.stats.get("rejected_steps"),
            "rhs_evals": result.stats["rhs_evals"],
            "jacobian_evals": result.stats.get("jacobian_evals"),
            "integrate_seconds": result.wall_seconds, "n_switches": int(result.event_t.size)}


def wrapped_phase_difference(phi1: float, phi2: float) -> float:
    """phi_2 - phi_1 wrapped to [-0.5, 0.5)."""
    return (phi2 - phi1 + 0.5) % 1.0 - 0.5


def run_pair(p: dict[str, Any]) -> dict[str, Any]:
    """One pair run: Q over [T*, T] and over its last two quarters, omega of each
    filament, the locked phase lag over [T*, T] (observables.phase_lag), dphi at T, work."""
    from .. import observables as obs

    result = _integrate(p, p["T"])
    phi = obs.phases(result)[-1]
    quarter = 0.25 * (p["T"] - p["Tstar"])
    late = [p["Tstar"] + 2 * quarter, p["Tstar"] + 3 * quarter, p["T"]]
    # Q is None where obs.q_note says it is not measured (obs.measured_q), and so are Q over
    # the window's third and fourth quarters: a Q still drifting between them is a transient
    unmeasured = obs.q_note(result, p["Tstar"]) is not None
    lag = obs.phase_lag(obs.left_switch_times(result, 0), obs.left_switch_times(result, 1),
                        p["Tstar"], p["T"])
    return {"Q": None if unmeasured else obs.sync_order_parameter(result, p["Tstar"]),
            "Q_q3": None if unmeasured else obs.sync_order_parameter(result, late[0],
                                                                     t_to=late[1]),
            "Q_q4": None if unmeasured else obs.sync_order_parameter(result, late[1],
                                                                     t_to=late[2]),
            "omega_1": obs.frequency(result, 0, p["Tstar"]),
            "omega_2": obs.frequency(result, 1, p["Tstar"]),
            "dphi_end": wrapped_phase_difference(float(phi[0]), float(phi[1])),
            **lag, "length_error_max": obs.length_error_max(result), **_work(result)}


def run_filament(p: dict[str, Any]) -> dict[str, Any]:
    """One single-filament run: omega over [T*, T] and work."""
    from .. import observables as obs

    result = _integrate(p, p["T"])
    return {"omega": obs.frequency(result, 0, p["Tstar"]),
            "length_error_max": obs.length_error_max(result), **_work(result)}


def model_version_of(p: dict[str, Any]) -> str:
    """The model version of a run of resolved parameters p (:data:`MODEL_VERSION_3D` for a
    run on the 3D problem)."""
    return MODEL_VERSION_3D if _scene(p, start=False).dim == 3 else MODEL_VERSION


def warm(p: dict[str, Any]) -> None:
    """Compile (or load from the on-disk cache) the kernels of a run with these settings."""
    _integrate(p, min(0.01, p["T"]))


def resolve_pair(params: dict[str, Any]) -> dict[str, Any]:
    return resolve_common(params)


def resolve_filament(params: dict[str, Any]) -> dict[str, Any]:
    return resolve_common(params)


def _pair_figures(rows, out_dir):
    from .figures import pair_sweep_figures

    return pair_sweep_figures(rows, out_dir)


PAIR_KIND = register_kind(RunKind(
    name="filament-pair",
    summary="the paper's pair of filaments (docs/model.md §6): Q and each omega",
    params=PAIR_PARAMS,
    run=run_pair,
    columns=(Column("Q", "order parameter over [T*, T] (-1 in phase, +1 anti-phase)", ".4f"),
             Column("omega_1", "filament 1 omega (cycles / T)", ".5g"),
             Column("omega_2", "filament 2 omega (cycles / T)", ".5g"),
             Column("lag_mean", "locked lag: circular mean of phi_2 - phi_1 (event phase) "
                    "over [T*, T], cycles in [-0.5, 0.5)", ".4f"),
             Column("lag_spread", "its circular standard deviation (cycles)", ".3g"),
             Column("lag_locked", "spread and drift below 0.02 cycle", ""),
             Column("dphi_end", "phi_2 - phi_1 at T, wrapped to [-0.5, 0.5)", ".4f"))
    + WORK_COLUMNS,
    model_version=MODEL_VERSION,
    model_version_of=model_version_of,
    resolve=resolve_pair,
    mc=MonteCarlo("dphi0", -0.5, 0.5),
    warm=warm,
    figures=_pair_figures,
))

FILAMENT_KIND = register_kind(RunKind(
    name="filament",
    summary="one filament: omega (the single-filament reference of the pair figures)",
    params=FILAMENT_PARAMS,
    run=run_filament,
    columns=(Column("omega", "omega (cycles / T)", ".5g"),) + WORK_COLUMNS,
    model_version=MODEL_VERSION,
    model_version_of=model_version_of,
    resolve=resolve_filament,
    warm=warm,
))
