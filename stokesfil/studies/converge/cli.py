"""``stokesfil study converge``: the parser (the study is :mod:`.study`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register_study(ssub) -> None:
    """``stokesfil study converge``: its parser, under ``stokesfil study``."""
    c = ssub.add_parser(
        "converge", help="refine one parameter of a scene and verify every observable",
        description="Refine one parameter (N, dt, rtol, K or eps) of a scene over levels, run "
        "each level through the sweep engine (resumable store, local pool or dask), and "
        "report per observable (omega, Sp, Q, tip position at phase 0, max strain) the "
        "apparent order from the three finest levels, the Richardson-extrapolated value, the "
        "grid convergence index and whether the levels are in the asymptotic range. Writes "
        "converge.json, converge.md and converge.png to --out.")
    from ...cli import add_integration_arguments, add_scene_arguments
    from ...sweep.cli import add_executor_flags

    add_scene_arguments(c)
    add_integration_arguments(c)
    c.add_argument("--fixed-step", action="store_true", help="run an adaptive method at the "
                   "constant step --dt (no step-size control), to refine it in dt")
    c.add_argument("--param", required=True, choices=("N", "dt", "rtol", "K", "eps", "max_strain"),
                   help="the parameter refined (max_strain: a null check, no effect unless a "
                   "step reaches it)")
    levels = c.add_mutually_exclusive_group(required=True)
    levels.add_argument("--values", help="comma-separated levels, e.g. 10,20,40,80")
    levels.add_argument("--levels", type=int, help="number of levels from the scene's value "
                        "(with --ratio)")
    c.add_argument("--ratio", type=float, help="refinement ratio between levels "
                   "with --levels (default 2; refused with --values)")
    c.add_argument("--store", help="SQLite store of the runs (default OUT/converge.sqlite); "
                   "rerunning the same command computes only what is missing")
    add_executor_flags(c)
    c.add_argument("--out", default="stokesfil-converge", help="output directory (default "
                   "./stokesfil-converge)")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(handler=_converge)


def _method(scene, opts: dict):
    """(method info, its default rtol) of the run: the given integrator, or the default for
    the scene's size (the one the ``scene`` run kind resolves)."""
    from ...integrators.registry import get
    from ...integrators.result import default_method

    if opts.get("integrator"):
        info = get(opts["integrator"]).info
        return info, info.default_rtol
    name, rtol = default_method(scene.n_filaments)
    return get(name).info, rtol


def _base_value(param: str, scene, opts: dict) -> float:
    """The scene's or the run's own value of the refined parameter (the coarsest level)."""
    from ...integrators.result import DEFAULTS

    info, default_rtol = _method(scene, opts)
    if param == "N":
        return scene.n_segments
    if param == "K":
        return scene.stiffness
    if param == "eps":
        return scene.regularization
    if param == "dt":
        return opts.get("dt") or info.default_dt
    if param == "max_strain":
        return opts.get("max_strain") or DEFAULTS["max_strain"]
    return opts.get("rtol") or default_rtol


def _converge(args: argparse.Namespace) -> int:
    from ...cli import _merged_run_options, build_scene
    from ...errors import ParameterError
    from ...sweep.cli import check_executor_args, executor_from_args
    from ...sweep.grid import parse_values
    from ...sweep.store import check_writable
    from ..engine import ensure_writable_dir
    from .kind import SCENE_KIND
    from .study import check_levels, refinement_levels, run_converge

    scene = build_scene(args)
    opts = _merged_run_options(args)
    opts.pop("sample_dt", None)
    info, _ = _method(scene, opts)
    if args.fixed_step:
        if not info.adaptive:
            raise ParameterError(f"--fixed-step: {info.name} is a fixed-step method already")
        opts["fixed_step"] = True
    if args.values is not None:
        if args.ratio is not None:
            raise ParameterError("--ratio sets the levels of --levels; --values gives them "
                                 "itself: give one of --values and --levels --ratio")
        values = list(parse_values(SCENE_KIND.param(args.param), args.values))
    else:
        values = refinement_levels(args.param, _base_value(args.param, scene, opts),
                                   2.0 if args.ratio is None else args.ratio, args.levels)
    values = check_levels(args.param, values, info.adaptive and not args.fixed_step)
    check_executor_args(args)
    out = ensure_writable_dir(args.out)
    store = Path(args.store) if args.store else out / "converge.sqlite"
    check_writable(store)
    workers, client = executor_from_args(args)
    command = "stokesfil " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["study"] else \
        f"stokesfil study converge --param {args.param}"
    try:
        report = run_converge(scene, args.param, values, opts, store, out, client=client,
                              workers=workers, progress=not args.quiet, command=command)
    finally:
        if client is not None:
            client.close()
    print(f"criterion: {report['analysis']['criterion']}")
    for name, entry in report["analysis"]["observables"].items():
        print(f"{name}: {entry.get('message', entry['status'])}")
    print(f"wrote {out / 'converge.json'}, {out / 'converge.md'}, {out / 'converge.png'}")
    return 0
