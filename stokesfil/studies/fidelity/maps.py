"""The pair maps of two or more models compared cell by cell: the fidelity report's map section.

Input: the ``pair_summary.json`` that ``stokesfil sweep plot`` writes for each model's store
(cells of the main setting at the paper's T = 20, and each cell at its longest horizon).
Output: per horizon, the region of every cell that all models computed, the area of each
region per model (cells x the grid's cell area in (d, M_b)), the cells where the models
disagree, and the paper's statements per M_b band next to them.

The paper's map (its figure 8) is not digitized here, so the paper enters by its stated
bands (:data:`PAPER_BANDS`), not cell by cell.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

#: one letter per region (the paper's rule, :func:`stokesfil.sweep.figures.classify`)
LETTER = {"in-phase": "I", "anti-phase": "A", "bistable": "B", "unclassified": "."}
#: a cell of a map: at least this many Monte Carlo starts (figure 6 and 8 cells have 20)
MIN_DRAWS = 10
#: the paper's statements on the map (its section on the pair, figures 6 and 8), by M_b
#: band: (low, high, what the paper reports). Below the bistable band the paper gives no
#: number for the edge between its in-phase and anti-phase regions, so that is one band.
PAPER_BANDS = (
    (0.0, 2.1, "I, then A *", "in-phase at small M_b, anti-phase at intermediate M_b (* the "
     "paper gives no number for the edge between them)"),
    (2.1, 2.4, "B", "bistable"),
    (2.4, math.inf, "I", "in-phase, anti-phase unstable"),
)


def load_summary(plots: str | Path) -> dict[str, Any]:
    """The ``pair_summary.json`` of a ``stokesfil sweep plot`` directory."""
    return json.loads((Path(plots) / "pair_summary.json").read_text())


def latest_cells(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """Each cell at its longest horizon (the main one where no longer run exists)."""
    longer = {(c["Mb"], c["d"]): c for c in summary["longer_horizon_cells"]}
    return [longer.get((c["Mb"], c["d"]), c) for c in summary["cells"]]


def _map_cells(cells: list[dict[str, Any]]) -> dict[tuple[float, float], dict[str, Any]]:
    return {(round(c["Mb"], 6), round(c["d"], 6)): c for c in cells
            if c.get("mc_count", 0) >= MIN_DRAWS}


def main_t(summary: dict[str, Any]) -> float:
    """The main horizon T of a summary (the paper's 20 for the map stores)."""
    return float(summary["setting"]["T"])


def paper_band(mb: float) -> str:
    """What the paper reports at base moment ``mb``, short (:data:`PAPER_BANDS`)."""
    return next(short for low, high, short, _ in PAPER_BANDS if low <= mb < high)


def map_grid(keys: list[tuple[float, float]]) -> tuple[list[tuple[float, float]], float]:
    """The cells of ``keys`` that lie on a two-dimensional grid (a d mapped in at least two
    M_b rows, an M_b in at least two d columns: the figure-8 grid, not the extra d of the
    figure-6c-d row), and the area of one of its cells in (d, M_b) (0.1 x 0.2 on the
    paper's grid); ([], nan) when there is none."""
    rows = Counter(k[0] for k in keys)
    columns = Counter(k[1] for k in keys)
    grid = [k for k in keys if rows[k[0]] >= 2 and columns[k[1]] >= 2]
    if not grid:
        return [], math.nan

    def spacing(values):
        values = sorted(set(values))
        return min(b - a for a, b in zip(values[:-1], values[1:], strict=True))

    grid = [k for k in grid if sum(g[0] == k[0] for g in grid) >= 2
            and sum(g[1] == k[1] for g in grid) >= 2]
    if not grid:
        return [], math.nan
    return grid, spacing([k[1] for k in grid]) * spacing([k[0] for k in grid])


def compare(summaries: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Per horizon ("T = 20" and "longest"): the cells every model mapped, each model's
    region there, the region areas and the cells of disagreement. ``summaries``: model
    label -> pair summary, in the order of the report's columns."""
    out: dict[str, Any] = {"models": list(summaries), "horizons": {}}
    for horizon, pick in (("paper's T", lambda s: s["cells"]), ("longest", latest_cells)):
        per_model = {label: _map_cells(pick(s)) for label, s in summaries.items()}
        mapped = sorted(set.intersection(*(set(m) for m in per_model.values())))
        # at the longest horizon a cell is compared where every model reached the same T
        # (a store still computing a row's longer horizon has that cell at the main T)
        common = [k for k in mapped
                  if len({per_model[lb][k].get("T", main_t(s)) for lb, s in summaries.items()})
                  == 1]
        grid, area = map_grid(common)
        regions = {label: {k: per_model[label][k]["region"] for k in common}
                   for label in summaries}
        counts = {label: Counter(regions[label].values()) for label in summaries}
        areas = {label: {r: n * area for r, n in
                         Counter(regions[label][k] for k in grid).items()}
                 for label in summaries}
        differ = [k for k in common if len({regions[lb][k] for lb in summaries}) > 1]
        out["horizons"][horizon] = {"cells": common, "unequal_horizons": len(mapped) - len(common),
                                    "grid": grid, "cell_area": area,
                                    "regions": regions, "counts": counts, "areas": areas,
                                    "differ": differ}
    return out


def markdown(comparison: dict[str, Any], sources: dict[str, str]) -> list[str]:
    """The map section's lines. ``sources``: model label -> the summary's directory."""
    models = comparison["models"]
    letters = " / ".join(models)
    lines = ["## The pair maps, model by model", "",
             "Each model's map from its store (`stokesfil sweep plot` summaries: " +
             ", ".join(f"{m} `{sources[m]}`" for m in models) + "). A cell is one (M_b, d) "
             f"of at least {MIN_DRAWS} Monte Carlo starts, its region by the paper's rule (I "
             "in-phase, A anti-phase, B bistable, . unclassified); only the cells that every "
             "model mapped are compared. The paper's map is not digitized here: its column "
             "is what the paper states for the cell's M_b band. Rewritten with `stokesfil "
             "fidelity --report-only --maps " + " ".join(f"{m}={sources[m]}" for m in models)
             + "` (the study's table above is left as it was run).", ""]
    for horizon, h in comparison["horizons"].items():
        cells = h["cells"]
        title = ("At the paper's T = 20" if horizon == "paper's T" else
                 "At each cell's longest horizon (>= 50 beats of one filament)")
        lines += [f"### {title}", ""]
        if h.get("unequal_horizons"):
            lines += [f"{h['unequal_horizons']} cells mapped by every model are left out here: "
                      "their longest horizons differ between the models (a store has not "
                      "computed that row's longer horizon yet, or too few of the cell's runs "
                      "there ended to classify it).", ""]
        if not cells:
            lines += ["No cell is mapped by every model.", ""]
            continue
        ds = sorted({k[1] for k in cells})
        mbs = sorted({k[0] for k in cells}, reverse=True)
        lines += [f"Regions {letters} (rows M_b, columns d):", "",
                  "| M_b \\ d | " + " | ".join(f"{d:g}" for d in ds) + " | the paper |",
                  "|---" * (len(ds) + 2) + "|"]
        for mb in mbs:
            row = []
            for d in ds:
                k = (mb, d)
                row.append(" / ".join(LETTER[h["regions"][m][k]] for m in models)
                           if k in h["regions"][models[0]] else " ")
            lines.append(f"| {mb:g} | " + " | ".join(row) + f" | {paper_band(mb)} |")
        lines += ["", "The paper's column: " + "; ".join(
            f"{short}: {text}" for _, _, short, text in PAPER_BANDS) + ".", ""]
        grid = h["grid"]
        lines += [f"Cells per region ({len(cells)} cells) and, on the two-dimensional grid of "
                  f"them ({len(grid)} cells of {h['cell_area']:.3g} in (d, M_b)), the "
                  "region's area:", "",
                  "| model | " + " | ".join(LETTER) + " |", "|---" * (len(LETTER) + 1) + "|"]
        for m in models:
            n, a = h["counts"][m], h["areas"][m]
            total = h["cell_area"] * len(grid) if grid else math.nan
            lines.append(f"| {m} | " + " | ".join(
                f"{n.get(r, 0)} cells" + (f", area {a.get(r, 0.0):.2f} "
                                          f"({a.get(r, 0.0) / total:.0%})" if grid else "")
                for r in LETTER) + " |")
        lines += ["", f"Cells where the models disagree: {len(h['differ'])} of {len(cells)}" +
                  (": " + ", ".join(
                      f"(M_b {k[0]:g}, d {k[1]:g}: " + " / ".join(
                          h["regions"][m][k] for m in models) + ")" for k in h["differ"])
                   if h["differ"] else "") + ".", ""]
    return lines
