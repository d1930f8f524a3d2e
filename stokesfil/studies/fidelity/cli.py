"""``stokesfil fidelity``: the parser; the study is in :mod:`.study`, the report in
:mod:`.report`."""

from __future__ import annotations

import argparse
import json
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
    p.add_argument("--maps", nargs="+", metavar="MODEL=DIR", default=[],
                   help="add the cell-by-cell comparison of pair maps: for each model the "
                        "directory of its `stokesfil sweep plot` (pair_summary.json)")
    p.add_argument("--report-only", action="store_true",
                   help="rewrite OUT/fidelity.md from OUT/fidelity.json (with --maps) "
                        "without running the study")
    p.set_defaults(handler=_run)


def _maps(specs: list[str]) -> tuple[dict, dict] | None:
    """--maps MODEL=DIR ...: (comparison, sources), or None without it."""
    from ...errors import ParameterError
    from . import maps

    if not specs:
        return None
    sources = {}
    for spec in specs:
        label, sep, plots = spec.partition("=")
        if not sep or not label or not (Path(plots) / "pair_summary.json").is_file():
            raise ParameterError(f"--maps takes MODEL=DIR with DIR/pair_summary.json (from "
                                 f"stokesfil sweep plot), got {spec!r}")
        sources[label] = plots
    if len(sources) < 2:
        raise ParameterError("--maps needs at least two models to compare")
    return maps.compare({m: maps.load_summary(d) for m, d in sources.items()}), sources


def _run(args: argparse.Namespace) -> int:
    from ...errors import ParameterError
    from ...jsonio import write_json
    from ...model import presets
    from .report import markdown
    from .study import run_study

    out = Path(args.out)
    compared = _maps(args.maps)
    if args.report_only:
        ignored = [flag for flag, given in (("--presets", args.presets), ("--quick", args.quick),
                                            ("--jobs", args.jobs != 1),
                                            ("--hydrodynamics", args.hydrodynamics)) if given]
        if ignored:  # refused, not ignored: the report is rewritten from fidelity.json
            raise ParameterError(f"--report-only rewrites the report from "
                                 f"{out / 'fidelity.json'} without running the study: "
                                 f"{', '.join(ignored)} would change nothing")
        try:
            report = json.loads((out / "fidelity.json").read_text())
        except (OSError, ValueError) as exc:
            raise ParameterError(f"--report-only needs {out / 'fidelity.json'} from a run of "
                                 f"the study ({type(exc).__name__})") from None
        (out / "fidelity.md").write_text(markdown(report, report["command"], compared))
        print(f"wrote {out / 'fidelity.md'}")
        return 0
    names = args.presets or list(presets.PRESETS)
    for n in names:
        presets.get(n)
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
    report["command"] = command
    write_json(out / "fidelity.json", report, indent=1)
    (out / "fidelity.md").write_text(markdown(report, command, compared))
    print(f"wrote {out / 'fidelity.json'}, {out / 'fidelity.md'}")
    return 0
