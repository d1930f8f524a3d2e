"""Markdown formatting of numbers, tables and study results (one style for every report)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .result import StudyResult


def escape(text: str) -> str:
    """Pipes escaped for Markdown table cells."""
    return text.replace("|", "\\|")


def fmt(value: float | int | None, spec: str = ".3g", missing: str = "-") -> str:
    """A number with ``spec``; ``missing`` for None, "nan" for a non-finite float."""
    if value is None:
        return missing
    if isinstance(value, float) and not math.isfinite(value):
        return "nan"
    return format(value, spec)


def cell(value: Any) -> str:
    """Any JSON-able value as a compact table cell."""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, float | np.floating):
        v = float(value)
        if not math.isfinite(v):
            return "nan"
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.3e}"
        return f"{v:.6g}"
    if isinstance(value, list | tuple):
        return ", ".join(cell(v) for v in value)
    if isinstance(value, dict):
        return "; ".join(f"{k}={cell(v)}" for k, v in value.items())
    return escape(str(value))


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """A list of dicts as a Markdown table (columns: union of keys, first-seen order)."""
    columns: list[str] = []
    for row in rows:
        for key in row:
            if key not in columns:
                columns.append(key)
    lines = ["| " + " | ".join(escape(c) for c in columns) + " |",
             "|" + "---|" * len(columns)]
    for row in rows:
        lines.append("| " + " | ".join(cell(row.get(c, "")) for c in columns) + " |")
    return "\n".join(lines)


def data_sections(data: dict[str, Any], level: int = 4) -> list[str]:
    """Tables for list-of-dict entries, nested dicts of them recursed, scalars as bullets."""
    out: list[str] = []
    scalars = []
    for key, value in data.items():
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            out += [f"{'#' * level} {key}", "", markdown_table(value), ""]
        elif (isinstance(value, dict) and value
              and all(isinstance(v, list) and v and all(isinstance(x, dict) for x in v)
                      for v in value.values())):
            for sub, rows in value.items():
                out += [f"{'#' * level} {key}: {sub}", "", markdown_table(rows), ""]
        else:
            scalars.append(f"- {key}: {cell(value)}")
    if scalars:
        out = scalars + [""] + out
    return out


def status_cell(result: StudyResult) -> str:
    """The status as shown in tables: FAIL in bold, a FINDING in italics."""
    return {"FAIL": "**FAIL**", "FINDING": "*FINDING*"}.get(result.status, result.status)


def summary_table(results: list[StudyResult]) -> list[str]:
    """One row per result, linked to its section."""
    lines = ["| check | result | measured | criterion | summary | time (s) |",
             "|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| [{r.name}](#{r.name.lower()}) | {status_cell(r)} | {cell(r.measured)} "
                     f"| {escape(r.criterion)} | {escape(r.summary or '')} | {r.seconds:.1f} |")
    return lines


def result_section(result: StudyResult, figure_prefix: str = "", heading: bool = True) -> list[str]:
    """A result's section: verdict, details, body (or the data as tables), figures."""
    lines = [f"## {result.name}", ""] if heading else []
    if result.criterion:
        measured = ("not measured" if result.measured is None
                    else f"measured {cell(result.measured)}")
        lines += [f"**{result.status}**: {measured}; criterion: "
                  f"{result.criterion}.", ""]
    if result.details:
        lines += [result.details, ""]
    if result.body:
        lines += [result.body.rstrip("\n"), ""]
    for fig in result.figures:
        lines += [f"![{result.name}]({figure_prefix}{fig})", ""]
    if result.data and not result.body:
        lines += ["<details><summary>data</summary>", ""]
        lines += data_sections(result.data)
        lines += ["</details>", ""]
    return lines


def status_counts(results: list[StudyResult]) -> str:
    """E.g. ``"11 passed, 1 finding, 0 failed"``."""
    n = {s: sum(r.status == s for r in results) for s in ("PASS", "FINDING", "FAIL", "INFO")}
    parts = [f"{n['PASS']} passed"]
    if n["FINDING"]:
        parts.append(f"{n['FINDING']} finding{'s' if n['FINDING'] > 1 else ''}")
    parts.append(f"{n['FAIL']} failed")
    return ", ".join(parts)


def distinct(a: float | None, b: float | None, digits: int = 3,
             max_digits: int = 8) -> tuple[str, str]:
    """Two numbers with the fewest significant digits (at least ``digits``) that tell them
    apart, e.g. a bracket [lo, hi] 0.5 % wide: ("1.537e-05", "1.545e-05"), not 1.54e-05
    twice."""
    for d in range(digits, max_digits + 1):
        sa, sb = fmt(a, f".{d}g"), fmt(b, f".{d}g")
        if sa != sb or a == b:
            break
    return sa, sb
