"""Where each reading of the paper moves the results: ``stokesfil fidelity [--quick]``.

For every preset of :mod:`stokesfil.model.presets` (a row of reports/fidelity.md):

* single filament over M_b in MB_GRID (at rtol SINGLE_RTOL; runs of
  :func:`..verification.paper_checks.run_length`,
  >= 4 beats after the transient): Sp(0.5), Sp(3) (omega in radians per T, the reading that
  matches the paper's range), their ratio, and the waviness onset: the M_b at which the
  curvature changes sign in at least half of the late beat (linear interpolation on the grid;
  the paper: "for M_b > 1.7 the curvature changes sign at least once");
* the largest stable forward-Euler dt: the spectral estimate (|1 + dt lambda| <= 1 for every
  decaying eigenvalue of the frozen-mobility RHS Jacobian), minimum over the straight start
  and EULER_STATES states of the late M_b = 1 beat;
* the pairs (M_b, d, dphi0) of PAIRS at T = 20 (Q over [15, 20], the paper's T* = 15) and
  both omegas.

``--hydrodynamics rft sbt`` adds one row per model: the literal reading's mechanics with
that hydrodynamic operator (docs/model.md §9) at N = MODEL_N, where the convergence study
puts omega within GCI < 1 %; its pairs run with the package's default method for a pair
(bdf), since ros34pw2's dense LU of the 4N x 4N matrix at every step makes a pair at
N = 80 several times dearer, and Q and omega at the default's accuracy settle the question
the row asks (does the model bring back the in-phase pair).

Runs use the preset's integrator when it names one (``euler-paper-step``: forward Euler,
dt = 2e-5, step-end switching), otherwise :data:`ADAPTIVE_METHOD` (ros34pw2, not the
package's default method: see there) at SINGLE_RTOL for one filament and PAIR_RTOL for the
pairs. The last row is the paper's. Outputs: OUT/fidelity.json and OUT/fidelity.md.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ... import observables as obs
from ...errors import IntegrationError
from ...integrators import integrate
from ...integrators.result import default_method
from ...integrators.spectral import spectral_dt_limit
from ...model import presets
from ...model.scene import Scene, pair_scene, single_scene
from ...model.starts import prepare
from ..verification import load_definitions
from ..verification.paper_checks import _crossing, beat_statistics, run_length
from . import n_cause

MB_GRID = {"full": [0.5, 1.0, 1.5, 1.75, 2.0, 2.5, 3.0], "quick": [0.5, 1.5, 2.0, 3.0]}
#: (M_b, d, dphi0) of the pair runs
PAIRS = ((1.0, 0.7, 0.49), (3.0, 0.7, 0.49), (3.0, 0.7, 0.01), (2.0, 1.1, 0.01))
#: N of the rows of the other hydrodynamic models: omega's GCI(fine) of N = 20, 40, 80 is
#: 0.5 % at M_b = 3 and below 0.1 % at M_b = 1 for sbt (reports/converge_N_sbt*), while
#: N = 40 leaves 1.9 % at M_b = 3
MODEL_N = 80
PAIR_T, PAIR_TSTAR = 20.0, 15.0
EULER_STATES = 12
#: tolerance of the single-filament runs: the waviness count (curvature sign changes above
#: 1e-6 rad) picks up the error of the default rtol (see waviness_tolerance_check)
SINGLE_RTOL = 1e-8
#: the method of every run of a preset that names none. Not the package default (bdf): the
#: waviness count needs a converged beat, and at rtol 1e-8 ros34pw2 agrees with ros2 at 1e-9
#: and with itself at 1e-10 to 0.003 in the wavy fraction of the beat (literal, M_b = 1.5,
#: 1.75, 2), where bdf at 1e-8 is 0.04-0.06 high (its Newton iteration stops at 1 % of the
#: error test) and agrees only at 1e-10; the onset moved from 1.88 to 1.82 when the table
#: followed the default. Pinning it also keeps the table where it is when the default moves.
ADAPTIVE_METHOD = "ros34pw2"
#: tolerance of the pair runs (the setting of the committed sweep stores)
PAIR_RTOL = 3e-6
SAMPLES_PER_RUN = 2000
#: the paper's numbers (docs/model.md section 6; pair outcomes: the paper's figure 5b and
#: its statement that anti-phase is unstable at large M_b; omegas are not tabulated there)
def paper_row() -> dict[str, Any]:
    """The paper's row of the table; Sp and the waviness onset come from
    verification/paper.toml, the one place the paper's numbers are stated."""
    paper = load_definitions()["frequency_vs_paper"]["paper"]
    sp = paper["sperm_number_range"]["values"]["Sp"]
    return {"Sp(0.5)": sp[0], "Sp(3)": sp[1], "Sp ratio": sp[1] / sp[0],
            "waviness onset": paper["wavy_onset"]["values"]["Mb"],
            "euler dt limit": ">= 2e-5 (used)",
            "pairs": {"1,0.7,0.49": "not stated", "3,0.7,0.49": "in-phase (Q ~ -1) within "
                      "~2 T", "3,0.7,0.01": "in-phase (anti-phase unstable at large M_b)",
                      "2,1.1,0.01": "not tabulated (figure 6c-d)"}}


def _integrator_options(reading: presets.Preset) -> dict[str, Any]:
    run = reading.run
    return {"method": run.get("integrator", ADAPTIVE_METHOD), "dt": run.get("dt"),
            "events": run.get("events", "located")}


def _run(scene: Scene, reading: presets.Preset, t_end: float, rtol: float = PAIR_RTOL):
    """One run of the table: the preset's integrator, else ADAPTIVE_METHOD at rtol."""
    opts = _integrator_options(reading)
    adaptive = opts["method"] == ADAPTIVE_METHOD
    return integrate(scene, opts["method"], t_end, dt=opts["dt"], events=opts["events"],
                     sample_dt=t_end / SAMPLES_PER_RUN, rtol=rtol if adaptive else None)


def waviness_tolerance_check(base_moment: float = 1.5) -> dict[str, Any]:
    """Fraction of the late beat with a curvature sign change, literal, with the package's
    default method at its default tolerance and with ADAPTIVE_METHOD at SINGLE_RTOL: the
    sign-change count (threshold 1e-6 rad per joint) sees the integration error of a loose
    tolerance."""
    scene = preset_scene("literal", base_moment)
    t_end, t_from = run_length(base_moment)
    method, rtol = default_method(1)
    sample_dt = t_end / SAMPLES_PER_RUN
    out = {"M_b": base_moment}
    for label, result in (
        (f"default ({method} rtol {rtol:g})", integrate(scene, None, t_end,
                                                         sample_dt=sample_dt)),
        (f"{ADAPTIVE_METHOD} rtol {SINGLE_RTOL:g}", integrate(
            scene, ADAPTIVE_METHOD, t_end, rtol=SINGLE_RTOL, sample_dt=sample_dt)),
    ):
        out[label] = beat_statistics(result, t_from)["fraction of beat with >= 1 sign change"]
    return out


#: (method, rtol) of the waviness-method comparison: the table's setting, two tighter
#: references, and bdf (the package default) at the table's and a tighter rtol
WAVINESS_METHODS = (("ros34pw2", 1e-8), ("ros34pw2", 1e-10), ("ros2", 1e-9), ("bdf", 1e-8),
                    ("bdf", 1e-10))


def waviness_method_check(base_moments: tuple[float, ...] = (1.5, 1.75, 2.0)
                          ) -> dict[str, Any]:
    """Wavy fraction of the late beat (literal) per method and rtol of WAVINESS_METHODS at
    M_b near the onset: why the table uses ADAPTIVE_METHOD and not the package default."""
    out: dict[str, Any] = {"M_b": list(base_moments), "rows": []}
    for method, rtol in WAVINESS_METHODS:
        fractions = []
        for mb in base_moments:
            scene = preset_scene("literal", mb)
            t_end, t_from = run_length(mb)
            result = integrate(scene, method, t_end, rtol=rtol,
                               sample_dt=t_end / SAMPLES_PER_RUN)
            fractions.append(beat_statistics(result, t_from)[
                "fraction of beat with >= 1 sign change"])
        out["rows"].append({"method": method, "rtol": rtol, "fractions": fractions})
    return out


def preset_scene(name: str, base_moment: float, pair: tuple[float, float] | None = None,
                 n_segments: int = presets.PAPER_N, hydrodynamics: str = "stokeslets") -> Scene:
    """The paper's single filament (pair=None) or pair (d, dphi0) under a preset, with the
    given hydrodynamic model (docs/model.md §9)."""
    reading = presets.get(name)
    opts = reading.scene_overrides(n_segments)
    opts["n_segments"] = n_segments
    if hydrodynamics != "stokeslets":
        opts["hydrodynamics"] = hydrodynamics
    if pair is None:
        return single_scene(base_moment, **opts).validate()
    d, dphi0 = pair
    return prepare(pair_scene(d, dphi0, base_moment, **opts)).validate()


def euler_dt_limit(scene: Scene, states: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """Spectral forward-Euler step limit, minimum over the given (y, alpha) states, from the
    registered RHS Jacobian of the scene's system (so it holds for every system kind)."""
    system = scene.system()
    return float(min(spectral_dt_limit(system, alpha, y, method="euler")
                     for y, alpha in states))


def single_rows(name: str, grid: list[float], model: tuple[str, int] = ("stokeslets", 0)
                ) -> tuple[list[dict[str, Any]], float]:
    """Beat statistics over the M_b grid and the Euler step limit of a preset; model:
    (hydrodynamics, N) of a model row (N 0: the paper's)."""
    reading = presets.get(name)
    rows, limit = [], math.nan
    for mb in grid:
        scene = model_scene(name, mb, model)
        t_end, t_from = run_length(mb)
        try:
            result = _run(scene, reading, t_end, SINGLE_RTOL)
        except IntegrationError as exc:
            rows.append({"M_b": mb, "error": str(exc)})
            continue
        rows.append({"M_b": mb, **beat_statistics(result, t_from)})
        if mb == 1.0 or (math.isnan(limit) and mb == grid[-1]):
            late = np.flatnonzero(result.t >= t_from)
            pick = late[np.linspace(0, late.size - 1, EULER_STATES).astype(int)]
            states = [scene.initial_state()] + [(result.y[i], result.alpha[i]) for i in pick]
            limit = euler_dt_limit(scene, states)
    return rows, limit


def model_scene(name: str, base_moment: float, model: tuple[str, int],
                pair: tuple[float, float] | None = None) -> Scene:
    """preset_scene under model = (hydrodynamics, N); N 0: the paper's N."""
    hydrodynamics, n = model
    return preset_scene(name, base_moment, pair, n or presets.PAPER_N, hydrodynamics)


def pair_row(name: str, mb: float, d: float, dphi0: float,
             model: tuple[str, int] = ("stokeslets", 0)) -> dict[str, Any]:
    reading = presets.get(name)
    scene = model_scene(name, mb, model, (d, dphi0))
    t0 = time.perf_counter()
    try:
        if model[0] == "stokeslets":
            result = _run(scene, reading, PAIR_T, PAIR_RTOL)
        else:  # the default method for a pair (module docstring)
            result = integrate(scene, None, PAIR_T, sample_dt=PAIR_T / SAMPLES_PER_RUN)
    except IntegrationError as exc:
        return {"M_b": mb, "d": d, "dphi0": dphi0, "error": str(exc)}
    q_time = _q_settling_time(result)
    return {"M_b": mb, "d": d, "dphi0": dphi0,
            "Q": obs.measured_q(result, PAIR_TSTAR),  # None (not measured) without switches
            "omega1": obs.frequency(result, 0, PAIR_TSTAR),
            "omega2": obs.frequency(result, 1, PAIR_TSTAR),
            "in-phase from t": q_time, "wall_seconds": time.perf_counter() - t0}


def _q_settling_time(result) -> float | None:
    """Earliest t after which -alpha_1 alpha_2 averaged over every later 1 T window stays
    <= -0.5 (in phase); None if never."""
    t1, a1 = obs.alpha_history(result, 0)
    t2, a2 = obs.alpha_history(result, 1)
    grid = np.linspace(0.0, result.t_end, 20001)
    v = -(a1[np.searchsorted(t1, grid, side="right") - 1]
          * a2[np.searchsorted(t2, grid, side="right") - 1])
    width = int(round(1.0 / (grid[1] - grid[0])))
    if width >= grid.size:
        return None
    csum = np.concatenate([[0.0], np.cumsum(v)])
    window = (csum[width:] - csum[:-width]) / width  # mean over [grid[i], grid[i] + 1)
    bad = np.flatnonzero(window > -0.5)
    if bad.size == 0:
        return 0.0
    if bad[-1] == window.size - 1:
        return None
    return float(grid[bad[-1] + 1])


def _single_key(name: str, model: tuple[str, int]) -> str:
    """Presets with the same key have the same single-filament runs (``limit-cycle-start``
    changes only the start of filament 2)."""
    reading = presets.get(name)
    opts = {k: v for k, v in reading.scene_overrides(presets.PAPER_N).items() if k != "preset"}
    return repr((sorted(opts.items()), sorted(reading.run.items()), model))


def row_name(row: dict[str, Any]) -> str:
    """The label of a table row: the preset, and the model of a model row."""
    model = row.get("hydrodynamics", "stokeslets")
    return row["preset"] if model == "stokeslets" else f"{row['preset']} + {model}"


def preset_row(name: str, grid: list[float], log=print, cache: dict | None = None,
               model: tuple[str, int] = ("stokeslets", 0)) -> dict[str, Any]:
    """The table row of a preset (model: (hydrodynamics, N) of a model row)."""
    t0 = time.perf_counter()
    cache = {} if cache is None else cache
    key = _single_key(name, model)
    if key not in cache:
        cache[key] = single_rows(name, grid, model)
    singles, limit = cache[key]
    by_mb = {r["M_b"]: r for r in singles}
    sp_low = by_mb.get(0.5, {}).get("Sp (radians)", math.nan)
    sp_high = by_mb.get(3.0, {}).get("Sp (radians)", math.nan)
    ok = [r for r in singles if "error" not in r]
    onset = _crossing([r["M_b"] for r in ok],
                      [r["fraction of beat with >= 1 sign change"] for r in ok], 0.5)
    label = row_name({"preset": name, "hydrodynamics": model[0]})
    log(f"  {label}: singles done ({time.perf_counter() - t0:.0f} s)")
    pairs = [pair_row(name, *p, model=model) for p in PAIRS]
    log(f"  {label}: pairs done ({time.perf_counter() - t0:.0f} s)")
    extra = {} if model[0] == "stokeslets" else {"hydrodynamics": model[0], "N": model[1]}
    return {"preset": name, **extra, "Sp(0.5)": sp_low, "Sp(3)": sp_high,
            "Sp ratio": sp_high / sp_low,
            "waviness onset": onset, "euler dt limit": limit, "singles": singles,
            "pairs": pairs, "integrator": _integrator_options(presets.get(name)),
            "wall_seconds": time.perf_counter() - t0}


def run_study(names: list[str], quick: bool, log=print, n_study: bool = True,
              jobs: int = 1, models: tuple[str, ...] = ()) -> dict[str, Any]:
    """Rows of the presets ``names``, then one row of the literal reading per hydrodynamic
    model in ``models`` (at N = MODEL_N)."""
    grid = MB_GRID["quick" if quick else "full"]
    tasks = _row_tasks(names, models)
    if jobs > 1:
        return _run_parallel(tasks, quick, grid, jobs, n_study)
    rows: list[dict[str, Any]] = []
    cache: dict[str, Any] = {}
    for name, model in tasks:
        log(f"preset {row_name({'preset': name, 'hydrodynamics': model[0]})}")
        rows.append(preset_row(name, grid, log, cache, model))
    report = {"grid": grid, "pairs": PAIRS, "pair_T": PAIR_T, "pair_Tstar": PAIR_TSTAR,
              "rows": rows, "paper": paper_row(), "quick": quick}
    if n_study:
        report.update(n_convergence(quick, log))
        report["waviness_tolerance"] = waviness_tolerance_check()
        if not quick:
            report["waviness_methods"] = waviness_method_check()
    return report


def _row_tasks(names: list[str], models: tuple[str, ...]) -> list[tuple[str, tuple[str, int]]]:
    return ([(n, ("stokeslets", 0)) for n in names]
            + [("literal", (m, MODEL_N)) for m in models if m != "stokeslets"])


def _row_task(name: str, grid: list[float], model: tuple[str, int]) -> dict[str, Any]:
    return preset_row(name, grid, log=lambda s: None, model=model)


def _n_task(quick: bool) -> dict[str, Any]:
    out = {**n_convergence(quick, log=lambda s: None),
           "waviness_tolerance": waviness_tolerance_check()}
    if not quick:
        out["waviness_methods"] = waviness_method_check()
    return out


def _run_parallel(tasks, quick, grid, jobs, n_study) -> dict[str, Any]:
    """The same report with presets (and the N study) in separate processes: rows are
    independent runs, so only the wall time changes."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        n_future = pool.submit(_n_task, quick) if n_study else None
        futures = [pool.submit(_row_task, n, grid, model) for n, model in tasks]
        rows = [f.result() for f in futures]
        extra = n_future.result() if n_future is not None else {}
    return {"grid": grid, "pairs": PAIRS, "pair_T": PAIR_T, "pair_Tstar": PAIR_TSTAR,
            "rows": rows, "paper": paper_row(), "quick": quick, **extra}


def n_convergence(quick: bool, log=print) -> dict[str, Any]:
    """The N-cause measurement (:mod:`.n_cause`) and omega(N) of literal, chord-switch and
    convergent at fixed eps; the literal series is the n-cause table's wall rows (the same
    runs)."""
    ns = n_cause.N_VALUES[:3] if quick else n_cause.N_VALUES
    t0 = time.perf_counter()
    cause = n_cause.n_cause_table(ns)
    log(f"  N-cause table done ({time.perf_counter() - t0:.0f} s)")
    literal = n_cause.series_from_rows(
        "literal, eps = 0.05", [r for r in cause if r["wall"]])
    chord_ns = n_cause.CONVERGENCE_N["chord-switch"][:3 if quick else 4]
    reading = presets.get("chord-switch")
    chord = n_cause.omega_series(
        f"chord-switch, eps = {reading.scene['eps']:g}, switch chord s* = "
        f"{reading.scene['switch_arclength']:g}", chord_ns, **reading.scene)
    conv_ns = n_cause.CONVERGENCE_N["convergent"][:3 if quick else 4]
    convergent = n_cause.omega_series(
        "convergent (constraint tension, damped near-wall mobility, chord switch)", conv_ns,
        **presets.get("convergent").scene)
    log(f"  convergence series done ({time.perf_counter() - t0:.0f} s)")
    return {"n_cause": cause, "convergence": [literal, chord, convergent],
            "resistance": n_cause.resistance_table()}
