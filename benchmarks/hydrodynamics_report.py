"""What the hydrodynamic models say (docs/model.md §9): writes reports/hydrodynamics.md.

    OPENBLAS_NUM_THREADS=1 python benchmarks/hydrodynamics_report.py --out reports

Three parts, each from runs made here (nothing is copied from elsewhere):

1. One filament over M_b = 0.5 .. 3: omega and the Sperm number (both readings of omega)
   under ``stokeslets`` at the paper's N = 20, and under ``rft`` and ``sbt`` converged in N
   (N = 40, 80, 160, Richardson extrapolation with its GCI as the uncertainty). Each model's
   run length comes from a pilot at N = 20: T* = 5 beats, T = T* + 20 beats.
2. The pair cases (M_b, d, dphi0) of [Guo 2018] under ``sbt`` at N = 40 (and 80 for the
   two large-M_b ones): Q and omega over [15, 20] of T = 20, as reports/fidelity.md does.
3. The cost of one RHS and of one run (M_b = 1, T = 5, bdf) against N = 20 .. 160, with
   the growth exponent (least-squares slope of log time against log N over N = 40 .. 160).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
from benchhelpers import in_compiled_loop

from stokesfil import observables as obs
from stokesfil.integrators import integrate
from stokesfil.measured import format_measured
from stokesfil.model.scene import pair_scene, single_scene
from stokesfil.problem import functions_of
from stokesfil.studies.convergence import grid_convergence
from stokesfil.studies.engine.provenance import cpu_model, cpu_target

MB_VALUES = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
N_LEVELS = (40, 80, 160)
PAIRS = ((1.0, 0.7, 0.49), (3.0, 0.7, 0.49), (3.0, 0.7, 0.01), (2.0, 1.1, 0.01))
RTOL = 1e-7


def _window(hydrodynamics: str, mb: float) -> tuple[float, float]:
    """(T*, T) with 5 beats of transient and 20 late beats, from a pilot at N = 20."""
    guess = 0.7 * mb ** 3.4  # cycles / T, the sbt trend of reports/converge_N_sbt*
    pilot_t = 8.0 / guess
    result = integrate(single_scene(mb, n_segments=20, hydrodynamics=hydrodynamics), "bdf",
                       pilot_t, rtol=1e-6)
    omega = obs.frequency(result, 0, 0.4 * pilot_t)
    t_star = 5.0 / omega
    return t_star, t_star + 20.0 / omega


def _single(hydrodynamics: str, mb: float, n: int, t_star: float, t_end: float) -> dict:
    scene = single_scene(mb, n_segments=n, hydrodynamics=hydrodynamics)
    result = integrate(scene, "bdf", t_end, rtol=RTOL)
    omega = obs.frequency(result, 0, t_star)
    sp = obs.sperm_number(omega, scene.drag_radius)
    wavy = obs.waviness(result, 0, t_star)
    return {"omega": omega, "Sp_rad": sp["radians"], "Sp_cyc": sp["cycles"],
            "wavy": wavy["mean"], "seconds": result.wall_seconds}


def model_table() -> list[str]:
    lines = ["## One filament over M_b", "",
             "omega in cycles per T; Sp = (xi_perp omega)^(1/4) with omega in radians per T "
             "(Sp) and in cycles per T (Sp_c); xi_perp = 4 pi / ln(2 / a) with a = ds = 0.05 "
             "for stokeslets (the paper's reading) and a = 0.05 (the radius) for rft and sbt. "
             "rft and sbt: Richardson value over N = 40, 80, 160 +- GCI(fine) of omega (bdf "
             f"rtol {RTOL:g}); waviness = mean curvature sign changes over the late window "
             "at the finest N (> 0: wavy).", "",
             "| M_b | stokeslets N=20 omega | Sp | Sp_c | wavy | rft omega | Sp | Sp_c | wavy | "
             "sbt omega | Sp | Sp_c | wavy |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for mb in MB_VALUES:
        row = [f"{mb:g}"]
        t_star, t_end = _window("stokeslets", mb)
        lit = _single("stokeslets", mb, 20, t_star, t_end)
        row += [f"{lit['omega']:.4g}", f"{lit['Sp_rad']:.3f}", f"{lit['Sp_cyc']:.3f}",
                f"{lit['wavy']:.2f}"]
        for hyd in ("rft", "sbt"):
            t_star, t_end = _window(hyd, mb)
            runs = [_single(hyd, mb, n, t_star, t_end) for n in N_LEVELS]
            gc = grid_convergence([1.0 / n for n in N_LEVELS], [r["omega"] for r in runs])
            if gc.extrapolated is None:
                omega_text = f"{runs[-1]['omega']:.5g} ({gc.status})"
                omega = runs[-1]["omega"]
            else:
                omega = gc.extrapolated
                omega_text = f"{omega:.5g} +- {gc.gci_fine * 100:.2g} %"
            sp = obs.sperm_number(omega, 0.05)
            row += [omega_text, f"{sp['radians']:.3f}", f"{sp['cycles']:.3f}",
                    f"{runs[-1]['wavy']:.2f}"]
        lines.append("| " + " | ".join(row) + " |")
        print(lines[-1], flush=True)
    lines += ["", "Paper [Guo 2018]: Sp rises from about 1.6 (M_b = 0.5) to about 4.3 "
              "(M_b = 3); the beat turns wavy near M_b = 1.7.", ""]
    return lines


def pair_table() -> list[str]:
    lines = ["## The pair cases under sbt", "",
             "T = 20, Q and omega over [15, 20] (Q = -1 in phase, +1 anti-phase), bdf at its "
             "default tolerance, N as given.", "",
             "| M_b | d | dphi0 | N | Q | omega_1 | omega_2 | run (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for mb, d, dphi in PAIRS:
        for n in ((40, 80) if mb >= 3 else (40,)):
            scene = pair_scene(separation=d, phase_difference=dphi, base_moment=mb,
                               n_segments=n, hydrodynamics="sbt")
            try:
                result = integrate(scene, "bdf", 20.0)
                q = obs.measured_q(result, 15.0)  # None: not measured
                w1, w2 = (obs.frequency(result, k, 15.0) for k in range(2))
                lines.append(f"| {mb:g} | {d:g} | {dphi:g} | {n} | "
                             f"{format_measured(q, '+.3f')} | {format_measured(w1, '.5g')} | "
                             f"{format_measured(w2, '.5g')} | {result.wall_seconds:.1f} |")
            except Exception as exc:  # a run that stops is a result: say why
                lines.append(f"| {mb:g} | {d:g} | {dphi:g} | {n} | stopped: "
                             f"{str(exc).splitlines()[0]} | | | |")
            print(lines[-1], flush=True)
    return lines + [""]


def _rhs_seconds(scene) -> float:
    """Median seconds of one RHS in a compiled loop (benchhelpers.in_compiled_loop: a call
    from Python would add about 10 us of numba's dispatch, more than a small RHS)."""
    system = scene.system()
    fns = functions_of(system)
    work = fns.make_work(system)
    y, alpha = (np.ascontiguousarray(a, dtype=float) for a in scene.initial_state())
    return in_compiled_loop(system, work, alpha, y, np.empty_like(y))[0]


def cost_table() -> list[str]:
    ns = (20, 40, 80, 160)
    lines = ["## Cost against N", "",
             "One filament, M_b = 1: the RHS at the straight start (median of 7 rounds in a "
             "compiled loop), and "
             "a run to T = 5 with bdf at its default tolerance (wall time of the integration, "
             "compiled). Exponent: slope of log time against log N over N = 40 .. 160. "
             f"Measured on {cpu_model()} ({cpu_target()}), load average "
             f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} at the start.", "",
             "| model | " + " | ".join(f"RHS N={n}" for n in ns) + " | exponent | "
             + " | ".join(f"run N={n}" for n in ns) + " | exponent |",
             "|---|" + "---|" * (2 * len(ns) + 2)]
    for hyd in ("stokeslets", "rft", "sbt"):
        rhs, runs = [], []
        for n in ns:
            scene = single_scene(1.0, n_segments=n, hydrodynamics=hyd)
            rhs.append(_rhs_seconds(scene))
            integrate(scene, "bdf", 0.01)  # compiled (or loaded) before the timed run
            runs.append(integrate(scene, "bdf", 5.0).wall_seconds)
        slope = [float(np.polyfit(np.log(ns[1:]), np.log(v[1:]), 1)[0]) for v in (rhs, runs)]
        lines.append(f"| {hyd} | " + " | ".join(f"{t * 1e6:.1f} us" for t in rhs)
                     + f" | {slope[0]:.2f} | " + " | ".join(f"{t:.2f} s" for t in runs)
                     + f" | {slope[1]:.2f} |")
        print(lines[-1], flush=True)
    return lines + ["", "stokeslets at the paper's eps = ds (at eps = 0.05 fixed it stops at "
                    "N = 80 on the strain bound, docs/model.md §8).", ""]


def _sections(text: str) -> dict[str, str]:
    """'## ' heading -> its section text (the heading line included), in order."""
    out: dict[str, str] = {}
    current = None
    for line in text.splitlines(keepends=True):
        if line.startswith("## "):
            current = line.strip()
            out[current] = ""
        if current is not None:
            out[current] += line
    return out


def _keep_other_sections(old: str, new: str) -> str:
    """The old report with the sections that ``new`` holds replaced by the new ones (a run
    of some ``--parts`` leaves the others as they were)."""
    fresh = _sections(new)
    head = new.split("## ", 1)[0]
    merged = {**_sections(old), **fresh}
    return head + "".join(merged.values())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="reports")
    parser.add_argument("--parts", default="model,pairs,cost")
    args = parser.parse_args()
    parts = args.parts.split(",")
    lines = ["# Hydrodynamic models: what they say and what they cost", "",
             "Regenerate: `OPENBLAS_NUM_THREADS=1 python benchmarks/hydrodynamics_report.py "
             "--out reports` (docs/model.md §9; convergence in N: reports/converge_N_rft, "
             "converge_N_sbt and their _Mb3 variants).", ""]
    if "cost" in parts:
        lines += cost_table()
    if "pairs" in parts:
        lines += pair_table()
    if "model" in parts:
        lines += model_table()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "hydrodynamics.md"
    if set(parts) != {"model", "pairs", "cost"} and path.exists():
        lines = _keep_other_sections(path.read_text(), "\n".join(lines)).splitlines()
    path.write_text("\n".join(lines))
    print(f"wrote {out / 'hydrodynamics.md'}")


if __name__ == "__main__":
    main()
