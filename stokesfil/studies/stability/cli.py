"""``stokesfil stability [--hard] [--quick] [--methods M ...] [--out DIR]``: the parser and
the command, which runs one study of :data:`stokesfil.studies.stability.SUITE` and writes its
report (``DIR/stability.{json,md,png}`` or ``DIR/hard_cases.{json,md}``)."""

from __future__ import annotations

import argparse
import os
import sys

from ..engine import DEFAULT_OUT

TITLES = {"stability": "Largest stable step of the fixed-step integrators",
          "hard_cases": "Hard cases: every integrator at its default settings"}


def register(sub, help_text: str) -> None:
    """Add this subcommand's parser to ``sub`` (help_text: its line in ``stokesfil --help``)."""
    p = sub.add_parser("stability", help=help_text)
    p.add_argument("--methods", nargs="+", help="methods to study (default: all fixed-step; "
                   "with --hard all registered)")
    p.add_argument("--hard", action="store_true", help="run the hard-case table instead")
    p.add_argument("--quick", action="store_true", help="coarser bisection, fewer cases")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default "
                   f"./{DEFAULT_OUT}; regenerate the committed reports with --out reports)")
    p.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    """Run the study (``--hard``: the hard cases), write its report; 0 unless it crashed."""
    from ..engine import (
        Provenance,
        StudyContext,
        ensure_writable_dir,
        exit_code,
        run_studies,
        write_report,
    )
    from . import SUITE
    from .hard_cases import hard_case_methods
    from .study import fixed_step_methods

    name = "hard_cases" if args.hard else "stability"
    # a bad --methods fails now, in one line, before any work (never a FAIL in the report)
    if args.hard:
        hard_case_methods(args.methods)
    else:
        fixed_step_methods(args.methods)
    out = ensure_writable_dir(args.out)
    mode = "quick" if args.quick else "full"
    command = ("stokesfil stability" + (" --hard" if args.hard else "")
               + (" --quick" if args.quick else "")
               + (" --methods " + " ".join(args.methods) if args.methods else ""))
    provenance = Provenance.start(
        command, OPENBLAS_NUM_THREADS=os.environ.get("OPENBLAS_NUM_THREADS"))
    context = StudyContext(mode, out, options={"methods": args.methods}, name=name)
    results = run_studies(SUITE, [name], lambda _: context, sys.stdout)
    paths = write_report(out, name, TITLES[name], results, provenance.finish())
    print("wrote " + ", ".join(str(p) for p in paths)
          + "".join(f", {out / f}" for f in results[0].figures)
          + f" ({provenance.wall_seconds:.0f} s)")
    return exit_code(results)
