"""What a pair at an angle psi to the beat plane selects, over the whole grid of issue 36
item 7a: d = 0.7, psi = 0, pi/4, pi/2, M_b = 0.6 .. 3, from dphi0 = 0.01, 0.49 and 8
random starts, at T = 20 and at >= 50 beats (the horizons of verification/defaults.toml).

Reads the sweep store the commands in reports/carpets/pair_angles_grid.md fill, and counts
per (horizon, psi, M_b) the outcomes of the starts by Q over [T*, T] (Q = +1 exactly
anti-phase, -1 exactly in phase):

- anti-phase: Q >= 0.9; in phase: Q <= -0.9; between: the rest;
- not measured: Q not measured (a filament stopped switching, as the lean mode of
  out_of_plane.md does, or too few beats in the window), with a failed run counted apart.

    python benchmarks/pair_angles_grid.py reports/carpets/pair_angles.sqlite \
        --out reports/carpets/pair_angles_grid.md
"""

from __future__ import annotations

import argparse
import collections
import math
import shutil
import tempfile
from pathlib import Path

from stokesfil.sweep import Store

D = 0.7
ANGLES = {0.0: "0", round(math.pi / 4, 6): "pi/4", round(math.pi / 2, 6): "pi/2"}
OUTCOMES = ("anti-phase", "in phase", "between", "not measured", "failed")
#: the random starts (--mc 8 --seed 1) and the two fixed ones
FIXED = (0.01, 0.49)


def outcome(row: dict) -> str:
    if row["status"] != "ok":
        return "failed"
    q = row["results"].get("Q")
    if q is None:
        return "not measured"
    if q >= 0.9:
        return "anti-phase"
    if q <= -0.9:
        return "in phase"
    return "between"


def read_rows(store: Path) -> list[dict]:
    """Every row of the store, read from a copy (a running sweep holds the store's lock)."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / store.name
        for suffix in ("", "-wal", "-shm"):
            src = Path(str(store) + suffix)
            if src.exists():
                shutil.copy(src, Path(str(copy) + suffix))
        with Store(copy) as db:
            return db.rows()


def tally(rows: list[dict]) -> dict:
    table: dict = collections.defaultdict(lambda: collections.Counter())
    qmin: dict = {}
    for row in rows:
        p = row["params"]
        if p.get("d") != D or p.get("N") != 20:
            continue
        psi = ANGLES.get(round(p.get("psi", 0.0), 6))
        if psi is None:
            continue
        horizon = "T = 20" if p["T"] == 20 else ">= 50 beats"
        key = (horizon, psi, p["Mb"])
        table[key][outcome(row)] += 1
        q = row["results"].get("Q") if row["status"] == "ok" else None
        if q is not None:
            qmin[key] = min(qmin.get(key, q), q)
    return {"table": table, "qmin": qmin}


def report(data: dict, store: Path) -> str:
    table, qmin = data["table"], data["qmin"]
    lines = ["# A pair at an angle to the beat plane: the whole grid (issue 36 item 7a)", "",
             f"Counted by `python benchmarks/pair_angles_grid.py {store}` from the sweep "
             "store; the commands that fill it are in the text above the tables of "
             "pair_angles_grid.md's reading (reports/carpets/README.md). Per cell: the "
             "starts (dphi0 = 0.01, 0.49 and 8 drawn uniformly in [-0.5, 0.5), seed 1) by "
             "their Q over [T*, T] = [0.75 T, T]: anti-phase (Q >= 0.9) / in phase "
             "(Q <= -0.9) / between / not measured (a filament stopped switching or too "
             "few beats) / failed; and the smallest Q measured.", ""]
    for horizon in ("T = 20", ">= 50 beats"):
        mbs = sorted({k[2] for k in table if k[0] == horizon})
        if not mbs:
            continue
        lines += [f"## {horizon}", "",
                  "| M_b | " + " | ".join(f"psi = {a}" for a in ANGLES.values()) + " |",
                  "|---|" + "---|" * len(ANGLES)]
        for mb in mbs:
            cells = []
            for a in ANGLES.values():
                c = table.get((horizon, a, mb))
                if not c:
                    cells.append("-")
                    continue
                counts = " / ".join(str(c[o]) for o in OUTCOMES)
                q = qmin.get((horizon, a, mb))
                cells.append(counts + (f" (Q min {q:.2f})" if q is not None else ""))
            lines.append(f"| {mb:g} | " + " | ".join(cells) + " |")
        lines.append("")
        totals = {a: collections.Counter() for a in ANGLES.values()}
        for (h, a, _), c in table.items():
            if h == horizon:
                totals[a].update(c)
        lines.append("Totals (" + " / ".join(OUTCOMES) + "): " + "; ".join(
            f"psi = {a}: " + " / ".join(str(totals[a][o]) for o in OUTCOMES)
            for a in ANGLES.values()) + ".")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("store", type=Path)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    text = report(tally(read_rows(args.store)), args.store)
    if args.out:
        args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
