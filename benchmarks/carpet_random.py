"""Carpets from random starts (issue 36, item 7b): does a metachronal wave form, and with
which wave vector?

For each seed, the carpet's filaments start at phases drawn uniformly in [0, 1) (numpy's
``default_rng(seed)``), one filament after the other, a phase redrawn while that filament
would touch one already placed (at d = 0.7, neighbours half a beat apart cross: a start the
solver refuses); everything else is ``stokesfil run --carpet NXxNY``'s scene. Each
start is written as a scene file (``OUT/<carpet>_seed<k>.toml``, kept: it reproduces the
run with ``stokesfil run --scene``) and run by the CLI into ``OUT/<carpet>_seed<k>/``
(summary.json, carpet.png, beat.png). A run whose summary.json is already there is not run
again (kill and rerun to resume). Then ``OUT/README.md`` tabulates what each summary
measured::

    nice -n 19 python benchmarks/carpet_random.py --carpet 4x4 --seeds 1 2 3 4 --T 8 \\
        --out reports/carpets/random
    nice -n 19 python benchmarks/carpet_random.py --carpet 8x8 --seeds 1 2 --T 3 \\
        --out reports/carpets/random
    nice -n 19 python benchmarks/carpet_random.py --carpet 8x8 --seeds 1 2 --T 8 \\
        --window 1.5 8 --out reports/carpets/random_T8

What the table shows comes from each run's summary.json (the carpet observables: "not
measured" stays not measured) and trajectory.npz (how far each filament leaned out of its
beat plane by T and when it last switched, by ``pair_angles_lean.shape_facts``, kept in
lean.json: reports/ keeps summary.json, carpet.png, lean.json and the scene file of each run,
not the large trajectory.npz and beat.png).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from pair_angles_lean import shape_facts  # benchmarks/ (this script's directory)

from stokesfil.errors import ParameterError
from stokesfil.integrators.result import DEFAULTS, start_state
from stokesfil.model.scene import Scene, carpet_scene
from stokesfil.observables.carpet import carpet_geometry, carpet_observables, fit_wave_vector


def scene_toml(nx: int, ny: int, d: float, mb: float, n_segments: int, seed: int,
               t_end: float, t_star: float) -> str:
    """The scene file of one random start (the square carpet of ``run --carpet``)."""
    scene = carpet_scene(nx, ny, d, base_moment=mb, n_segments=n_segments)
    phases, redraws = random_phases(scene, seed)
    lines = [f"# {nx}x{ny} square carpet, d = {d}, M_b = {mb}, N = {n_segments}: phases "
             f"drawn uniformly in [0, 1) by numpy default_rng({seed}), filament by filament,",
             f"# {redraws} draws refused because that filament touched one placed before",
             "# (written by benchmarks/carpet_random.py)", "[scene]", f"N = {n_segments}", ""]
    for f, phase in zip(scene.filaments, phases, strict=True):
        lines += ["[[filament]]", f"x = {f.base_x!r}", f"y = {f.base_y!r}", f"Mb = {mb!r}",
                  f"phase = {float(phase)!r}", ""]
    lines += ["[run]", f"T = {t_end!r}", f"Tstar = {t_star!r}", ""]
    return "\n".join(lines)


def random_phases(scene: Scene, seed: int, tries: int = 1000) -> tuple[list[float], int]:
    """Phases for the scene's filaments, uniform in [0, 1), filament by filament, each
    redrawn while the filaments placed so far touch (the start check of every run);
    (phases, number of draws refused)."""
    rng = np.random.default_rng(seed)
    placed: list = []
    refused = 0
    for filament in scene.filaments:
        for _ in range(tries):
            candidate = replace(filament, phase=float(rng.random()))
            try:
                start_state(replace(scene, filaments=(*placed, candidate)), None, None,
                            DEFAULTS["max_strain"])
            except ParameterError as error:
                if "impossible start" not in str(error):
                    raise
                refused += 1
                continue
            placed.append(candidate)
            break
        else:
            raise ParameterError(f"no admissible phase for filament {len(placed) + 1} in "
                                 f"{tries} draws")
    return [f.phase for f in placed], refused


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "not measured"
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(_fmt(v, digits) for v in value) + ")"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def start_fit(summary: dict) -> float:
    """R_fit of the plane-wave fit to the start phases (the scene's ``phase`` of each
    filament): the order a start already has. The draw's refusal of touching neighbours
    correlates neighbouring phases, so a random start is not free of it."""
    filaments = summary["scene"]["filaments"]
    bases = np.array([[f["base_x"], f["base_y"]] for f in filaments])
    phases = np.array([[f["phase"] for f in filaments]])
    return float(fit_wave_vector(phases, carpet_geometry(bases))[2][0])


def _kept_facts(run_dir: Path, name: str, compute) -> dict | None:
    """The JSON ``name`` kept in run_dir, or ``compute(summary, run)`` from the run's
    summary.json and trajectory.npz (``run``: the trajectory's arrays as attributes), kept
    there as ``name`` (the trajectory is large and not kept in reports/). None without the
    kept file and either of the two."""
    kept = run_dir / name
    if kept.exists():
        return json.loads(kept.read_text())
    path, summary_path = run_dir / "trajectory.npz", run_dir / "summary.json"
    if not (path.exists() and summary_path.exists()):
        return None
    z = np.load(path)
    run = SimpleNamespace(t=z["t"], y=z["y"], y_end=z["y"][-1], event_t=z["event_t"],
                          event_filament=z["event_filament"], event_alpha=z["event_alpha"])
    facts = compute(json.loads(summary_path.read_text()), run)
    kept.write_text(json.dumps(facts, indent=1) + "\n")
    return facts


def lean_facts(run_dir: Path) -> dict | None:
    """Per filament: the lean out of the beat plane at T, the switches in [T*, T] and the
    last switch (``shape_facts``), from the run's trajectory.npz; kept as lean.json beside
    it. None without either file."""
    def compute(summary, run):
        scene = summary["scene"]
        bases = np.array([[f["base_x"], f["base_y"], scene["base_height"]]
                          for f in scene["filaments"]])
        return {"Tstar": summary["Tstar"],
                "filaments": shape_facts(run, bases, float(summary["Tstar"]))}

    return _kept_facts(run_dir, "lean.json", compute)


def window_facts(run_dir: Path, window: tuple[float, float] | None) -> dict | None:
    """The carpet observables over ``window`` = (t0, t1) instead of [T*, T] (for runs whose
    late window is "not measured" because some filaments stopped switching), from the
    left-switch times in trajectory.npz; kept as window.json beside it. None without a
    window and window.json, or without window.json and the trajectory."""
    def compute(summary, run):
        filaments = summary["scene"]["filaments"]
        bases = np.array([[f["base_x"], f["base_y"]] for f in filaments])
        # the left switches of each filament (observables.left_switch_times takes only a
        # RunResult, which the saved trajectory is not)
        left = [run.event_t[(run.event_filament == k) & (run.event_alpha > 0)]
                for k in range(len(filaments))]
        return {"requested": list(window),
                "carpet": carpet_observables(left, bases, float(window[0]),
                                             float(window[1]))}

    if window is None and not (run_dir / "window.json").exists():
        return None
    return _kept_facts(run_dir, "window.json", compute)


def window_table(out: Path) -> str:
    """The observables over the requested window of every run that has window.json."""
    rows = []
    for path in sorted(out.glob("*_seed*/window.json")):
        w = json.loads(path.read_text())
        c = w["carpet"]
        rows.append("| " + " | ".join([
            path.parent.name, _fmt(w["requested"]), _fmt(c.get("window")),
            _fmt(c.get("wave_vector")), _fmt(c.get("wave_vector_spread")),
            _fmt(c.get("wave_angle_deg")), _fmt(c.get("wavelength")), _fmt(c.get("wave_state")),
            f"{_fmt(c.get('fit_resultant'))} ({_fmt(c.get('fit_null_level'))})",
            _fmt([c.get("kuramoto_mean"), c.get("kuramoto_end")]),
            (c.get("note") or "").replace("|", "/")]) + " |")
    if not rows:
        return ""
    head = ["", "The same observables over the window asked for with `--window T0 T1` (the "
            "window measured is the part of it where every filament's switches overlap):", "",
            "| run | window asked | window measured | wave vector (kx, ky), cycles/l | spread | "
            "angle to the beat (deg) | wavelength (l) | wave state | fit resultant (random "
            "phases' 99 % level) | Kuramoto R (mean, end) | note |", "|" + "---|" * 11]
    return "\n".join(head + rows) + "\n"


def lean_columns(run_dir: Path) -> list[str]:
    """The lean at T (median / max over filaments, degrees), the count of filaments with no
    switch in [T*, T] and the earliest last switch."""
    facts = lean_facts(run_dir)
    if facts is None:
        return ["not measured"] * 3
    filaments = facts["filaments"]
    lean = np.degrees([f["lean_end"] for f in filaments])
    last = [f["last_switch"] for f in filaments if f["last_switch"] is not None]
    return [f"{np.median(lean):.0f} / {lean.max():.0f}",
            str(sum(f["switches_late"] == 0 for f in filaments)),
            f"{min(last):.2f}" if last else "no switch"]


def table(out: Path) -> str:
    """OUT/README.md's table, from every ``*_seed*/summary.json`` under OUT."""
    rows = ["| run | status | T | wave vector (kx, ky), cycles/l | spread | angle to "
            "the beat (deg) | wavelength (l) | wave state | fit resultant (random phases' 99 % "
            "level) | Kuramoto R "
            "(mean, end) | locked from t | R_fit of the start phases | lean at T, median / "
            "max (deg) | filaments that "
            "did not switch in [T*, T] | earliest last switch (t) | note |", "|" + "---|" * 16]
    for summary_path in sorted(out.glob("*_seed*/summary.json")):
        s = json.loads(summary_path.read_text())
        c = s.get("carpet") or {}
        rows.append("| " + " | ".join([
            summary_path.parent.name, str(s.get("status")), _fmt(s.get("t_reached",
                                                                         s.get("T"))),
            _fmt(c.get("wave_vector")), _fmt(c.get("wave_vector_spread")),
            _fmt(c.get("wave_angle_deg")), _fmt(c.get("wavelength")),
            _fmt(c.get("wave_state")),
            f"{_fmt(c.get('fit_resultant'))} ({_fmt(c.get('fit_null_level'))})",
            _fmt([c.get("kuramoto_mean"), c.get("kuramoto_end")]),
            _fmt(c.get("locked_from_t")), _fmt(start_fit(s)), *lean_columns(summary_path.parent),
            (c.get("note") or s.get("error") or "").replace("|", "/")]) + " |")
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--carpet", default="4x4", help="NXxNY (default 4x4)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    p.add_argument("--d", type=float, default=0.7, help="lattice spacing (default 0.7)")
    p.add_argument("--Mb", type=float, default=2.0, help="base moment (default 2)")
    p.add_argument("--N", type=int, default=10, help="segments per filament (default 10)")
    p.add_argument("--T", type=float, default=8.0, help="end time (default 8)")
    p.add_argument("--Tstar", type=float, default=None, help="late window start "
                   "(default T / 2)")
    p.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"), default=None,
                   help="also measure the carpet observables over [T0, T1] (window.json)")
    p.add_argument("--out", default="reports/carpets/random")
    args = p.parse_args(argv)
    nx, ny = (int(v) for v in args.carpet.lower().split("x"))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_star = args.T / 2 if args.Tstar is None else args.Tstar
    for seed in args.seeds:
        name = f"{nx}x{ny}_seed{seed}"
        scene_file = out / f"{name}.toml"
        scene_file.write_text(scene_toml(nx, ny, args.d, args.Mb, args.N, seed, args.T,
                                         t_star))
        run_dir = out / name
        if (run_dir / "summary.json").exists() and json.loads(
                (run_dir / "summary.json").read_text()).get("status") != "running":
            lean_facts(run_dir)
            window_facts(run_dir, args.window)
            print(f"{name}: done before, kept", flush=True)
            continue
        print(f"{name}: running", flush=True)
        proc = subprocess.run([sys.executable, "-m", "stokesfil", "run", "--scene",
                               str(scene_file), "--out", str(run_dir), "--quiet"],
                              capture_output=True, text=True)
        (out / f"{name}.log").write_text(proc.stdout + proc.stderr)
        lean_facts(run_dir)
        window_facts(run_dir, args.window)
        print(f"{name}: exit {proc.returncode}", flush=True)
    (out / "README.md").write_text(
        "# Carpets from random starts\n\nRegenerate with `benchmarks/carpet_random.py` (its "
        "docstring gives the commands); one scene file per start beside its run directory."
        "\n\n" + table(out) + window_table(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
