"""``stokesfil oscillator run | sweep | report``: the parsers; the work is in the modules."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..measured import format_measured
from . import sweep_kind  # noqa: F401 - registers the oscillator-pair sweep kind
from .model import PAIR_MAP_PARAMETERS, XI_FLOOR
from .run import RUN_DEFAULTS


def add_model_arguments(p: argparse.ArgumentParser) -> None:
    """The model's parameters and the run settings of ``oscillator run``."""
    p.add_argument("--F", type=float, default=0.5, help="drive magnitude F >= 0 "
                   "(default 0.5)")
    p.add_argument("--d", type=float, default=4.0, help="centre of oscillator 2, "
                   "> 2 Xs + 1 (default 4)")
    p.add_argument("--dphi0", type=float, default=0.49, help="initial phase difference "
                   "in [-1, 1] (default 0.49)")
    p.add_argument("--b", type=float, default=PAIR_MAP_PARAMETERS["b"],
                   help="drag-shape coefficient b >= 0 (default 2)")
    p.add_argument("--k", type=float, default=PAIR_MAP_PARAMETERS["k"],
                   help="shape feedback k in [0, 1) (default 0.1)")
    p.add_argument("--tau", type=float, default=PAIR_MAP_PARAMETERS["tau"],
                   help="shape relaxation time tau > 0 (default 1)")
    p.add_argument("--Xs", type=float, default=PAIR_MAP_PARAMETERS["x_switch"],
                   help="switch half-stroke X_s > 0 (default 1)")
    p.add_argument("--xi0", type=float, default=PAIR_MAP_PARAMETERS["xi0"],
                   help="drag at s = 0, > 0 (default 1)")
    p.add_argument("--xi-floor", type=float, default=XI_FLOOR,
                   help=f"drag floor in (0, xi0] (default {XI_FLOOR:g})")
    p.add_argument("--T", type=float, default=RUN_DEFAULTS["T"],
                   help=f"end time (default {RUN_DEFAULTS['T']:g})")
    p.add_argument("--Tstar", type=float, help="start of the Q / omega window (default "
                   "0.75 T)")
    p.add_argument("--integrator", default=RUN_DEFAULTS["integrator"],
                   help="integrator name (stokesfil integrators; default "
                   f"{RUN_DEFAULTS['integrator']})")
    p.add_argument("--rtol", type=float, help=f"relative tolerance of adaptive methods "
                   f"(default {RUN_DEFAULTS['rtol']:g})")
    p.add_argument("--atol", type=float, help="absolute tolerance (default rtol)")
    p.add_argument("--dt", type=float, help=f"step of fixed-step methods (default "
                   f"{RUN_DEFAULTS['dt']:g})")
    p.add_argument("--allow-close", action="store_true",
                   help="allow d <= 2 Xs + 1 (r = |x_1 - x_2| = 1 reachable); such a run stops "
                   "with an error if r - 1 falls below 0.01")
    p.add_argument("--no-coupling", action="store_true", help="uncoupled pair")


def register(sub, help_text: str) -> None:
    """Add this subcommand's parser to ``sub`` (help_text: its line in ``stokesfil --help``)."""
    p = sub.add_parser("oscillator", help=help_text,
                       description="The paper's low-order model (docs/model.md §7) on the "
                       "filaments' integrators and located switch events.")
    osc = p.add_subparsers(dest="oscillator_command", required=True)

    r = osc.add_parser("run", help="one run: summary.json and a figure",
                       description="Integrate one oscillator (--single) or a pair; writes "
                       "summary.json (Q, omega, steps, params) and oscillator.png to --out.")
    add_model_arguments(r)
    r.add_argument("--single", action="store_true", help="one oscillator (ignores d, dphi0)")
    r.add_argument("--out", default="stokesfil-oscillator", help="output directory "
                   "(default ./stokesfil-oscillator)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(handler=_run)

    from .sweep import add_sweep_parser

    add_sweep_parser(osc)

    rep = osc.add_parser("report", help="regenerate reports/oscillator (figures 9 and 10, "
                         "convergence and sensitivity tables)")
    rep.add_argument("--out", default="reports/oscillator", help="output directory")
    rep.add_argument("--mc", type=int, default=20, help="random draws per (F, d) cell")
    rep.add_argument("--workers", type=int, help="worker processes (default: the cores)")
    rep.add_argument("--store", default="oscillator-report.sqlite", help="sweep store of the "
                     "map runs (resumed when rerun; default ./oscillator-report.sqlite)")
    rep.add_argument("--only", choices=("figure9", "maps", "convergence"),
                     help="one part only")
    rep.set_defaults(handler=_report)


def scene_from_args(args: argparse.Namespace):
    """The scene of ``oscillator run``'s flags (validated)."""
    from .model import OscillatorScene

    scene = OscillatorScene(
        F=args.F, b=args.b, k=args.k, tau=args.tau, x_switch=args.Xs, xi0=args.xi0,
        xi_floor=args.xi_floor, d=None if args.single else args.d,
        dphi0=0.0 if args.single else args.dphi0,
        coupled=not args.no_coupling, allow_close=args.allow_close,
    )
    return scene.validate()


def run_options(args: argparse.Namespace) -> dict:
    return {"integrator": args.integrator, "rtol": args.rtol, "atol": args.atol,
            "dt": args.dt}


def _run(args: argparse.Namespace) -> int:
    from ..jsonio import write_json
    from .figures import run_figure
    from .run import run_summary

    scene = scene_from_args(args)
    result, summary = run_summary(scene, args.T, args.Tstar, progress=not args.quiet,
                                  **run_options(args))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", summary, indent=2)
    run_figure(result, summary, out / "oscillator.png")
    omegas = ", ".join(format_measured(w, ".5g") for w in summary["omega"])
    line = (f"{result.integrator}: T={summary['T']:g} in {result.wall_seconds:.3f} s, "
            f"{summary['steps']} steps, {summary['n_switches']} switches, omega = {omegas}")
    if scene.n_oscillators == 2:  # a pair: its Q, or why it is not measured
        line += f", Q = {format_measured(summary['Q'], '.4f')}"
    print(line)
    print(f"wrote {out / 'summary.json'}, {out / 'oscillator.png'}")
    for note in [*summary["omega_notes"], summary["Q_note"]]:
        if note:
            print(f"note: {note}", file=sys.stderr)
    return 0


def _report(args: argparse.Namespace) -> int:
    from .report import main

    return main(args)
