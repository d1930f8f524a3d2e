"""One oscillator run: integrate, then Q and omega from the located switch events.

The run goes through :func:`stokesfil.integrators.integrate` (the filaments' registry,
driver and event location); the observables are :func:`stokesfil.observables.frequency`
and :func:`stokesfil.observables.sync_order_parameter`, unchanged.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from .. import observables as obs
from ..errors import ParameterError, check_range
from ..integrators import integrate, registry
from ..integrators.result import MAX_T
from .model import OscillatorScene, phases

#: defaults of an oscillator run (CLI, sweeps, reports); T and T* are this package's choice
#: (the paper leaves them unstated, see reports/oscillator/oscillator.md)
RUN_DEFAULTS: dict[str, Any] = {
    "T": 2000.0,
    "Tstar": 1500.0,  # 0.75 T, as the filaments' T* / T = 15 / 20
    # ros34pw2, not the filaments' default (bdf): the oscillator's reports and committed
    # stores were made with it (the method is part of a run's store key), and bdf has not
    # been measured on this two-unknown-per-oscillator problem
    "integrator": "ros34pw2",
    "rtol": 1e-6,
    "dt": 1e-3,  # fixed-step methods: speeds stay below ~ F (1 + k) / xi_floor
    "sample_dt": 0.01,
}


def run_settings(integrator: str, rtol: float | None = None, atol: float | None = None,
                 dt: float | None = None) -> dict[str, Any]:
    """{"rtol", "atol", "dt"} of a run with the oscillator defaults: rtol 1e-6 (atol = rtol)
    for adaptive methods, dt = 1e-3 for fixed-step ones, which have no tolerance."""
    info = registry.get(integrator).info
    if info.adaptive:
        rtol = RUN_DEFAULTS["rtol"] if rtol is None else rtol
        return {"rtol": rtol, "atol": rtol if atol is None else atol, "dt": dt}
    if rtol is not None or atol is not None:
        raise ParameterError(f"rtol / atol apply to adaptive methods; {info.name} has a fixed "
                             f"step (dt)")
    return {"rtol": None, "atol": None, "dt": RUN_DEFAULTS["dt"] if dt is None else dt}


def integrate_oscillators(scene: OscillatorScene, T: float = RUN_DEFAULTS["T"], *,
                          integrator: str = RUN_DEFAULTS["integrator"],
                          rtol: float | None = None, atol: float | None = None,
                          dt: float | None = None, sample_dt: float = RUN_DEFAULTS["sample_dt"],
                          progress: bool = False):
    """Integrate a scene to T with the oscillator defaults (:func:`run_settings`)."""
    return integrate(scene, integrator, T, sample_dt=sample_dt, progress=progress,
                     **run_settings(integrator, rtol, atol, dt))


def order_parameter(result, t_star: float, t_end: float | None = None) -> float | None:
    """Q over [T*, T] of a pair run; T defaults to the run's end (a shorter T reuses a run).
    None where :func:`order_parameter_note` says it is not measured (an oscillator that
    does not switch in the window), as for filaments (:func:`stokesfil.observables.measured_q`)."""
    return obs.measured_q(_until(result, t_end), t_star)


def order_parameter_note(result, t_star: float, t_end: float | None = None) -> str | None:
    """Why Q over [T*, T] is not measured (None when it is): observables.q_note."""
    return obs.q_note(_until(result, t_end), t_star)


def _until(result, t_end: float | None):
    """The run read up to t_end (its own end when None or later)."""
    if t_end is not None and t_end < result.t_end:
        return replace(result, t_end=float(t_end))
    return result


def phase_difference(result) -> np.ndarray:
    """phi_2 - phi_1 wrapped to [-0.25, 0.75) at every sample, shape (S,): in phase (0) and
    anti-phase (0.5) both lie away from the wrap."""
    ph = phases(result)
    return (ph[:, 1] - ph[:, 0] + 0.25) % 1.0 - 0.25


def summarize(result, t_star: float) -> dict[str, Any]:
    """summary.json of ``stokesfil oscillator run``: Q, omega per oscillator, steps, params."""
    sc = result.scene
    n = sc.n_oscillators
    omegas = [obs.frequency(result, i, t_star) for i in range(n)]
    return {
        # what is not measured is None with a note, as in a filament run's summary
        "Q": order_parameter(result, t_star) if n == 2 else None,
        "Q_note": order_parameter_note(result, t_star) if n == 2 else None,
        "omega": omegas,
        "omega_notes": [obs.omega_note(result, i, t_star) for i in range(n)],
        "omega_units": "left-side switches (alpha -> +1, cycles) per unit time over [T*, T]",
        "steps": int(result.stats["steps"]),
        "params": sc.params(),
        "T": result.t_end,
        "Tstar": t_star,
        "integrator": result.integrator,
        "rtol": result.settings.get("rtol"),
        "atol": result.settings.get("atol"),
        "dt": result.settings.get("dt"),
        "n_switches": int(result.event_t.size),
        "phase_difference_end": float(phase_difference(result)[-1]) if n == 2 else None,
        "stats": result.stats,
        "wall_seconds": result.wall_seconds,
    }


def run_summary(scene: OscillatorScene, T: float = RUN_DEFAULTS["T"],
                Tstar: float | None = None, **options: Any):
    """(result, summary) of one run (T* defaults to 0.75 T); options go to
    :func:`integrate_oscillators`."""
    T = check_range("T", T, 0.0, MAX_T, high_open=False)
    Tstar = check_range("Tstar", 0.75 * T if Tstar is None else Tstar, 0.0, T, low_open=False)
    wall0 = time.perf_counter()
    result = integrate_oscillators(scene, T, **options)
    summary = summarize(result, Tstar)
    summary["wall_seconds_total"] = time.perf_counter() - wall0
    return result, summary
