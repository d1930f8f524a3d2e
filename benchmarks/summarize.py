"""Render a pytest-benchmark JSON file as the markdown of reports/benchmarks.md.

    pytest benchmarks --benchmark-json=bench.json
    stokesfil bench scaling --out reports
    python benchmarks/summarize.py bench.json --scaling reports/scaling.json > reports/benchmarks.md
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

SKIP_INFO = {"calls_per_round", "min_seconds_per_call", "mean_seconds_per_call",
             "reference_omega", "omega"}


def _time(seconds: float) -> str:
    if seconds >= 1:
        return f"{seconds:.3f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.3f} ms"
    return f"{seconds * 1e6:.2f} us"


def _value(v) -> str:
    if isinstance(v, float):
        return "n/a" if not math.isfinite(v) else f"{v:.3g}"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def render(bench: dict, scaling: dict | None) -> str:
    m = bench.get("machine_info", {})
    sf = m.get("stokesfil", {})
    lines = [
        "# Benchmarks", "",
        "pytest-benchmark suite in `benchmarks/` (not collected by the default test run). "
        "Compiled functions are timed through a compiled loop of many calls (e.g. 1000 "
        "calls of `system_rhs` inside one numba function) and the round time is divided "
        "by the number of calls, so numba's per-call argument unboxing does not dominate; "
        "the per-call column is that quotient.", "",
        "Reproduce: `pytest benchmarks --benchmark-json=bench.json`, then "
        "`python benchmarks/summarize.py bench.json --scaling reports/scaling.json`.", "",
        f"Machine: {sf.get('cpu', m.get('cpu', {}).get('brand_raw', '?'))}, "
        f"{sf.get('cores', '?')} cores shared with other jobs (load average "
        f"{sf.get('load_average')}), Python {m.get('python_version')}, numpy "
        f"{sf.get('numpy')}, numba {sf.get('numba')}, scipy {sf.get('scipy')}; "
        f"run {bench.get('datetime', '?')}, commit "
        f"{bench.get('commit_info', {}).get('id', '?')[:10]}"
        f"{' (dirty tree)' if bench.get('commit_info', {}).get('dirty') else ''}.", "",
    ]
    groups: dict[str, list] = {}
    for b in bench["benchmarks"]:
        groups.setdefault(b.get("group") or "ungrouped", []).append(b)
    for group, items in groups.items():
        lines += [f"## {group}", "", "| benchmark | min per call | mean per call | rounds | "
                  "round min | extra |", "|---|---|---|---|---|---|"]
        for b in items:
            st = b["stats"]
            info = b.get("extra_info", {})
            calls = info.get("calls_per_round", 1)
            extra = "; ".join(f"{k}={_value(v)}" for k, v in info.items() if k not in SKIP_INFO)
            lines.append(f"| `{b['name']}` | {_time(st['min'] / calls)} | "
                         f"{_time(st['mean'] / calls)} | {st['rounds']} | {_time(st['min'])} "
                         f"| {extra} |")
        lines.append("")
    if scaling is not None:
        lines += ["## RHS scaling (`stokesfil bench scaling`)", "",
                  "One RHS evaluation against the number of nodes P (compiled loop); the "
                  "log-log slope over P >= 80 is the observed exponent (2 = the dense "
                  "O(P^2) mobility product). Figure: `scaling.png`.", "",
                  "| series | P | per RHS |", "|---|---|---|"]
        for name, pts in scaling["series"].items():
            for p in pts:
                lines.append(f"| {name} | {p['P']} | {_time(p['seconds'])} |")
        lines.append("")
        for name, slope in scaling["slope_P_ge_80"].items():
            lines.append(f"- {name}: slope {slope:.2f}")
        lines.append("")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("bench_json", help="file written by pytest --benchmark-json")
    p.add_argument("--scaling", help="scaling.json written by stokesfil bench scaling")
    args = p.parse_args(argv)
    bench = json.loads(Path(args.bench_json).read_text())
    scaling = json.loads(Path(args.scaling).read_text()) if args.scaling else None
    print(render(bench, scaling), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
