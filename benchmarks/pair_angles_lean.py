"""Did the pairs of a filament-pair sweep store stay near their beat plane, or lean? (issue
36 item 7a)

The sweep's rows carry Q, omega and the lag but not the shape, so this reruns every ok run
of the store with psi != 0 (psi = 0 runs the planar problem: y = 0 by construction)
exactly as the sweep ran it (``stokesfil.sweep.pair._integrate`` on the
row's stored, resolved parameters) and reads, per filament, over the free nodes:

- ``y_max_end``: max |y - y_base| (l) at t = T (the out-of-plane excursion from the
  filament's own base; 0 for a planar run);
- ``lean_end``: the angle (rad) of the base-to-tip chord out of the x-z plane at T,
  asin(|y_tip - y_base| / |tip - base|);
- ``tip_z_end``: the tip's height (l) at T;
- ``t_y_01``: the first sample time at which max |y - y_base| > 0.1 l (None: never);
- ``switches_late``: switch events of the filament in [T*, T], and ``last_switch``: the
  time of its last one (a filament that leaned over and stopped switching has few).

Writes a JSON next to the store and prints a markdown table::

    OPENBLAS_NUM_THREADS=1 python benchmarks/pair_angles_lean.py \\
        reports/carpets/pair_angles.sqlite --out reports/carpets/pair_angles_lean.json
"""

from __future__ import annotations

import argparse
import json
import math
import sqlite3
from pathlib import Path

import numpy as np

from stokesfil.sweep.pair import _integrate


def shape_facts(result, bases: np.ndarray, t_star: float) -> list[dict]:
    """The per-filament facts of the module docstring from a finished 3D run; bases (F, 3)
    the base nodes (l)."""
    n_filaments = bases.shape[0]
    samples = result.y.reshape(result.y.shape[0], n_filaments, -1, 3)
    end = result.y_end.reshape(n_filaments, -1, 3)
    facts = []
    for k in range(n_filaments):
        dy = np.abs(samples[:, k, :, 1] - bases[k, 1]).max(axis=1)
        over = np.nonzero(dy > 0.1)[0]
        chord = end[k, -1] - bases[k]
        mine = result.event_filament == k
        late = result.event_t[mine & (result.event_t >= t_star)]
        facts.append({
            "y_max_end": float(np.abs(end[k, :, 1] - bases[k, 1]).max()),
            "lean_end": float(math.asin(min(1.0, abs(chord[1]) / np.linalg.norm(chord)))),
            "tip_z_end": float(end[k, -1, 2]),
            "t_y_01": float(result.t[over[0]]) if over.size else None,
            "switches_late": int(late.size),
            "last_switch": float(result.event_t[mine][-1]) if mine.any() else None,
        })
    return facts


def cell(v, form: str = ".3g") -> str:
    return "-" if v is None else format(v, form)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("store")
    ap.add_argument("--out", required=True, help="the JSON to write")
    a = ap.parse_args()
    con = sqlite3.connect(f"file:{a.store}?mode=ro", uri=True)
    rows = con.execute("select key, params, status, error, results from runs where kind = "
                       "'filament-pair'").fetchall()
    con.close()
    rows.sort(key=lambda r: (json.loads(r[1]).get("psi", 0.0), json.loads(r[1])["Mb"],
                             json.loads(r[1])["dphi0"]))
    out = []
    print("| psi | M_b | dphi0 | status | Q | Q_q3 / Q_q4 | omega_1 / omega_2 | lag (locked) | "
          "dphi(T) | max abs(y - y_base) at T: fil 1 / 2 (l) | lean at T (rad) | "
          "tip z at T | first t with y > 0.1 | switches in [T*, T] |")
    print("|---" * 14 + "|")
    for key, text, status, error, res in rows:
        p = json.loads(text)
        psi = p.get("psi", 0.0)
        r = json.loads(res)
        head = f"| {psi:.4f} | {p['Mb']:g} | {p['dphi0']:g} | {status} |"
        if status != "ok":
            out.append({"key": key[:8], "psi": psi, "Mb": p["Mb"], "dphi0": p["dphi0"],
                        "status": status, "error": error})
            print(head + f" failed: {error} |" + " |" * 9, flush=True)
            continue
        if psi == 0.0:  # the planar problem: y = 0 by construction, nothing to rerun
            out.append({"key": key[:8], "psi": psi, "Mb": p["Mb"], "dphi0": p["dphi0"],
                        "status": status, "filaments": None, "note": "planar problem"})
            print(head + f" {cell(r['Q'], '.4f')} | {cell(r['Q_q3'], '.3f')} / "
                  f"{cell(r['Q_q4'], '.3f')} | {r['omega_1']:.3f} / {r['omega_2']:.3f} | "
                  f"{r['lag_mean']} ({r['lag_locked']}) | {r['dphi_end']:.3f} | "
                  "0 (planar problem) | 0 | - | - | - |", flush=True)
            continue
        result = _integrate(p, p["T"])
        scene = result.scene
        bases = np.array([[f.base_x, f.base_y, scene.base_height] for f in scene.filaments])
        facts = shape_facts(result, bases, p["Tstar"])
        out.append({"key": key[:8], "psi": psi, "Mb": p["Mb"], "dphi0": p["dphi0"],
                    "status": status, "filaments": facts,
                    "rerun_matches_store": result.event_t.size == r["n_switches"]})
        f1, f2 = facts
        lag = "-" if r["lag_mean"] is None else f"{r['lag_mean']:.4f} ({r['lag_locked']})"
        print(head + f" {cell(r['Q'], '.4f')} | {cell(r['Q_q3'], '.3f')} / "
              f"{cell(r['Q_q4'], '.3f')} | {r['omega_1']:.3f} / {r['omega_2']:.3f} | {lag} | "
              f"{r['dphi_end']:.3f} | {f1['y_max_end']:.3g} / {f2['y_max_end']:.3g} | "
              f"{f1['lean_end']:.3g} / {f2['lean_end']:.3g} | "
              f"{f1['tip_z_end']:.3g} / {f2['tip_z_end']:.3g} | "
              f"{cell(f1['t_y_01'])} / {cell(f2['t_y_01'])} | {f1['switches_late']} / "
              f"{f2['switches_late']} |", flush=True)
    Path(a.out).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
