"""reports/fidelity.md from the study's results (:mod:`.study`): the table, then one paragraph
per mismatch with the preset that moves it most and by how much, all computed from the rows."""

from __future__ import annotations

import math
from typing import Any

from ...measured import format_measured, is_measured
from ...model import presets
from . import maps, n_cause
from .study import PAIRS, row_name


def _f(x: Any, fmt: str = ".3g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(x, fmt)


def _in_phase(q: float | None) -> bool:
    """Q measured and <= -0.5 (a Q not measured is not in phase)."""
    return is_measured(q) and q <= -0.5


def _pair_key(p: tuple[float, float, float]) -> str:
    return f"{p[0]:g},{p[1]:g},{p[2]:g}"


def _pair_cell(row: dict[str, Any]) -> str:
    if "error" in row:
        return "stopped: " + row["error"].split(":")[0][:60]
    return (f"Q {format_measured(row['Q'], '+.2f')}; {format_measured(row['omega1'], '.4g')} / "
            f"{format_measured(row['omega2'], '.4g')}")


def table(report: dict[str, Any]) -> list[str]:
    head = ["preset", "Sp(0.5)", "Sp(3)", "ratio", "waviness onset M_b", "Euler dt limit"]
    head += [f"pair ({_pair_key(p)}): Q; omega1 / omega2" for p in PAIRS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in report["rows"]:
        label = f"`{row_name(r)}`" + (f" (N = {r['N']})" if "N" in r else "")
        cells = [label, _f(r["Sp(0.5)"]), _f(r["Sp(3)"]), _f(r["Sp ratio"]),
                 _f(r["waviness onset"]), _f(r["euler dt limit"])]
        cells += [_pair_cell(p) for p in r["pairs"]]
        lines.append("| " + " | ".join(cells) + " |")
    paper = report["paper"]
    cells = ["paper", _f(paper["Sp(0.5)"]), _f(paper["Sp(3)"]), _f(paper["Sp ratio"]),
             f"{paper['waviness onset']:g}", paper["euler dt limit"]]
    cells += [paper["pairs"][_pair_key(p)] for p in PAIRS]
    lines.append("| " + " | ".join(cells) + " |")
    return lines


def _by_name(report: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {row_name(r): r for r in report["rows"]}


def _shift_paragraph(report, key: str, paper: float, what: str) -> str:
    rows = _by_name(report)
    lit = rows.get("literal")
    if lit is None or not math.isfinite(lit[key]):
        return f"{what}: no literal row in this run."
    parts = []
    for name, r in rows.items():
        if name == "literal" or not math.isfinite(r[key]):
            continue
        parts.append((abs(r[key] - paper), name, r[key]))
    text = (f"**{what}.** Literal {lit[key]:.3g}, paper {paper:.3g} "
            f"({lit[key] / paper - 1:+.0%}).")
    if parts:
        parts.sort()
        moves = "; ".join(f"`{n}` {v:.3g} ({v - lit[key]:+.3g})" for _, n, v in parts)
        best = parts[0]
        text += (f" Readings: {moves}. Closest to the paper: `{best[1]}` "
                 f"({best[2] / paper - 1:+.0%} from it).")
    return text


def _pair_paragraph(report) -> str:
    rows = _by_name(report)
    lines = []
    high = [i for i, p in enumerate(PAIRS) if p[0] == 3.0]
    for i in high:
        p = PAIRS[i]
        cells = []
        for name, r in rows.items():
            pr = r["pairs"][i]
            if "error" in pr:
                cells.append(f"`{name}` stopped")
            else:
                settle = pr.get("in-phase from t")
                cells.append(f"`{name}` Q = {format_measured(pr['Q'], '+.2f')}"
                             + (f" (in phase from t = {settle:.2f})" if settle is not None
                                else ""))
        lines.append(f"(M_b, d, dphi0) = ({_pair_key(p)}): " + ", ".join(cells) + ".")
    in_phase = [n for n, r in rows.items()
                if all("error" not in r["pairs"][i] and _in_phase(r["pairs"][i]["Q"])
                       for i in high)]
    verdict = (f"Readings that reproduce the paper's in-phase pair at M_b = 3: "
               f"{', '.join(f'`{n}`' for n in in_phase)}." if in_phase else
               "No reading in this table reproduces the paper's in-phase pair at M_b = 3: "
               "every row ends anti-phase (Q > 0.5) or stops.")
    return ("**Pair at M_b = 3, d = 0.7 (paper: in phase, anti-phase unstable).** "
            + " ".join(lines) + " " + verdict)


def markdown(report: dict[str, Any], command: str,
             compared: tuple[dict, dict] | None = None) -> str:
    """The report. ``compared``: (comparison, sources) of :mod:`.maps` for its map section
    (``stokesfil fidelity --maps``)."""
    paper = report["paper"]
    out = [
        "# Fidelity: where the readings of the paper move the results",
        "",
        f"Regenerate: `{command}` ({report['wall_seconds']:.0f} s on this machine, load "
        f"{report['load']}). Each row is a preset of `stokesfil presets` (docs: "
        "`stokesfil presets --long`). Sp uses omega in radians per T; waviness onset is the "
        "M_b at which the curvature changes sign in at least half of the late beat; the "
        "Euler dt limit is the spectral estimate (decaying eigenvalues of the frozen-mobility "
        "RHS Jacobian, minimum over the straight start and 12 states of the late M_b = 1 "
        "beat); pairs run to T = 20 with Q over [15, 20] and omega in cycles per T. "
        f"Single-filament M_b grid: {report['grid']}. Integrator: the preset's "
        "(`euler-paper-step`: forward Euler, dt = 2e-5, step-end switching), else ros34pw2, "
        "at rtol 1e-8 for the single filament and its default tolerance for the pairs.",
        "",
        *table(report),
        "",
        "## Mismatches and the readings that move them",
        "",
        _shift_paragraph(report, "Sp(0.5)", paper["Sp(0.5)"], "Sp(0.5)"),
        "",
        _shift_paragraph(report, "Sp(3)", paper["Sp(3)"], "Sp(3)"),
        "",
        _shift_paragraph(report, "Sp ratio", paper["Sp ratio"], "Sp(3)/Sp(0.5)"),
        "",
        _shift_paragraph(report, "waviness onset", paper["waviness onset"], "Waviness onset"),
        "",
        _pair_paragraph(report),
        "",
        _euler_paragraph(report),
        "",
    ]
    if "waviness_tolerance" in report:
        w = report["waviness_tolerance"]
        keys = [k for k in w if k != "M_b"]
        out += [f"**Waviness and the tolerance.** The single-filament runs of the table use "
                f"{keys[-1]}: at M_b = {w['M_b']:g} (literal) the fraction of the late beat "
                f"with a curvature sign change is {w[keys[0]]:.3f} with the "
                f"{keys[0]} and {w[keys[1]]:.3f} with {keys[1]}: the count (sign changes of "
                "the joint angle above 1e-6 rad) sees the integration error of a loose "
                "tolerance, which moves the onset towards lower M_b.", ""]
    if "waviness_methods" in report:
        wm = report["waviness_methods"]
        out += ["The same fraction near the onset per method (literal; the table's runs use "
                "the first row's setting, not the package default, whose Newton iteration "
                "stops at 1 % of its error test and leaves the count unconverged at rtol "
                "1e-8):", "",
                "| method | " + " | ".join(f"M_b = {m:g}" for m in wm["M_b"]) + " |",
                "|---|" + "---|" * len(wm["M_b"])]
        out += [f"| {r['method']} rtol {r['rtol']:g} | "
                + " | ".join(f"{f:.3f}" for f in r["fractions"]) + " |" for r in wm["rows"]]
        out += [""]
    if "n_cause" in report:
        out += ["## Why omega does not converge in N at fixed eps", "",
                _n_cause_paragraph(report["n_cause"]), "", *n_cause_section(report["n_cause"]),
                "Command: `stokesfil fidelity` (this section: "
                "`stokesfil.studies.fidelity.n_cause.n_cause_table()`).", ""]
    if "convergence" in report:
        out += ["## omega against N at fixed eps: literal, `chord-switch` and `convergent`", "",
                *convergence_section(report["convergence"]), "",
                _convergence_paragraph(report["convergence"]), ""]
    if "resistance" in report:
        rows = report["resistance"]
        out += ["## Why `convergent` still drifts: the rigid-rotation resistance", "",
                "R = v^T M^{-1} v, the torque about the base that turns the straight "
                f"filament (tilt {n_cause.RESISTANCE_TILT:g} rad, eps = "
                f"{n_cause.FIXED_EPS:g}) "
                "rigidly at unit rate (v_i = e2 x r_i): the motor drives such a rotation, so "
                "omega follows 1 / R. The node forces that make a given velocity solve a "
                "discretized first-kind integral equation; at fixed eps R does not settle as "
                "N grows.", "",
                "| N | eps/ds | R free space | R damped wall |", "|---|---|---|---|",
                *[f"| {r['N']} | {r['eps/ds']:g} | {r['R free space']:.4f} | "
                  f"{r['R damped wall']:.4f} |" for r in rows], "",
                "Command: `stokesfil.studies.fidelity.n_cause.resistance_table()`.", ""]
    out += STATIC_NOTES + [_default_paragraph(report), ""]
    if compared is not None:
        out += maps.markdown(*compared)
    out += ["## The presets", ""]
    for r in report["rows"]:
        name = r["preset"]
        p = presets.get(name)
        if "hydrodynamics" in r:
            out += [f"- `{row_name(r)}`: the `{name}` mechanics with the `{r['hydrodynamics']}` "
                    f"hydrodynamic model at N = {r['N']} (docs/model.md §9); its pairs run "
                    "with the package's default method for a pair."]
        else:
            out += [f"- `{name}`: {p.changes}. Reads: {p.source}."]
    out.append("")
    return "\n".join(out)


def _euler_paragraph(report) -> str:
    rows = _by_name(report)
    parts = [f"`{n}` {r['euler dt limit']:.3g}" for n, r in rows.items()]
    stable = [n for n, r in rows.items() if r["euler dt limit"] >= presets.PAPER_DT]
    return ("**Forward Euler at the paper's dt = 2e-5.** Spectral limits: " + ", ".join(parts)
            + ". Stable at 2e-5: " + (", ".join(f"`{n}`" for n in stable) or "none") + ". "
            "`euler-paper-step` runs its whole table with that integrator; a row that "
            "completes (no 'stopped' cell) confirms it.")


N_CAUSE_COLUMNS = ("N", "eps/ds", "omega", "min mobility eigenvalue x 8 pi eps",
                   "height of its largest node (l)", "max strain, s < eps",
                   "max strain, s > eps", "base angle amplitude (rad)",
                   "chord angle amplitude s = 0.1 (rad)", "chord angle amplitude s = 0.2 (rad)",
                   "base rate at start (rad/T)")


def n_cause_section(rows: list[dict[str, Any]]) -> list[str]:
    """The measurement table of :mod:`.n_cause` (wall and free space)."""
    out = []
    for wall in (True, False):
        sel = [r for r in rows if r["wall"] == wall]
        if not sel:
            continue
        out += [f"{'With the wall' if wall else 'Free space (no image system)'}:", "",
                "| " + " | ".join(N_CAUSE_COLUMNS) + " |", "|" + "---|" * len(N_CAUSE_COLUMNS)]
        for r in sel:
            out.append("| " + " | ".join(_f(r.get(c), ".4g") for c in N_CAUSE_COLUMNS) + " |")
        out.append("")
    return out


def convergence_section(series: list[dict[str, Any]]) -> list[str]:
    """omega against N for each discretization series, with successive differences and the
    observed orders log2(d_i / d_{i+1})."""
    ns = sorted({r["N"] for s in series for r in s["rows"]})
    out = ["| series | " + " | ".join(f"N = {n}" for n in ns)
           + " | differences | observed orders |", "|" + "---|" * (len(ns) + 3)]
    for s in series:
        omega = {r["N"]: r["omega"] for r in s["rows"]}
        out.append(f"| {s['label']} | " + " | ".join(_f(omega.get(n), ".5f") for n in ns)
                   + " | " + ", ".join(_f(d, ".2e") for d in s["differences"]) + " | "
                   + ", ".join(_f(p, ".2f") for p in s["orders"]) + " |")
    return out


def _n_cause_paragraph(rows: list[dict[str, Any]]) -> str:
    wall = [r for r in rows if r["wall"]]
    free = [r for r in rows if not r["wall"]]
    if not wall:
        return ""
    first, last = wall[0], wall[-1]
    key = "chord angle amplitude s = 0.1 (rad)"
    text = (f"M_b = 1, eps = {first['eps/ds'] / first['N']:g} fixed. With the wall omega goes "
            + " -> ".join(f"{r['omega']:.4f}" for r in wall) + " for N = "
            + ", ".join(str(r["N"]) for r in wall) + "; in free space "
            + " -> ".join(f"{r['omega']:.4f}" for r in free) + ". Two effects are measured. "
            f"(1) In both, the switch angle (the first segment's) reaches Theta = "
            f"{first['base angle amplitude (rad)']:.4f} at every N, but the chord from the base "
            f"to s = 0.1 reaches {first[key]:.4f} at N = {first['N']} and {last[key]:.4f} at "
            f"N = {last['N']}: as ds shrinks at fixed eps the first segment kinks away from "
            "the rest of the filament near the base, so the switch fires when the filament "
            "itself has turned less, and the beat gets shorter and faster. This does not need "
            "the wall (free-space rows). (2) With the wall only, once eps/ds reaches "
            f"{last['eps/ds']:g} the filament mobility is no longer positive definite (smallest "
            f"eigenvalue x 8 pi eps = {last['min mobility eigenvalue x 8 pi eps']:.2g}, its "
            f"eigenvector on a node at height {last['height of its largest node (l)']:.3g} l "
            "< eps) and the tension penalty no longer holds the segments within eps of the "
            f"base: max strain there {last['max strain, s < eps']:.3g} against "
            f"{free[-1]['max strain, s < eps'] if free else math.nan:.2g} in free space. "
            "The base rotation rate at the straight start (only the motor force M_b / ds on "
            "node 1 acts) grows as "
            + ", ".join(f"{r['base rate at start (rad/T)']:.0f}" for r in wall)
            + " rad/T (a fast transient: the first segment's response to the motor, not "
            "resolved at fixed eps either).")
    return text


def _convergence_paragraph(series: list[dict[str, Any]]) -> str:
    parts = []
    for s in series:
        d = s["differences"]
        verdict = ("converging" if s["orders"] and all(p > 0.5 for p in s["orders"])
                   else "not converging" if s["orders"] else "too few N for an order")
        parts.append(f"{s['label']}: successive differences "
                     + ", ".join(f"{x:.2e}" for x in d)
                     + (f", observed orders {', '.join(f'{p:.2f}' for p in s['orders'])}"
                        if s["orders"] else "") + f" ({verdict})")
    return "; ".join(parts) + "."


STATIC_NOTES = [
    "## Readings not in the table",
    "",
    "**`cortez-varela`: not implemented.** The paper's numerical section cites \"Cortez2015\" "
    "for the image distribution; the likely reference is R. Cortez and D. Varela, \"A "
    "general system of images for regularized Stokeslets and other elements near a plane "
    "wall\", J. Comput. Phys. 285 (2015). Its formulas could not be established here (no "
    "text of the paper or public implementation was available to check against), so no "
    "kernel was written from a guess. What is known: for the blob of docs/model.md §4 the "
    "Ainley et al. (2008) system (with the sign correction of Smith 2009) already vanishes "
    "exactly on the wall, is reciprocal and tends to Blake as O(eps^2); whether the "
    "general construction differs from it for this blob could not be checked. A different image "
    "system would matter if the base motor were imposed as a regularized point torque "
    "(rotlet) rather than as the force couple of docs/model.md §3.",
    "",
    "**Readings from the authors' earlier papers** (Guo, Nawroth, Ding & Kanso 2014; Guo & "
    "Kanso 2016): not found in the searchable sources; none added.",
    "",
]


def _default_paragraph(report) -> str:
    """Why the default stays literal, from the rows."""
    rows = _by_name(report)
    lit = rows.get("literal")
    if lit is None:
        return ""
    moves = []
    in_phase = [n for n, r in rows.items()
                if all("error" not in p and _in_phase(p["Q"])
                       for i, p in enumerate(r["pairs"]) if PAIRS[i][0] == 3.0)]
    for name, r in rows.items():
        if name == "literal":
            continue
        dsp = max(abs(r[k] / lit[k] - 1) for k in ("Sp(0.5)", "Sp(3)")
                  if math.isfinite(r[k]) and math.isfinite(lit[k])) if all(
            math.isfinite(r[k]) for k in ("Sp(0.5)", "Sp(3)")) else math.nan
        high = [p for i, p in enumerate(r["pairs"]) if PAIRS[i][0] == 3.0]
        qs = ", ".join(_f(p.get("Q"), "+.2f") for p in high)
        moves.append(f"`{name}` moves Sp by at most {dsp:.1%} and gives Q = {qs} at M_b = 3")
    return ("**Default.** It stays `literal`: " + "; ".join(moves) + " (literal: Q = "
            + ", ".join(_f(p.get("Q"), "+.2f") for i, p in enumerate(lit["pairs"])
                        if PAIRS[i][0] == 3.0)
            + "). " + (f"{', '.join(f'`{n}`' for n in in_phase)} reproduce(s) the paper's "
                       "in-phase pair at M_b = 3: see the pair paragraph before changing the "
                       "default." if in_phase else
                       "No reading reproduces the paper's in-phase pair at M_b = 3, so none "
                       "has the evidence to replace the model as docs/model.md states it")
            + "; `euler-paper-step` exists to run the paper's integrator, `chord-switch` to "
            "study N at fixed thickness.")
