"""``stokesfil fidelity``: the parser; the study is in :mod:`.study`, the report in
:mod:`.report`."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from ...model.scene import HYDRODYNAMIC_MODELS
from .study import MODEL_N


def register(sub, help_text: str) -> None:
    """Add this subcommand's parser to ``sub`` (help_text: its line in ``stokesfil --help``)."""
    p = sub.add_parser("fidelity", help=help_text)
    p.add_argument("--presets", nargs="+", metavar="NAME", help="presets to run (default: "
                   "all, in the order of stokesfil presets)")
    p.add_argument("--hydrodynamics", nargs="+", metavar="MODEL", default=[],
                   choices=HYDRODYNAMIC_MODELS,
                   help="add a row of the literal reading per model "
                        f"({', '.join(HYDRODYNAMIC_MODELS)}) at N = {MODEL_N}, where "
                        "omega's GCI is below 1 %%")
    p.add_argument("--quick", action="store_true", help="coarser M_b grid, N <= 40")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1): each "
                   "preset row and the N study is one task")
    p.add_argument("--out", default="reports", help="output directory (default reports)")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from ...errors import ParameterError
    from ...jsonio import write_json
    from ...model import presets
    from .report import markdown
    from .study import run_study

    names = args.presets or list(presets.PRESETS)
    for n in names:
        presets.get(n)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.jobs < 1:
        raise ParameterError(f"--jobs must be an integer >= 1, got {args.jobs}")
    report = run_study(names, args.quick, log=lambda s: print(s, file=sys.stderr, flush=True),
                       jobs=args.jobs, models=tuple(args.hydrodynamics))
    report["wall_seconds"] = time.perf_counter() - t0
    report["load"] = " ".join(f"{x:.1f}" for x in os.getloadavg())
    command = "stokesfil fidelity" + (" --quick" if args.quick else "") + (
        f" --presets {' '.join(names)}" if args.presets else "") + (
        f" --jobs {args.jobs}" if args.jobs > 1 else "") + (
        f" --hydrodynamics {' '.join(args.hydrodynamics)}" if args.hydrodynamics else "") + (
        f" --out {args.out}")
    write_json(out / "fidelity.json", report, indent=1)
    (out / "fidelity.md").write_text(markdown(report, command))
    print(f"wrote {out / 'fidelity.json'}, {out / 'fidelity.md'}")
    return 0
