"""Run kind ``oscillator-pair`` of the sweep engine (:mod:`stokesfil.sweep`).

One point is one pair of oscillators (:class:`~stokesfil.oscillator.model.OscillatorScene`)
run to T; its results are Q over [T*, T] and over two more windows read from the same run
(``Q_half_T``: [T*/2, T/2], a run half as long; ``Q_wide``: [2 T* - T, T], a window twice
as long), each omega, the phase difference at T, the largest |s| reached and the work.
The parameters are checked when the grid is built (``resolve``): a grid with d <= 2 X_s + 1
is refused before anything runs, unless ``--allow-close``.

``stokesfil oscillator sweep`` and ``stokesfil sweep --kind oscillator-pair`` run it on the
engine's store, executors and progress bar; ``stokesfil sweep plot`` draws the paper's
figure 10 from its rows (:func:`map_figures`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..integrators.result import MAX_T
from ..sweep.kinds import Column, MonteCarlo, Param, RunKind, canonical_float, register_kind
from .model import PAIR_MAP_PARAMETERS, XI_FLOOR
from .run import RUN_DEFAULTS

#: bumped when the same parameters would give different results (2: a Q whose window holds
#: no switch of one oscillator is None, not measured, instead of +-1)
MODEL_VERSION = "2"
KIND_NAME = "oscillator-pair"


def _integrators() -> tuple[str, ...]:
    from ..integrators.registry import names

    return tuple(names())


MODEL_PARAMS = (
    Param("F", float, 0.5, "drive magnitude F", low=0.0, low_open=False),
    Param("d", float, 4.0, "centre of oscillator 2 (> 2 Xs + 1 unless --allow-close)",
          low=0.0),
    Param("dphi0", float, 0.49, "initial phase difference phi_2(0) - phi_1(0)", low=-1.0,
          high=1.0, low_open=False, high_open=False),
    Param("b", float, PAIR_MAP_PARAMETERS["b"], "drag-shape coefficient b", low=0.0,
          low_open=False),
    Param("k", float, PAIR_MAP_PARAMETERS["k"], "shape feedback k", low=0.0, high=1.0,
          low_open=False),
    Param("tau", float, PAIR_MAP_PARAMETERS["tau"], "shape relaxation time tau", low=0.0),
    Param("Xs", float, PAIR_MAP_PARAMETERS["x_switch"], "switch half-stroke X_s", low=0.0),
    Param("xi0", float, PAIR_MAP_PARAMETERS["xi0"], "drag at s = 0", low=0.0),
    Param("xi_floor", float, XI_FLOOR, "drag floor (<= xi0)", low=0.0),
    Param("allow_close", bool, False, "allow d <= 2 Xs + 1 (runs stop at r - 1 < 0.01)",
          sweepable=False),
    Param("no_coupling", bool, False, "uncoupled pair", sweepable=False),
)
RUN_PARAMS = (
    Param("T", float, RUN_DEFAULTS["T"], "end time", low=0.0, high=MAX_T, high_open=False),
    Param("Tstar", float, None, "start of the Q window (default 0.75 T)", low=0.0,
          low_open=False),
    Param("integrator", str, RUN_DEFAULTS["integrator"], "integrator (stokesfil integrators)"),
    Param("dt", float, None, f"step of fixed-step methods (default {RUN_DEFAULTS['dt']:g})",
          low=0.0, high=1.0),
    Param("rtol", float, None, f"relative tolerance (default {RUN_DEFAULTS['rtol']:g})",
          low=0.0, high=1.0),
    Param("atol", float, None, "absolute tolerance (default rtol)", low=0.0, high=1.0),
)


def scene_of(p: dict[str, Any]):
    """The scene of a resolved point."""
    from .model import OscillatorScene

    return OscillatorScene(F=p["F"], b=p["b"], k=p["k"], tau=p["tau"], x_switch=p["Xs"],
                           xi0=p["xi0"], xi_floor=p["xi_floor"], d=p["d"], dphi0=p["dphi0"],
                           coupled=p["coupled"], allow_close=p["allow_close"])


def resolve(params: dict[str, Any]) -> dict[str, Any]:
    """Canonical parameters: T*, the integrator's dt or tolerances; the scene is checked
    (one-line ParameterError, e.g. the d <= 2 Xs + 1 refusal) before anything runs."""
    from ..errors import ParameterError
    from .run import run_settings

    p = dict(params)
    p["coupled"] = not p.pop("no_coupling")
    if p.get("Tstar") is None:
        p["Tstar"] = canonical_float(0.75 * p["T"])
    if not p["Tstar"] < p["T"]:
        raise ParameterError(f"--Tstar must be below --T, got Tstar={p['Tstar']:g}, "
                             f"T={p['T']:g}")
    p.update(run_settings(p["integrator"], p.get("rtol"), p.get("atol"), p.get("dt")))
    scene_of(p).validate()
    return p


def _q_windows(result, t_end: float, t_star: float) -> dict[str, float | None]:
    """Q in the three windows; None in a window where it is not measured (an oscillator
    that does not switch there: run.order_parameter)."""
    from .run import order_parameter

    return {"Q": order_parameter(result, t_star),
            "Q_half_T": order_parameter(result, 0.5 * t_star, 0.5 * t_end),
            "Q_wide": order_parameter(result, max(2.0 * t_star - t_end, 0.0))}


def run_point(p: dict[str, Any]) -> dict[str, Any]:
    """One pair run (module docstring)."""
    from .. import observables as obs
    from .run import integrate_oscillators, phase_difference

    result = integrate_oscillators(scene_of(p), p["T"], integrator=p["integrator"],
                                   rtol=p["rtol"], atol=p["atol"], dt=p["dt"],
                                   sample_dt=p["T"] / 400)
    # s is monotone between switches and every switch state is recorded, so the largest
    # |s| of the samples is the largest of the run
    return {**_q_windows(result, p["T"], p["Tstar"]),
            "omega_1": obs.frequency(result, 0, p["Tstar"]),
            "omega_2": obs.frequency(result, 1, p["Tstar"]),
            "dphi_end": float(phase_difference(result)[-1]),
            "max_abs_s": float(np.max(np.abs(result.y[:, 1::2]))),
            "steps": result.stats["steps"], "rejected_steps": result.stats["rejected_steps"],
            "n_switches": int(result.event_t.size),
            "integrate_seconds": result.wall_seconds}


def warm(p: dict[str, Any]) -> None:
    """Compile (or load from the disk cache) the kernels of a run with these settings."""
    from .run import integrate_oscillators

    integrate_oscillators(scene_of(p), 1.0, integrator=p["integrator"], rtol=p["rtol"],
                          atol=p["atol"], dt=p["dt"])


def map_figures(rows: list[dict[str, Any]], out_dir) -> list[Path]:
    """Figure 10 (Q maps and regions over (F, d)) for each set of the other parameters whose
    rows cover a grid of at least 2 x 2; rows of other kinds are ignored."""
    from .figures import figure10
    from .maps import cells_from_rows, region_codes

    out = Path(out_dir)
    mine = [r for r in rows if r["kind"] == KIND_NAME and r["status"] == "ok"]
    groups: dict[str, list] = {}
    for r in mine:
        fixed = {k: v for k, v in r["params"].items() if k not in ("F", "d", "dphi0")}
        groups.setdefault(_label(fixed), []).append(r)
    written = []
    for label, group in sorted(groups.items()):
        F = sorted({r["params"]["F"] for r in group})
        d = sorted({r["params"]["d"] for r in group})
        if len(F) < 2 or len(d) < 2:
            continue
        for column in ("Q", "Q_half_T", "Q_wide"):
            cells = cells_from_rows(group, column)
            fixed = {k: v for k, v in group[0]["params"].items() if k not in ("F", "d",
                                                                               "dphi0")}
            te, ts = _window(fixed, column)
            title = (f"Oscillator pair: tau={fixed['tau']:g}, b={fixed['b']:g}, "
                     f"k={fixed['k']:g}, X_s={fixed['Xs']:g}, xi0={fixed['xi0']:g}, "
                     f"xi_floor={fixed['xi_floor']:g}; Q over [{ts:g}, {te:g}]; "
                     f"{fixed['integrator']}"
                     + (f" rtol {fixed['rtol']:g}" if fixed.get("rtol") else ""))
            path = out / f"oscillator_map_{label}_{column}.png"
            figure10(F, d, *region_codes(cells, F, d), title, path)
            written.append(path)
    return written


def _window(fixed: dict[str, Any], column: str) -> tuple[float, float]:
    """(T, T*) of a Q column."""
    te, ts = fixed["T"], fixed["Tstar"]
    if column == "Q_half_T":
        return 0.5 * te, 0.5 * ts
    if column == "Q_wide":
        return te, max(2.0 * ts - te, 0.0)
    return te, ts


def _label(fixed: dict[str, Any]) -> str:
    keys = ("b", "k", "xi_floor", "T", "Tstar", "rtol")
    parts = [f"{k}{fixed[k]:g}" for k in keys if isinstance(fixed.get(k), float | int)]
    return "_".join(parts).replace(".", "p") or "default"


COLUMNS = (
    Column("Q", "order parameter over [T*, T] (-1 in phase, +1 anti-phase)", ".4f"),
    Column("Q_half_T", "Q over [T*/2, T/2] (a run half as long)", ".4f"),
    Column("Q_wide", "Q over [2 T* - T, T] (a window twice as long)", ".4f"),
    Column("omega_1", "oscillator 1 omega (left switches per unit time)", ".5g"),
    Column("omega_2", "oscillator 2 omega", ".5g"),
    Column("dphi_end", "phi_2 - phi_1 at T, wrapped to [-0.25, 0.75)", ".4f"),
    Column("max_abs_s", "largest |s| of either oscillator", ".4f"),
    Column("steps", "accepted steps", "d"),
    Column("integrate_seconds", "wall time in the integration loop (s)", ".3g"),
)

OSCILLATOR_PAIR_KIND = register_kind(RunKind(
    name=KIND_NAME,
    summary="the low-order oscillator pair (docs/model.md §7): Q in three windows, "
            "each omega",
    params=MODEL_PARAMS + RUN_PARAMS,
    run=run_point,
    columns=COLUMNS,
    model_version=MODEL_VERSION,
    resolve=resolve,
    mc=MonteCarlo("dphi0", -0.5, 0.5),
    warm=warm,
    figures=map_figures,
))

