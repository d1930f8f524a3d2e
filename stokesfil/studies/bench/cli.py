"""``stokesfil bench work-precision | scaling``: the parsers and the command handler.

The studies themselves live in :mod:`.plan` (what is run), :mod:`.workprecision` (running it),
:mod:`.analysis` (speed-ups), :mod:`.report` (figure and Markdown), :mod:`.scaling` and
:mod:`.timing` (compiled timing loops).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ...errors import ParameterError
from ..engine import DEFAULT_OUT, Provenance, ensure_writable_dir
from .study import _flush_print


def register(sub, help_text: str) -> None:
    """Add this subcommand's parser to ``sub`` (help_text: its line in ``stokesfil --help``)."""
    p = sub.add_parser("bench", help=help_text)
    bsub = p.add_subparsers(dest="bench_command", required=True)
    w = bsub.add_parser("work-precision", help="error against time for every integrator")
    w.add_argument("--quick", action="store_true", help="fewer settings, shorter runs")
    w.add_argument("--out", default=DEFAULT_OUT,
                   help=f"output directory (default ./{DEFAULT_OUT})")
    w.add_argument("--methods", nargs="+", help="integrators to include (default: all)")
    w.add_argument("--cases", nargs="+", help="cases to run (default: single pair-Mb2 "
                   "pair-Mb3)")
    w.add_argument("--combine", nargs="+", metavar="DIR", help="write one report from the "
                   "work_precision.json of earlier runs (e.g. one per case, run side by side) "
                   "instead of running")
    m = bsub.add_parser("map-time", help="wall time of the paper's figure-8 map, from a "
                        "stratified sample of its grid run through the sweep engine")
    m.add_argument("--per-mb", type=int, default=5, help="sampled runs per M_b (default 5, "
                   "65 runs)")
    m.add_argument("--seed", type=int, default=1, help="seed of the sampled dphi0 (default 1)")
    m.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    m.add_argument("--out", default=DEFAULT_OUT,
                   help=f"output directory (default ./{DEFAULT_OUT})")
    c = bsub.add_parser("scaling", help="RHS cost against the number of nodes (log-log)")
    c.add_argument("--quick", action="store_true", help="fewer, smaller sizes")
    c.add_argument("--out", default=DEFAULT_OUT,
                   help=f"output directory (default ./{DEFAULT_OUT})")
    p.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    """Dispatch ``stokesfil bench work-precision | scaling``."""
    out = Path(getattr(args, "out", DEFAULT_OUT))
    command = "stokesfil bench " + args.bench_command
    if getattr(args, "quick", False):
        command += " --quick"
    if args.bench_command == "scaling":
        return _scaling(args, out)
    if args.bench_command == "map-time":
        return _map_time(args, out)
    if args.bench_command != "work-precision":
        raise ParameterError(f"unknown bench command {args.bench_command!r}")
    return _work_precision(args, out, command)


def _scaling(args: argparse.Namespace, out: Path) -> int:
    from ...jsonio import write_json
    from .scaling import plot_scaling, scaling_study

    out = ensure_writable_dir(out)
    print("RHS scaling with the number of nodes (compiled loop of many calls)", flush=True)
    provenance = Provenance.start("stokesfil bench scaling" + (" --quick" if args.quick else ""))
    study = scaling_study(args.quick, log=_flush_print)
    study["provenance"] = provenance.finish().as_dict()
    write_json(out / "scaling.json", study, indent=1)
    plot_scaling(study, out / "scaling.png")
    for name, slope in study["slope_P_ge_80"].items():
        print(f"{name}: log-log slope {slope:.2f} for P >= 80")
    print(f"wrote {out / 'scaling.json'}, {out / 'scaling.png'}")
    return 0


def _map_time(args: argparse.Namespace, out: Path) -> int:
    from ...errors import check_int
    from .maptime import run_sample, sample_parameters, write_map_time

    per_mb = check_int("per-mb", args.per_mb, 1)
    workers = check_int("workers", args.workers, 1)
    out = ensure_writable_dir(out)
    command = (f"stokesfil bench map-time --per-mb {per_mb} --seed {args.seed} "
               f"--workers {workers}")
    provenance = Provenance.start(command)
    params = sample_parameters(per_mb, args.seed)
    print(f"map time: {len(params)} sampled runs of the figure-8 grid on {workers} workers; "
          f"load {provenance.load_start}", flush=True)
    study = run_sample(params, workers=workers)
    paths = write_map_time(study, out, provenance.finish())
    print(f"sample: {study['wall_seconds']:.1f} s wall, {study['cpu_seconds']:.1f} s worker CPU;"
          f" full map: {study['estimate_minutes_wall']:.1f} min (wall, bootstrap 90 % "
          f"{study['estimate_minutes_wall_p5']:.1f}-{study['estimate_minutes_wall_p95']:.1f}),"
          f" {study['estimate_minutes_cpu']:.1f} min (CPU / 2 cores)")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _work_precision(args: argparse.Namespace, out: Path, command: str) -> int:
    """The shipped cases through the same code path as ``stokesfil study work-precision``
    (:func:`.study.run_study`), then the speed-ups of the issue per case."""
    from .analysis import speedups, targets_for
    from .plan import OMEGA_TARGET, default_plan
    from .study import run_study

    if getattr(args, "combine", None):
        ignored = [flag for flag, given in (("--quick", args.quick), ("--methods", args.methods),
                                            ("--cases", getattr(args, "cases", None))) if given]
        if ignored:  # refused, not ignored: --combine runs nothing
            raise ParameterError(f"--combine writes one report from earlier runs without "
                                 f"running: {', '.join(ignored)} would change nothing")
        return _combine(args, out)
    if args.methods:
        command += " --methods " + " ".join(args.methods)
    if getattr(args, "cases", None):
        command += " --cases " + " ".join(args.cases)
    plan = default_plan(args.quick, args.methods, getattr(args, "cases", None))
    out = ensure_writable_dir(out)  # before the study runs, not after it
    records, _ = run_study(plan, out, command, log=_flush_print)
    for case in plan.cases:
        sp = speedups(records, case.name)
        if "best" not in sp:
            print(f"{case.name}: no native method met omega error <= {OMEGA_TARGET:g}")
            continue
        parts = [f"best {sp['best']['integrator']} {sp['best']['setting']} "
                 f"{sp['best']['wall_seconds']:.3f} s"]
        for key, label in (("vs_euler", "Euler"), ("vs_scipy", "scipy"),
                           ("vs_cvode", "CVODE")):
            if key in sp:
                target = targets_for(case.name)[key]
                parts.append(f"{sp[key]:.2f}x vs {label} (target {target:g}x: "
                             f"{'met' if sp[key] >= target else 'NOT met'})")
        print(f"{case.name} at omega error <= {OMEGA_TARGET:g}: " + ", ".join(parts))
    return 0


def _combine(args: argparse.Namespace, out: Path) -> int:
    """One report from the records of several runs; each run's provenance is kept."""
    import json

    from .plan import OMEGA_TARGET, REPEAT_THRESHOLD, REPEATS
    from .report import write_work_precision

    records, runs, costs, docs = [], [], {}, []
    for d in args.combine:
        path = Path(d) / "work_precision.json"
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ParameterError(f"--combine {d}: cannot read {path}: {exc}") from None
        docs.append(doc)
        records += doc["records"]
        costs.update(doc.get("costs") or {})
        # a report that was itself combined contributes the runs it was made from, so that
        # re-rendering it (after a change of the analysis) keeps their commands and loads
        runs += (doc["provenance"].get("notes") or {}).get("runs") or [doc["provenance"]]
    out = ensure_writable_dir(out)
    quick = any("--quick" in p["command"] for p in runs)
    provenance = Provenance.start("stokesfil bench work-precision --combine "
                                  + " ".join(args.combine), runs=runs)
    loads = "; ".join(f"`{p['command']}`: load {p['load_start']} at start, {p['load_end']} at "
                      f"end, {p['wall_seconds']:.0f} s" for p in runs)
    settings = {k: docs[0][k] for k in ("target", "repeats", "repeat_threshold")
                if k in docs[0]}  # as the runs were made (older reports: the defaults)
    paths = write_work_precision(records, out, provenance.finish(), quick, costs,
                                 note=f"Combined from {len(runs)} run(s): {loads}.",
                                 target=settings.get("target", OMEGA_TARGET),
                                 repeats=settings.get("repeats", REPEATS),
                                 threshold=settings.get("repeat_threshold", REPEAT_THRESHOLD))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
