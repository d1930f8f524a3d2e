"""``stokesfil study defaults``: check the default integrator settings on a validation set.

The set is data (``verification/defaults.toml``, shipped with the package): per scene size
(one filament, a pair) a sweep kind, a method and candidate tolerances (rtol = atol,
loosest first), and points spanning M_b at the paper's horizon T = 20 and at >= 50 beats.
Every point runs at every candidate rtol r and at the reference r / reference_factor, through
the sweep engine (a resumable SQLite store; the local pool or dask). A point meets the
criteria when each filament's omega is within ``omega_tolerance`` (relative) of the
reference's and, for pairs, |Q - Q_ref| <= ``q_tolerance``; a point whose omega or Q is not
measured in either run does not meet them. The chosen setting is the loosest candidate
that passes on every point and from which every tighter candidate passes too (a loose
candidate that passes by luck between failing ones is not chosen).

Writes ``defaults.json``, ``defaults.md`` and ``defaults.png`` (the worst omega error and
|dQ| of each candidate against the tolerances) to ``--out``, and says whether the built-in
default (:data:`stokesfil.integrators.result.DEFAULTS`) is the chosen one.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from ..integrators.result import DEFAULTS, SCENE_SIZES
from ..jsonio import write_json
from ..sweep.cli import add_executor_flags, check_executor_args, executor_from_args
from ..sweep.engine import run_sweep
from ..sweep.grid import Grid, Point
from ..sweep.store import Store, check_writable
from .engine import Provenance, ensure_writable_dir
from .verification.suite import find_suite_dir

SET_FILE = "defaults.toml"
DEFAULT_OUT = "stokesfil-defaults"


@dataclass(frozen=True)
class SizeSet:
    """The validation set of one scene size.

    size : "single" or "pair" (the key of ``DEFAULTS["scene_defaults"]``)
    kind : the sweep kind of its runs
    integrator : the method whose tolerance is chosen
    candidates : rtol = atol values, loosest first
    grids : {parameter: sweep value string} per horizon (M_b, T, T* and the fixed axes)
    """

    size: str
    kind: str
    integrator: str
    candidates: tuple[float, ...]
    grids: tuple[dict[str, str], ...]


@dataclass(frozen=True)
class ValidationSet:
    omega_tolerance: float
    q_tolerance: float
    reference_factor: float
    sizes: tuple[SizeSet, ...]
    source: str


def load_validation_set(path: str | Path | None = None, *, quick: bool = False,
                        sizes: tuple[str, ...] = SCENE_SIZES) -> ValidationSet:
    """The set of ``path`` (default: ``defaults.toml`` of the verification suite);
    ``quick``: only the first horizon, at the M_b of its [quick] table. ParameterError (one
    line) for a file that is missing or malformed."""
    file = Path(path) if path is not None else find_suite_dir() / SET_FILE
    try:
        with file.open("rb") as fh:
            data = tomllib.load(fh)
        criteria = data["criteria"]
        horizons = data["horizon"]
        out = []
        for size in sizes:
            table = data[size]
            fixed = {k: str(table[k]) for k in ("d", "dphi0") if k in table}
            chosen = horizons[:1] if quick else horizons
            grids = tuple({**fixed, "Mb": str(data["quick"]["Mb"]) if quick else str(h["Mb"]),
                           "T": str(h["T"]), "Tstar": str(h["Tstar"])} for h in chosen)
            candidates = tuple(float(c) for c in table["candidates"])
            if not candidates or list(candidates) != sorted(candidates, reverse=True):
                raise ValueError(f"[{size}] candidates must be given loosest first")
            out.append(SizeSet(size, str(table["kind"]), str(table["integrator"]),
                               candidates, grids))
        return ValidationSet(float(criteria["omega_tolerance"]), float(criteria["q_tolerance"]),
                             float(criteria["reference_factor"]), tuple(out), str(file))
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as exc:
        what = f"missing entry {exc}" if isinstance(exc, KeyError) else str(exc)
        raise ParameterError(f"validation set {file}: {what}") from None


def reference_rtol(rtol: float, factor: float) -> float:
    """The reference tolerance of a candidate, rounded to 3 significant digits (so that a
    candidate's reference and a tighter candidate share runs when they coincide)."""
    return float(f"{rtol / factor:.3g}")


def points_of(size_set: SizeSet, rtol: float) -> list[Point]:
    """The runs of one size's set at one rtol = atol."""
    points: list[Point] = []
    for grid_values in size_set.grids:
        texts = {**grid_values, "integrator": size_set.integrator, "rtol": str(rtol),
                 "atol": str(rtol)}
        points += Grid.from_strings(size_set.kind, texts).points()
    return points


def _point_id(params: dict[str, Any]) -> tuple:
    """What identifies a point of the set across tolerances: (M_b, d, dphi0, T), None
    where the kind has no such parameter (run parameters or a report's table entry)."""
    return tuple(params.get(k) for k in ("Mb", "d", "dphi0", "T"))


def _omegas(results: dict[str, Any]) -> list[float | None]:
    if "omega" in results:
        return [results.get("omega")]
    return [results.get("omega_1"), results.get("omega_2")]


def compare(run: dict[str, Any] | None, ref: dict[str, Any] | None, pair: bool,
            omega_tolerance: float, q_tolerance: float) -> dict[str, Any]:
    """One point (store rows of a run and of its reference at a tighter tolerance): its
    omega error (max over the filaments), |dQ| and whether it meets omega error <=
    omega_tolerance and (pairs) |dQ| <= q_tolerance; a run that failed or did not measure
    omega (or Q) does not. A point whose reference failed is excluded (``meets`` None): the
    model itself stops there (the tips of a close pair touch at every tolerance), so it says
    nothing about the tolerance."""
    out: dict[str, Any] = {"omega_error": None, "dq": None, "meets": False, "why": ""}
    if run is None or ref is None:
        out["why"] = "not run"
        return out
    if ref["status"] != "ok":  # the model stops there (filaments touch): no evidence
        out["meets"] = None
        out["why"] = f"excluded: the reference failed ({(ref['error'] or '').splitlines()[0]})"
        return out
    if run["status"] != "ok":
        out["why"] = f"run failed ({(run['error'] or '').splitlines()[0]})"
        return out
    errors = []
    for a, b in zip(_omegas(run["results"]), _omegas(ref["results"]), strict=True):
        if not a or not b:
            out["why"] = "omega not measured"
            return out
        errors.append(abs(a / b - 1.0))
    out["omega_error"] = max(errors)
    ok = out["omega_error"] <= omega_tolerance
    if pair:
        qa, qb = run["results"].get("Q"), ref["results"].get("Q")
        if qa is None or qb is None:
            out["why"] = "Q not measured"
            return out
        out["dq"] = abs(qa - qb)
        ok = ok and out["dq"] <= q_tolerance
    out["meets"] = ok
    if not ok:
        out["why"] = "omega" if out["omega_error"] > omega_tolerance else "Q"
    return out


def _worst(table: list[dict[str, Any]], key: str) -> float | None:
    return max((e[key] for e in table if e[key] is not None), default=None)


def evaluate(size_set: SizeSet, vset: ValidationSet,
             rows: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Per candidate: every point compared with its reference, the counts, the worst
    errors, the summed wall time of its runs; and the chosen candidate. ``rows``: the
    store's rows by run key (:meth:`Store.rows`)."""
    pair = size_set.size == "pair"
    by_candidate = []
    for rtol in size_set.candidates:
        ref_points = {_point_id(p.params): p for p in
                      points_of(size_set, reference_rtol(rtol, vset.reference_factor))}
        table, wall = [], 0.0
        for p in points_of(size_set, rtol):
            run = rows.get(p.key)
            ref = ref_points.get(_point_id(p.params))
            entry = compare(run, rows.get(ref.key) if ref else None, pair,
                            vset.omega_tolerance, vset.q_tolerance)
            wall += (run or {}).get("wall_seconds") or 0.0
            table.append({"Mb": p.params["Mb"], "d": p.params.get("d"),
                          "dphi0": p.params.get("dphi0"), "T": p.params["T"], **entry})
        by_candidate.append({
            "rtol": rtol, "reference_rtol": reference_rtol(rtol, vset.reference_factor),
            "points": sum(e["meets"] is not None for e in table),
            "meeting": sum(e["meets"] is True for e in table),
            "excluded": [e for e in table if e["meets"] is None],
            "worst_omega_error": _worst(table, "omega_error"),
            "worst_dq": _worst(table, "dq") if pair else None,
            "wall_seconds": wall, "misses": [e for e in table if e["meets"] is False],
            "table": table})
    chosen = None
    for k, entry in enumerate(by_candidate):  # loosest first
        if all(c["meeting"] == c["points"] for c in by_candidate[k:]):
            chosen = entry["rtol"]
            break
    builtin = DEFAULTS["scene_defaults"][size_set.size]
    return {"size": size_set.size, "kind": size_set.kind, "integrator": size_set.integrator,
            "candidates": by_candidate, "chosen_rtol": chosen,
            "builtin": {"integrator": builtin[0], "rtol": builtin[1]},
            "builtin_is_chosen": (chosen is not None and builtin[0] == size_set.integrator
                                  and math.isclose(builtin[1], chosen, rel_tol=1e-9))}


def study_points(vset: ValidationSet) -> list[Point]:
    """Every run of the set: each point at each candidate rtol and at its reference rtol,
    once each."""
    points: list[Point] = []
    for size_set in vset.sizes:
        for rtol in size_set.candidates:
            points += points_of(size_set, rtol)
            points += points_of(size_set, reference_rtol(rtol, vset.reference_factor))
    return list({p.key: p for p in points}.values())


def check_own_store(store: Path, vset: ValidationSet) -> None:
    """Refuse (one line) an existing store that holds runs which are not the defaults
    study's: the runs of this set or of the shipped set (every size, every horizon, which
    --quick and --size are subsets of). The study's runs are ordinary sweep runs, keyed by
    their parameters, so they are not keyed apart: a sweep store given as --store would
    silently gain them (and its ``sweep show``, ``plot`` and figures with it), while the
    study's own store stays shareable with what reads it (``--check`` of
    benchmarks/paper_maps_report.py)."""
    if not Path(store).exists():
        return
    with Store(store, readonly=True) as db:
        keys = set(db.statuses())
    if not keys:
        return
    own = {p.key for p in study_points(vset)}
    foreign = keys - own
    if foreign:
        own |= {p.key for p in study_points(load_validation_set())}
        foreign = keys - own
    if foreign:
        raise ParameterError(
            f"--store {store} holds {len(foreign)} of {len(keys)} runs that are not the "
            f"defaults study's (e.g. {sorted(foreign)[0]}): its runs would mix with them; give "
            f"the study's own store or a new file")


def run_defaults_study(vset: ValidationSet, store: Path, out: Path, *, client: Any = None,
                       workers: int | None = None, progress: bool = True,
                       command: str = "stokesfil study defaults") -> dict[str, Any]:
    """Compute what the store lacks, evaluate every size, write the report; returns it.
    The store must be the study's own (:func:`check_own_store`)."""
    check_own_store(store, vset)
    provenance = Provenance.start(command)
    unique = study_points(vset)
    run_sweep(unique, store, client, workers=workers, progress=progress)
    with Store(store, readonly=True) as db:
        rows = {r["key"]: r for r in db.rows()}
    sizes = [evaluate(s, vset, rows) for s in vset.sizes]
    # the runs may come from earlier invocations (a resumed store): their own record
    stored = [rows[p.key] for p in unique if p.key in rows]
    run_seconds = sum(r["wall_seconds"] or 0.0 for r in stored)
    finished = sorted(r["finished_at"] for r in stored)
    provenance.finish()
    report = {"title": "Validation of the default integrator settings",
              "provenance": provenance.as_dict(), "set": vset.source,
              "criteria": {"omega_tolerance": vset.omega_tolerance,
                           "q_tolerance": vset.q_tolerance,
                           "reference_factor": vset.reference_factor},
              "runs": len(unique), "run_seconds": run_seconds,
              "runs_finished": [finished[0], finished[-1]] if finished else None,
              "sizes": sizes}
    write_json(out / "defaults.json", report)
    (out / "defaults.md").write_text(markdown(report, vset, provenance))
    _figure(sizes, vset, out / "defaults.png")
    return report


def verdict_line(entry: dict[str, Any]) -> str:
    """One line per size: the chosen setting against the built-in default."""
    builtin = entry["builtin"]
    shown = f"{builtin['integrator']} rtol={builtin['rtol']:g}"
    if entry["chosen_rtol"] is None:
        return (f"{entry['size']}: no candidate rtol of {entry['integrator']} passes on every "
                f"point; the built-in default ({shown}) is not validated by this set")
    chosen = f"{entry['integrator']} rtol={entry['chosen_rtol']:g}"
    if entry["builtin_is_chosen"]:
        return f"{entry['size']}: the built-in default {shown} is the chosen setting"
    return f"{entry['size']}: the set chooses {chosen}; the built-in default is {shown}"


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.2e}"


def markdown(report: dict[str, Any], vset: ValidationSet, provenance: Provenance) -> str:
    c = report["criteria"]
    lines = [f"# {report['title']}", "", provenance.markdown(), "",
             f"Set: `{Path(vset.source).name}` ({report['runs']} runs, "
             f"{report['run_seconds']:.0f} s of run time summed over them"
             + (f", finished between {report['runs_finished'][0]} and "
                f"{report['runs_finished'][1]}" if report["runs_finished"] else "")
             + "; the wall time above is this invocation's). A point meets the "
             f"criteria when |omega / omega_ref - 1| <= {c['omega_tolerance']:g} for every "
             f"filament and, for pairs, |Q - Q_ref| <= {c['q_tolerance']:g}, against the "
             f"same point at rtol / {c['reference_factor']:g}; the chosen rtol is the "
             "loosest that passes on every point with every tighter candidate passing too.",
             ""]
    for entry in report["sizes"]:
        lines += [f"## {entry['size']} ({entry['kind']}, {entry['integrator']})", "",
                  f"**{verdict_line(entry)}.**", "",
                  "| rtol = atol | reference | points meeting | worst omega error | "
                  "worst \\|dQ\\| | wall time of its runs (s) |", "|---|---|---|---|---|---|"]
        for cand in entry["candidates"]:
            lines.append(f"| {cand['rtol']:g} | {cand['reference_rtol']:g} | "
                         f"{cand['meeting']} of {cand['points']} | "
                         f"{_fmt(cand['worst_omega_error'])} | {_fmt(cand['worst_dq'])} | "
                         f"{cand['wall_seconds']:.0f} |")
        lines.append("")
        excluded = {_point_id(e): e["why"]
                    for cand in entry["candidates"] for e in cand["excluded"]}
        for (mb, d, dphi0, t_end), why in excluded.items():
            where = ", ".join(f"{k} = {v:g}" for k, v in (("M_b", mb), ("d", d),
                                                        ("dphi0", dphi0), ("T", t_end))
                              if v is not None)
            lines.append(f"Not counted at some or all candidates: {where}: {why}.")
        if excluded:
            lines.append("")
        for cand in entry["candidates"]:
            if not cand["misses"]:
                continue
            lines += [f"Points that miss at rtol {cand['rtol']:g}:", "",
                      "| M_b | d | dphi0 | T | omega error | \\|dQ\\| | why |",
                      "|---|---|---|---|---|---|---|"]
            for m in cand["misses"]:
                lines.append("| " + " | ".join("-" if v is None else f"{v:g}"
                                               for v in _point_id(m))
                             + f" | {_fmt(m['omega_error'])} | {_fmt(m['dq'])} | {m['why']} |")
            lines.append("")
    return "\n".join(lines)


def _figure(sizes: list[dict[str, Any]], vset: ValidationSet, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(sizes), figsize=(5.2 * len(sizes), 3.8), squeeze=False)
    for ax, entry in zip(axes[0], sizes, strict=True):
        rtols = [c["rtol"] for c in entry["candidates"]]
        # omega errors just left of each candidate, |dQ| just right (they share an axis)
        for key, label, tol, marker, shift in (
                ("omega_error", "omega error", vset.omega_tolerance, "o", 0.88),
                ("dq", "|dQ| (0 not drawn)", vset.q_tolerance, "s", 1.14)):
            if entry["size"] != "pair" and key == "dq":
                continue
            for k, cand in enumerate(entry["candidates"]):
                values = [e[key] for e in cand["table"] if e[key] is not None]
                ax.scatter([cand["rtol"] * shift] * len(values), values, s=12, alpha=0.5,
                           marker=marker, color=f"C{0 if key == 'omega_error' else 1}",
                           label=label if k == 0 else None)
            ax.axhline(tol, color=f"C{0 if key == 'omega_error' else 1}", ls="--", lw=1)
        if entry["chosen_rtol"] is not None:
            ax.axvline(entry["chosen_rtol"], color="k", lw=1, ls=":", label="chosen")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(min(rtols) / 2, max(rtols) * 2)
        ax.set_xlabel("rtol = atol")
        ax.set_ylabel(f"error against rtol / {vset.reference_factor:g}")
        ax.set_title(f"{entry['size']}: {entry['integrator']}, every point of the set")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def register_study(ssub) -> None:
    """``stokesfil study defaults``: its parser, under ``stokesfil study``."""
    c = ssub.add_parser(
        "defaults", help="check the default integrator settings on the validation set",
        description="Run every point of the validation set (verification/defaults.toml: "
        "M_b 0.6 .. 3 at T = 20 and at >= 50 beats, pairs at d = 0.5 and 1.1 from near "
        "in-phase and near anti-phase) at each candidate rtol and at rtol / 100, through the "
        "sweep engine (a resumable store), and report the loosest rtol that meets omega error "
        "<= 1e-3 (and |dQ| <= 0.01 for pairs) on every point. Writes defaults.json, "
        "defaults.md and defaults.png to --out.")
    c.add_argument("--size", choices=(*SCENE_SIZES, "both"), default="both",
                   help="which scene size's default to check (default both)")
    c.add_argument("--set", dest="set_file", help="a validation set file (default the "
                   "suite's defaults.toml)")
    c.add_argument("--quick", action="store_true", help="two M_b at T = 20 only: a few "
                   "minutes, to try the study (it validates nothing)")
    c.add_argument("--store", help="SQLite store of the runs (default OUT/defaults.sqlite); "
                   "rerunning computes only what is missing")
    add_executor_flags(c)
    c.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default "
                   f"./{DEFAULT_OUT})")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(handler=_defaults)


def _defaults(args: argparse.Namespace) -> int:
    sizes = SCENE_SIZES if args.size == "both" else (args.size,)
    vset = load_validation_set(args.set_file, quick=args.quick, sizes=sizes)
    check_executor_args(args)
    out = ensure_writable_dir(args.out)
    store = Path(args.store) if args.store else out / "defaults.sqlite"
    check_writable(store)
    check_own_store(store, vset)  # before any work (run_defaults_study checks it too)
    workers, client = executor_from_args(args)
    command = ("stokesfil " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["study"]
               else "stokesfil study defaults")
    try:
        report = run_defaults_study(vset, store, out, client=client, workers=workers,
                                    progress=not args.quiet, command=command)
    finally:
        if client is not None:
            client.close()
    for entry in report["sizes"]:
        print(verdict_line(entry))
    print(f"wrote {out / 'defaults.json'}, {out / 'defaults.md'}, {out / 'defaults.png'}")
    return 0
