"""``stokesfil sweep``: map a grid into a store; ``sweep show | plot | kinds``.

Every parameter of every registered kind is a flag (``--Mb 0.6:3.0:0.2``, ``--dphi0
0,0.49``); a flag the chosen kind does not have is refused. Parse errors, bad grids and
refused stores are one line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

from ..errors import ParameterError

STORE_SUFFIX = ".sqlite"


class OneLineParser(argparse.ArgumentParser):
    """A parser whose errors (unknown option, bad value) are one line, exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")

    def parse_known_args(self, args=None, namespace=None):
        if args is not None:
            for token in args:
                if token in self._name_parser_map():
                    break  # a subcommand's own options are its parser's to check
                name = token.split("=", 1)[0]
                if (name.startswith("--") or name[1:2].isalpha()) and name.startswith("-") \
                        and name not in self._option_string_actions:
                    self.error(f"unrecognized arguments: {name}")
        ns, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return ns, extras

    def _name_parser_map(self) -> dict:
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                return action.choices
        return {}


def add_param_flags(group, params) -> None:
    """One flag per run-kind parameter (dest ``kp_NAME``; a value, list or range as text,
    booleans as switches), shared by every command that sweeps a kind."""
    for param in params:
        if param.type is bool:
            group.add_argument(param.flag, dest=f"kp_{param.name}", action="store_true",
                               default=None, help=param.help)
        else:
            default = "resolved" if param.default is None else f"{param.default:g}" \
                if isinstance(param.default, float) else str(param.default)
            group.add_argument(param.flag, dest=f"kp_{param.name}", metavar="V",
                               help=f"{param.help} (default {default})")


def _kind_flags() -> dict[str, Any]:
    """{parameter name: Param} over every kind (one flag per name; types must agree)."""
    from .kinds import load_kinds

    flags: dict[str, Any] = {}
    for kind in load_kinds().values():
        for p in kind.params:
            other = flags.setdefault(p.name, p)
            if other.type is not p.type:
                raise TypeError(f"parameter {p.name} has two types across kinds")
    return flags


def add_sweep_flags(p: argparse.ArgumentParser, mc_help: str) -> None:
    """The flags of every command that maps a grid into a store (``sweep``,
    ``oscillator sweep``): draws, seed, store, executor, limits, dry run, progress."""
    from .grid import DEFAULT_MAX_RUNS

    p.add_argument("--mc", type=int, default=0, help=mc_help)
    p.add_argument("--seed", type=int, default=1, help="seed of the Monte Carlo draws "
                   "(default 1)")
    p.add_argument("--store", help=f"the store, a path ending in {STORE_SUFFIX}")
    add_executor_flags(p)
    p.add_argument("--retry-failed", action="store_true", help="rerun runs stored as failed")
    p.add_argument("--max-runs", type=int, default=DEFAULT_MAX_RUNS, help="refuse a grid of "
                   f"more runs than this, counted before it is expanded (default "
                   f"{DEFAULT_MAX_RUNS:,})")
    p.add_argument("--dry-run", action="store_true", help="print the values of every axis "
                   "and what would run; run nothing")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_executor_flags(p: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--scheduler`` (read by :func:`executor_from_args`)."""
    p.add_argument("--workers", type=int, help="worker processes of the local pool (default: "
                   "the cores; 0 runs in this process); not with --scheduler")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this dask "
                   "distributed scheduler instead of a local pool (its workers set the "
                   "parallelism)")


def check_executor_args(args: argparse.Namespace) -> None:
    """One-line ParameterError for a bad ``--workers``, a malformed ``--scheduler`` address
    or both given; checks only (call it before any work)."""
    from .engine import check_workers
    from .executors import check_scheduler_address

    check_workers(args.workers)
    if args.scheduler is None:
        return
    check_scheduler_address(args.scheduler)
    if args.workers is not None:
        raise ParameterError("--workers sets the local pool; with --scheduler the cluster's "
                             "workers run the sweep: give one of them")


def executor_from_args(args: argparse.Namespace):
    """(workers, client) from ``--workers`` / ``--scheduler`` (:func:`check_executor_args`
    first): a dask client connected to the scheduler, or None and the local pool's worker
    count. Call it after every other input check: it connects."""
    check_executor_args(args)
    if args.scheduler is None:
        return args.workers, None
    from .executors import connect

    return None, connect(args.scheduler)


def register(sub, help_text: str) -> None:
    """Add this subcommand's parser to ``sub`` (help_text: its line in ``stokesfil --help``)."""
    p = sub.add_parser(
        "sweep", help=help_text,
        description="Compute every run of a grid that the store lacks, each written in its own "
        "transaction as it finishes (kill and rerun to resume). Lists are comma-separated, "
        "ranges start:stop:step with stop included. Subcommands: show, plot, merge, kinds.")
    p.__class__ = OneLineParser  # one-line errors for this subcommand's tree
    p.add_argument("--kind", default="filament-pair", help="run kind (default filament-pair; "
                   "`stokesfil sweep kinds` lists them)")
    add_param_flags(p.add_argument_group("parameters of the run kinds (values, lists or "
                                         "ranges)"), _kind_flags().values())
    add_sweep_flags(p, "Monte Carlo draws of the kind's drawn parameter per combination of "
                    "the others (pairs: dphi0 ~ U(-0.5, 0.5))")
    p.set_defaults(handler=cmd_sweep)
    ssub = p.add_subparsers(dest="sweep_command", required=False, parser_class=OneLineParser)
    show = ssub.add_parser("show", help="print the rows of a store")
    show.add_argument("store_path", metavar="STORE")
    show.add_argument("--format", choices=("table", "csv", "json"), default="table")
    show.add_argument("--kind", dest="show_kind", help="only rows of this kind")
    show.set_defaults(handler=cmd_show)
    plot = ssub.add_parser("plot", help="draw the figures of a store (or of several)")
    plot.add_argument("store_path", metavar="STORE", nargs="+",
                      help="one store, or several whose rows are drawn together")
    plot.add_argument("--out", default="sweep-figures", help="output directory")
    plot.add_argument("--per-row", choices=PER_ROW_PARAMS, action="append", default=[],
                      metavar="PARAM",
                      help="combine rows that differ only in PARAM, chosen per M_b row (N: "
                           "a resolution converged per row); the figures state its values")
    plot.set_defaults(handler=cmd_plot)
    merge = ssub.add_parser(
        "merge", help="copy the runs of other stores into a store",
        description="Copy into STORE every run of each SOURCE that STORE lacks (a failed run "
        "in STORE is replaced by an ok run of the same point), row for row, one transaction "
        "per source: stores computed apart (other machines, other grids) become one. Refused "
        "while a sweep writes STORE.")
    merge.add_argument("store_path", metavar="STORE", help="the store to add to (created "
                       "when missing)")
    merge.add_argument("sources", metavar="SOURCE", nargs="+", help="stores to copy from")
    merge.set_defaults(handler=cmd_merge)
    kinds = ssub.add_parser("kinds", help="list the run kinds and their parameters")
    kinds.set_defaults(handler=cmd_kinds)


def _store_path(text: str | None) -> Path:
    if not text:
        raise ParameterError(f"--store is required: a path ending in {STORE_SUFFIX}")
    path = Path(text)
    if path.suffix != STORE_SUFFIX:
        raise ParameterError(f"--store must be a path ending in {STORE_SUFFIX}, got {text!r}")
    return path


def grid_from_args(args: argparse.Namespace):
    """The :class:`Grid` the flags describe (one-line ParameterError on a bad grid)."""
    from .grid import Grid
    from .kinds import get_kind

    kind = get_kind(args.kind)
    own = {p.name for p in kind.params}
    texts: dict[str, Any] = {}
    for key, value in vars(args).items():
        if key.startswith("kp_") and value is not None:
            name = key[3:]
            if name not in own:
                flag = "--" + name.replace("_", "-")
                raise ParameterError(f"{flag} is not a parameter of kind {kind.name} (its "
                                     f"parameters: {', '.join(sorted(own))})")
            texts[name] = value
    if args.mc < 0:
        raise ParameterError(f"--mc must be an integer >= 0, got {args.mc}")
    return Grid.from_strings(kind.name, texts, mc=args.mc, seed=args.seed)


def cmd_sweep(args: argparse.Namespace) -> int:
    from .engine import run_sweep
    from .store import Store, check_writable

    grid = grid_from_args(args)
    path = _store_path(args.store)
    check_executor_args(args)
    if args.max_runs < 1:
        raise ParameterError(f"--max-runs must be an integer >= 1, got {args.max_runs}")
    points = grid.points(args.max_runs)
    if args.dry_run:
        have = {}
        if path.exists():
            with Store(path, readonly=True) as store:
                have = store.statuses()
                note_bad_rows("sweep", store, "a sweep of a grid that holds it computes "
                              "it again")
        todo = sum(1 for p in points if p.key not in have)
        for line in grid.axis_lines():
            print(line)
        print(f"{len(points)} runs in the grid, {len(points) - todo} in {path}, {todo} to run")
        return 0
    check_writable(path)
    workers, client = executor_from_args(args)
    try:
        summary = run_sweep(points, path, client, workers=workers,
                            retry_failed=args.retry_failed, progress=not args.quiet)
    finally:
        if client is not None:
            client.close()
    return 0 if summary.failed == 0 else 1


def note_bad_rows(command: str, store, fate: str) -> None:
    """One stderr line per row the store's last read left out (:func:`.store.check_row`):
    its key, why, and ``fate`` (what the command does with it)."""
    for line in store.bad_row_lines():
        print(f"{command}: {line}; {fate}", file=sys.stderr)


def _open_readonly(text: str):
    from .store import Store

    return Store(_store_path(text), create=False, readonly=True)


def flat_row(row: dict[str, Any]) -> dict[str, Any]:
    """A row with params and results spread into columns (lists as one column each item)."""
    out = {"key": row["key"], "kind": row["kind"], "status": row["status"]}
    out.update(row["params"])
    for name, value in row["results"].items():
        out[name] = value
    for name in ("wall_seconds", "mc_seed", "mc_index", "error", "package_version",
                 "git_commit", "worker", "finished_at", "model_version"):
        out[name] = row[name]
    return out


def cmd_merge(args: argparse.Namespace) -> int:
    from .store import Store

    dest = _store_path(args.store_path)
    sources = [_open_readonly(text) for text in args.sources]  # every source checked first
    try:
        with Store(dest) as store:  # checks that dest can be written, and locks it
            for source in sources:
                c = store.merge(source)
                note_bad_rows("sweep merge", store, "replaced by the source's row if it has "
                              "a valid one, else kept (a sweep computes it again)")
                note_bad_rows("sweep merge", source, "not copied")
                bad = f", {c['bad']} bad rows not copied" if c["bad"] else ""
                print(f"sweep merge: {source.path}: {c['added']} added, "
                      f"{c['replaced_failed']} replacing failed runs, {c['present']} already "
                      f"in {dest}{bad}", file=sys.stderr)
            print(f"sweep merge: {dest} has {store.count()} rows", file=sys.stderr)
    finally:
        for source in sources:
            source.close()
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from .kinds import load_kinds

    with _open_readonly(args.store_path) as store:
        rows = store.rows(args.show_kind)
        note_bad_rows("sweep show", store, "not shown")
        if args.show_kind is not None and not rows:
            held = sorted({r["kind"] for r in store.rows()})
            print(f"sweep show: no rows of kind {args.show_kind} in {args.store_path}; it "
                  f"holds {', '.join(held) if held else 'no rows'}", file=sys.stderr)
            return 1
    if args.format == "json":
        json.dump(rows, sys.stdout, indent=1)
        print()
        return 0
    flat = [flat_row(r) for r in rows]
    if args.format == "csv":
        names: list[str] = list(dict.fromkeys(k for r in flat for k in r))
        writer = csv.DictWriter(sys.stdout, fieldnames=names, lineterminator="\n")
        writer.writeheader()
        writer.writerows(flat)
        return 0
    kinds = load_kinds()
    for kind_name in dict.fromkeys(r["kind"] for r in rows):
        sel = [r for r in flat if r["kind"] == kind_name]
        kind = kinds.get(kind_name)
        param_names = list(rows[0]["params"]) if kind is None else list(
            next(r["params"] for r in rows if r["kind"] == kind_name))
        varying = [n for n in param_names if len({json.dumps(r.get(n)) for r in sel}) > 1]
        fixed = {n: sel[0].get(n) for n in param_names if n not in varying}
        columns = [] if kind is None else [(c.name, c.fmt) for c in kind.columns]
        header = ["key", "status"] + varying + [c for c, _ in columns] + ["wall_s", "error"]
        table = [header]
        for r in sel:
            cells = [r["key"][:8], r["status"]] + [_fmt(r.get(n), ".6g") for n in varying]
            cells += [_fmt(r.get(c), f) for c, f in columns]
            cells += [_fmt(r.get("wall_seconds"), ".3g"), r.get("error") or ""]
            table.append(cells)
        print(f"# {kind_name}: {len(sel)} rows; fixed: "
              + ", ".join(f"{k}={v}" for k, v in fixed.items()))
        widths = [max(len(row[i]) for row in table) for i in range(len(header))]
        for row in table:
            print("  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)).rstrip())
    if not rows:
        print("# the store has no rows")
    return 0


def _fmt(value: Any, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool) or isinstance(value, str):
        return str(value)
    try:
        return format(value, fmt)
    except (TypeError, ValueError):
        return str(value)


#: parameters ``sweep plot --per-row`` may combine over
PER_ROW_PARAMS = ("N",)


def per_row(rows: list[dict[str, Any]], params: list[str]) -> list[dict[str, Any]]:
    """The rows with ``params`` moved from each row's params to its ``per_row`` field, so
    that rows differing only in them combine in the figures (which state the values)."""
    if not params:
        return rows
    return [{**r, "params": {k: v for k, v in r["params"].items() if k not in params},
             "per_row": {k: r["params"][k] for k in params if k in r["params"]}}
            for r in rows]


def cmd_plot(args: argparse.Namespace) -> int:
    from .kinds import load_kinds

    rows = []
    for path in args.store_path:
        with _open_readonly(path) as store:
            rows += store.rows()
            note_bad_rows("sweep plot", store, "not drawn")
    rows = per_row(rows, args.per_row)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, kind in load_kinds().items():
        if kind.figures is not None and any(r["kind"] == name for r in rows):
            written += kind.figures(rows, out)
    if not written:
        print("no figures: the store has no rows of a kind that draws any", file=sys.stderr)
        return 1
    for path in written:
        print(f"wrote {path}")
    return 0


def cmd_kinds(args: argparse.Namespace) -> int:
    from .kinds import load_kinds

    for kind in load_kinds().values():
        print(f"{kind.name}: {kind.summary}")
        for p in kind.params:
            rng = p.range_text() if p.type in (float, int) else (
                ", ".join(p.choices) if p.choices else "")
            default = _fmt(p.default, ".6g") if p.default is not None else "resolved"
            print(f"  {p.flag:<14} {p.type.__name__:<5} default {default:<10} {rng:<18} "
                  f"{p.help}")
        if kind.mc is not None:
            print(f"  --mc draws {kind.mc.param} ~ U({kind.mc.low:g}, {kind.mc.high:g})")
        print("  columns: " + ", ".join(c.name for c in kind.columns))
    return 0
