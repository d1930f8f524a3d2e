"""Run kind ``scene``: any scene (a scene file's filaments and options) with its resolution
and integrator settings as sweepable parameters, reporting the observables a convergence
study compares.

The scene travels as canonical JSON (``scene_json``: the fields of
:class:`~stokesfil.model.scene.Scene` and its filaments), so a run's key covers every
parameter of the scene; ``N``, ``K`` and ``eps`` override the scene's own values (None keeps
them). Observables (docs/model.md §6), all scalars:

- ``omega_k`` : filament k's omega over [T*, T] (cycles / T), k = 1, 2, ...
- ``Sp_1`` : filament 1's Sperm number with omega in radians per T
- ``Q`` : the order parameter of filaments 1 and 2 over [T*, T] (pairs and larger scenes)
- ``tip_x_phase0``, ``tip_z_phase0`` : filament 1's tip relative to its base at its last
  left switch (phase 0), a measure of the beat shape (l)
- ``max_strain`` : the largest segment strain over the samples

An observable not measured in a run is None in its results and ``notes`` says why
(:func:`not_measured_notes`), as a run's summary does.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from ...errors import ParameterError
from ...model.scene import scene_from_json, scene_to_json
from ...sweep.kinds import Column, Param, RunKind, register_kind
from ...sweep.pair import RUN_PARAMS, WORK_COLUMNS, resolve_run

#: sampling interval of a study run (the observables come from the exact switch events; the
#: samples give the strain and the shape at the events, which are always sampled)
SAMPLE_DT = 0.01
MODEL_VERSION = "1"

OBSERVABLES = (
    Column("omega_1", "filament 1 omega over [T*, T] (cycles / T)", ".8g"),
    Column("omega_2", "filament 2 omega over [T*, T] (cycles / T)", ".8g"),
    Column("Sp_1", "filament 1 Sperm number (omega in radians / T)", ".8g"),
    Column("Q", "order parameter of filaments 1 and 2 over [T*, T]", ".6f"),
    Column("tip_x_phase0", "filament 1 tip x - base x at its last left switch (l)", ".8g"),
    Column("tip_z_phase0", "filament 1 tip height at its last left switch (l)", ".8g"),
    Column("max_strain", "largest segment strain over the samples", ".4g"),
)


SCENE_KIND_PARAMS = (
    Param("scene_json", str, None, "the scene as canonical JSON (scene_to_json)",
          sweepable=False),
    Param("N", int, None, "segments per filament (default: the scene's)", low=2, high=2000,
          low_open=False, high_open=False),
    Param("K", float, None, "tensile stiffness (default: the scene's)", low=0.0),
    Param("eps", float, None, "regularization (default: the scene's)", low=0.0),
    Param("fixed_step", bool, False, "run an adaptive method at the constant step dt (to "
          "refine it in dt)", sweepable=False),
) + RUN_PARAMS


def resolve_scene(params: dict[str, Any]) -> dict[str, Any]:
    """Apply the overrides to the scene, validate it, and resolve the run settings."""
    if params.get("scene_json") is None:
        raise ParameterError("the scene kind needs a scene (scene_json)")
    scene = scene_from_json(params["scene_json"])
    changes = {name: params[key] for key, name in
               (("N", "n_segments"), ("K", "stiffness"), ("eps", "eps"))
               if params.get(key) is not None}
    scene = replace(scene, **changes).validate()
    p = {k: v for k, v in params.items() if k not in ("N", "K", "eps")}
    p["scene_json"] = scene_to_json(scene)
    resolve_run(p, scene.n_filaments)  # T*, integrator, dt and tolerances as every kind
    from ...integrators.registry import get

    if not get(p["integrator"]).info.adaptive:
        p["fixed_step"] = False  # a fixed-step method is one: one key for both spellings
    if p["fixed_step"]:
        p["rtol"] = p["atol"] = None  # no step-size control: tolerances do nothing
    return p


def _tip_at_last_left_switch(result) -> tuple[float, float]:
    from ... import observables as obs

    times = obs.left_switch_times(result, 0)
    if times.size == 0:
        return math.nan, math.nan
    nodes = obs.node_positions(result, 0)
    i = int(abs(result.t - times[-1]).argmin())
    return (float(nodes[i, -1, 0] - nodes[i, 0, 0]), float(nodes[i, -1, 1] - nodes[i, 0, 1]))


def run_scene(p: dict[str, Any]) -> dict[str, Any]:
    """One run of the scene: the observables of the module docstring and the work."""
    from ... import observables as obs
    from ...integrators import integrate

    scene = scene_from_json(p["scene_json"])
    result = integrate(scene, p["integrator"], p["T"], dt=p["dt"], rtol=p["rtol"],
                       atol=p["atol"], events=p["events"], sample_dt=SAMPLE_DT,
                       max_strain=p["max_strain"],
                       adaptive=False if p["fixed_step"] else None)
    omegas = [obs.frequency(result, k, p["Tstar"]) for k in range(scene.n_filaments)]
    tip_x, tip_z = _tip_at_last_left_switch(result)
    out: dict[str, Any] = {f"omega_{k + 1}": w for k, w in enumerate(omegas)}
    out.update(
        Sp_1=obs.sperm_number(omegas[0], scene.drag_radius)["radians"],
        Q=obs.measured_q(result, p["Tstar"]) if scene.n_filaments > 1 else None,
        tip_x_phase0=tip_x, tip_z_phase0=tip_z, max_strain=obs.length_error_max(result),
        steps=result.stats["steps"], rejected_steps=result.stats.get("rejected_steps"),
        rhs_evals=result.stats["rhs_evals"], integrate_seconds=result.wall_seconds)
    out["notes"] = not_measured_notes(result, scene, p["Tstar"], out)
    return out


def not_measured_notes(result, scene, t_star: float, values: dict[str, Any]
                       ) -> dict[str, str]:
    """{observable: why it is not measured} for every observable of :data:`OBSERVABLES`
    whose value is None or NaN in ``values`` (the study lists them, never drops them)."""
    from ... import observables as obs
    from ...measured import is_measured

    notes: dict[str, str] = {}
    for column in OBSERVABLES:
        if is_measured(values.get(column.name)):
            continue
        name = column.name
        if name.startswith("omega_"):
            k = int(name.split("_")[1]) - 1
            notes[name] = (obs.omega_note(result, k, t_star) if k < scene.n_filaments else
                           f"the scene has {scene.n_filaments} filament(s)")
        elif name == "Sp_1":
            notes[name] = "Sp needs omega_1, which is not measured"
        elif name == "Q":
            notes[name] = (obs.q_note(result, t_star) if scene.n_filaments > 1 else
                           "Q needs two filaments; the scene has one")
        elif name.startswith("tip_"):
            notes[name] = "filament 1 has no left switch in the run"
        else:
            notes[name] = "not finite in the run"
    return notes


def warm(p: dict[str, Any]) -> None:
    """Compile (or load) the kernels of a run with these settings: a very short run."""
    from ...integrators import integrate

    integrate(scene_from_json(p["scene_json"]), p["integrator"], min(1e-3, p["T"]),
              dt=p["dt"], rtol=p["rtol"], atol=p["atol"], events=p["events"],
              sample_dt=SAMPLE_DT, max_strain=p["max_strain"],
              adaptive=False if p["fixed_step"] else None)


SCENE_KIND = register_kind(RunKind(
    name="scene",
    summary="any scene (stokesfil study converge): omega, Sp, Q, shape at phase 0, strain",
    params=SCENE_KIND_PARAMS,
    run=run_scene,
    columns=OBSERVABLES + WORK_COLUMNS,
    model_version=MODEL_VERSION,
    resolve=resolve_scene,
    warm=warm,
))
