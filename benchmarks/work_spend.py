"""Where bdf and compiled CVODE spend their work between switch events (issue 35, item 6).

For one scene and each method at its own tolerance (rtol = atol; by default the cheapest
setting of the committed work-precision report that meets omega error <= 1e-3), this runs
T = 20 once *traced* and reports, per stretch between two switch events: steps, rejected
steps, RHS evaluations, Newton iterations, Jacobians, LU decompositions, the order of every
step (histogram) and the step sizes after each restart (how fast each ramps the step up
after an event). Then it times the ordinary, untraced runs (``--repeats`` interleaved
rounds, median and spread) and checks that the traced run took exactly the same steps and
events as the untraced one::

    nice -n 5 python benchmarks/work_spend.py --scene single --case single \\
        --method bdf=1e-6 --method cvode-compiled=3.16e-6 --out reports/work_spend

How the trace is taken, without touching the integrators: the package's own compiled loops
are called one step at a time. bdf: the driver's ``run_segment`` is wrapped so that each
call runs with ``chunk_steps = 1`` (one accepted step, its rejected tries and any switch
event it meets), and the wrapper reads the stats array and BDF's history (its order) around
each call. CVODE: the compiled loop of :mod:`stokesfil.integrators.cvode_compiled` is
wrapped the same way (``chunk_steps = 1``: one ``CVode(CV_ONE_STEP)`` call each), and the
wrapper reads CVODE's counters (``CVodeGet*``) around each call; CVODE zeroes them at each
``CVodeReInit`` (every event), when the loop has added them to its running totals, so
totals + live counters are exact. Newton iterations: bdf's are its RHS evaluations minus
its Jacobians (each Newton iteration is one RHS; forming A costs one more RHS, and A is
formed at every restart); CVODE's are ``CVodeGetNumNonlinSolvIters`` except for the step
that ends a stretch (at a root), whose counters the re-initialisation clears before they
can be read: there its RHS evaluations stand in (CVODE's analytic Jacobian costs no RHS,
so each Newton iteration is one RHS; the report counts where that equality held on the
other steps). CVODE's order of a step: ``CVodeGetLastOrder`` after it
(``CVodeGetCurrentOrder`` before it for the step at a root).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from stokesfil.cli import add_scene_arguments, build_scene
from stokesfil.errors import ParameterError
from stokesfil.integrators import cvode_compiled, driver, integrate, sundials
from stokesfil.integrators.base import (
    HIST_ORDER,
    HIST_VALID,
    JAC_EVALS,
    LU_DECOMPS,
    REJECTED,
    RHS_EVALS,
    STEPS,
)
from stokesfil.model.scene import scene_label
from stokesfil.studies.engine.provenance import Provenance

#: steps after a restart whose sizes are reported one by one
RAMP_STEPS = 12
#: the methods this traces (a native method's loop, and compiled CVODE's)
TRACEABLE = ("bdf", "cvode-compiled")
WORK_KEYS = ("steps", "rejected", "rhs", "newton", "jacobians", "lus")


class StepLog:
    """The per-step records of one traced run: arrays grown as the run goes."""

    def __init__(self) -> None:
        self.rows: list[tuple] = []  # (t_start, h, order, event, steps, rejected, rhs,
        #                                newton, jacobians, lus)

    def add(self, t_start: float, h: float, order: int, event: bool, work: tuple) -> None:
        self.rows.append((t_start, h, order, event) + tuple(int(w) for w in work))


def _bdf_tracer(log: StepLog):
    """A stand-in for driver.run_segment: the compiled loop, one accepted step per call."""
    real = driver.run_segment

    def traced(*args):
        args = list(args)
        method_work, stats, ev_count = args[2], args[12], args[27]
        args[11] = 1  # chunk_steps
        while True:
            hist = method_work.history
            order = int(hist[HIST_ORDER]) if hist[HIST_VALID] != 0.0 else 1
            before = stats.copy()
            events_before = int(ev_count[0])
            t_before = float(args[4])
            status, t, h_next, h_taken = real(*args)
            d = stats - before
            if d[STEPS] > 0:
                rhs = int(d[RHS_EVALS])
                jac = int(d[JAC_EVALS])
                event = int(ev_count[0]) > events_before
                # a located event counts the crossing step twice (driver docstring)
                log.add(t_before, float(h_taken), order, event,
                        (1, d[REJECTED], rhs, rhs - jac, jac, d[LU_DECOMPS]))
            args[4] = t
            args[7] = h_next
            if status != driver.CHUNK:
                return status, t, h_next, h_taken

    return traced


#: CVODE's counters the tracer follows step by step: those of the compiled loop, in its
#: order, but for the root-function evaluations
TRACED_COUNTERS = tuple(getter for _, getter in sundials.COUNTERS[:6])


def _cvode_getters() -> dict[str, Any]:
    """ctypes functions of CVODE's counters and order/step queries."""
    lib = sundials.cvode_library()
    out = {}
    for name, res in (*((getter, ctypes.c_long) for getter in TRACED_COUNTERS),
                      ("CVodeGetNumNonlinSolvIters", ctypes.c_long),
                      ("CVodeGetLastOrder", ctypes.c_int), ("CVodeGetCurrentOrder", ctypes.c_int),
                      ("CVodeGetLastStep", ctypes.c_double)):
        fn = getattr(lib, name)
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_size_t, ctypes.c_void_p]
        out[name] = (fn, res)
    return out


def _cvode_tracer(log: StepLog, nni_check: list[int]):
    """A stand-in for cvode_compiled's compiled loop (``_run``): one CVODE step per call."""
    real_run = cvode_compiled._run
    getters = _cvode_getters()

    def get(mem, name):
        fn, res = getters[name]
        box = res(0)
        fn(mem, ctypes.addressof(box))
        return box.value

    def live(mem) -> np.ndarray:
        return np.array([get(mem, getter) for getter in TRACED_COUNTERS])

    def traced(*args):
        args = list(args)
        mem, state, ev_count, counters = args[1], args[8], args[22], args[23]
        args[14] = 1  # chunk_steps
        while True:
            cum_before = counters[:6] + live(mem)
            nni_before = get(mem, "CVodeGetNumNonlinSolvIters")
            order_before = get(mem, "CVodeGetCurrentOrder")
            events_before = int(ev_count[0])
            t_before = float(state[0])
            code = real_run(*args)
            d = counters[:6] + live(mem) - cum_before
            if d[0] > 0:
                event = int(ev_count[0]) > events_before
                if event:  # counters cleared by CVodeReInit: the RHS count stands in
                    newton = int(d[1])
                    order = order_before
                    h = float(state[0]) - t_before
                else:
                    newton = get(mem, "CVodeGetNumNonlinSolvIters") - nni_before
                    nni_check[0] += 1
                    nni_check[1] += int(newton == d[1])
                    order = get(mem, "CVodeGetLastOrder")
                    h = get(mem, "CVodeGetLastStep")
                log.add(t_before, h, order, event,
                        (d[0], d[4] + d[5], d[1], newton, d[2], d[3]))
            if code != cvode_compiled.CHUNK:
                return code

    traced.compile = real_run.compile  # cvode_compiled compiles the loop before timing
    return traced


def traced_run(scene, method: str, rtol: float, t_end: float, sample_dt: float
               ) -> tuple[Any, StepLog, list[int]]:
    """One run of method with its loop traced step by step; (result, log, [steps whose
    NNI could be checked, of them with NNI == RHS]) (the last for CVODE only)."""
    log = StepLog()
    nni_check = [0, 0]
    name = method if isinstance(method, str) else method.info.name
    if name == "bdf":
        saved = driver.run_segment
        driver.run_segment = _bdf_tracer(log)
        try:
            result = integrate(scene, method, t_end, rtol=rtol, atol=rtol, sample_dt=sample_dt)
        finally:
            driver.run_segment = saved
    elif name == "cvode-compiled":
        saved = cvode_compiled._run
        cvode_compiled._run = _cvode_tracer(log, nni_check)
        try:
            result = integrate(scene, method, t_end, rtol=rtol, atol=rtol, sample_dt=sample_dt)
        finally:
            cvode_compiled._run = saved
    else:
        raise ParameterError(f"--method must name one of {', '.join(TRACEABLE)}, got "
                             f"{method!r}")
    return result, log, nni_check


def stretches(log: StepLog) -> list[np.ndarray]:
    """The log's rows split after every step that met an event (the last stretch ends at
    T); each a (k, 10) array."""
    rows = np.array(log.rows, dtype=float)
    ends = np.flatnonzero(rows[:, 3] != 0.0)
    out, start = [], 0
    for e in ends:
        out.append(rows[start:e + 1])
        start = e + 1
    if start < rows.shape[0]:
        out.append(rows[start:])
    return out


def summarize(log: StepLog, max_order: int) -> dict[str, Any]:
    """Totals, per-stretch medians, order histogram and the step-size ramp of one log."""
    rows = np.array(log.rows, dtype=float)
    parts = stretches(log)
    # the first stretch starts at t = 0, the last ends at T: only full stretches between two
    # events are in the per-stretch figures
    inner = parts[1:-1] if rows[-1, 3] == 0.0 else parts[1:]
    per = {key: [float(p[:, 4 + i].sum()) for p in inner] for i, key in enumerate(WORK_KEYS)}
    durations = [float(p[-1, 0] + p[-1, 1] - p[0, 0]) for p in inner]
    orders = rows[:, 2].astype(int)
    hist = {int(q): int((orders == q).sum()) for q in range(1, max_order + 1)}
    ramp = []
    for k in range(RAMP_STEPS):
        hs = [p[k, 1] for p in inner if p.shape[0] > k + 1]
        qs = [p[k, 2] for p in inner if p.shape[0] > k + 1]
        news = [p[k, 7] for p in inner if p.shape[0] > k + 1]
        ramp.append({"step": k + 1, "h_median": float(np.median(hs)) if hs else None,
                     "order_median": float(np.median(qs)) if qs else None,
                     "newton_mean": float(np.mean(news)) if news else None})
    # time and work until the step first reaches half the stretch's median step
    to_half = []
    for p in inner:
        med = float(np.median(p[:, 1]))
        k = int(np.argmax(p[:, 1] >= 0.5 * med))
        to_half.append({"steps": k, "time_fraction": float((p[k, 0] - p[0, 0])
                                                         / max(p[-1, 0] + p[-1, 1] - p[0, 0],
                                                               1e-300))})
    # Jacobians formed inside a stretch (not at its first step, the restart): the steps
    # that formed one, the Newton iterations they took and the steps since the one before
    reform_steps, reform_newton, reform_age = 0, 0, []
    for p in inner:
        formed = np.flatnonzero(p[:, 8] > 0)
        later = formed[formed > 0]
        reform_steps += int(later.size)
        reform_newton += int(p[later, 7].sum())
        reform_age += list(np.diff(formed))
    order_per_stretch = [float(np.mean(p[:, 2])) for p in inner]
    max_order_reached = [int(p[:, 2].max()) for p in inner]
    totals = {key: int(rows[:, 4 + i].sum()) for i, key in enumerate(WORK_KEYS)}
    # Newton iterations per accepted step (its rejected tries included), 1 .. 7+
    newton = np.minimum(rows[:, 7].astype(int), 7)
    newton_hist = {int(k): int((newton == k).sum()) for k in range(0, 8)}
    # work of the steps at each order (Newton iterations and LUs per step)
    by_order = {}
    for q in range(1, max_order + 1):
        sel = orders == q
        if sel.any():
            by_order[q] = {"steps": int(sel.sum()), "newton_per_step": float(rows[sel, 7].mean()),
                           "lus_per_step": float(rows[sel, 9].mean()),
                           "jacobians_per_step": float(rows[sel, 8].mean()),
                           "rejected_per_step": float(rows[sel, 5].mean()),
                           "h_median": float(np.median(rows[sel, 1]))}
    return {
        "totals": totals, "events": int((rows[:, 3] != 0).sum()), "stretches": len(inner),
        "per_stretch_median": {k: float(np.median(v)) for k, v in per.items()},
        "per_stretch_mean": {k: float(np.mean(v)) for k, v in per.items()},
        "stretch_duration_median": float(np.median(durations)),
        "order_histogram": hist, "mean_order_median": float(np.median(order_per_stretch)),
        "max_order_reached_histogram": {int(q): int(sum(m == q for m in max_order_reached))
                                        for q in range(1, max_order + 1)},
        "ramp": ramp, "newton_histogram": newton_hist, "by_order": by_order,
        "reforms": {"steps": reform_steps, "newton": reform_newton,
                    "newton_in_stretches": int(sum(p[:, 7].sum() for p in inner)),
                    "steps_in_stretches": int(sum(p.shape[0] for p in inner)),
                    "age_median": float(np.median(reform_age)) if reform_age else None},
        "steps_to_half_median_h": float(np.median([x["steps"] for x in to_half])),
        "time_fraction_to_half_median_h": float(np.median([x["time_fraction"]
                                                           for x in to_half])),
        "first_step_median": float(np.median([p[0, 1] for p in inner])),
        "step_median": float(np.median(np.concatenate([p[:, 1] for p in inner]))),
        "newton_per_step": totals["newton"] / max(totals["steps"], 1),
        "steps_per_jacobian": totals["steps"] / max(totals["jacobians"], 1),
        "steps_per_lu": totals["steps"] / max(totals["lus"], 1),
    }


def omega_of(result, window_start: float) -> list[float]:
    from stokesfil.observables import frequency

    return [float(frequency(result, k, window_start)) for k in range(result.scene.n_filaments)]


def markdown(report: dict[str, Any]) -> str:
    prov = report["provenance"]
    lines = [f"# Work spend per stretch between switches: {report['case']}", "",
             f"Generated by `{prov['command']}` at commit `{(prov['commit'] or '?')[:12]}`, "
             f"{prov['started']}; CPU {prov['cpu']} (compiled for {prov['cpu_target']}), "
             f"{prov['cores']} cores, load average {prov['load_start']} at start and "
             f"{prov['load_end']} at end.", "",
             f"Scene: {report['scene']}. T = {report['T']:g}, omega window "
             f"[{report['Tstar']:g}, {report['T']:g}].", "",
             "Per stretch = between two switch events (the first stretch from t = 0 and the "
             "last, to T, left out). Steps: every step once (bdf's own stats count the "
             "step of a located event twice). Newton iterations: see "
             "benchmarks/work_spend.py. "
             "Times: the untraced runs, median of the interleaved rounds (spread = max - "
             "min); the traced run took the same steps and events as the untraced one "
             "where 'same' says yes.", ""]
    methods = report["methods"]
    lines += ["| method | rtol | omega | wall s (median) | spread s | steps | rejected | RHS "
              "| Newton | Jacobians | LUs | events | same |", "|" + "---|" * 13]
    for m in methods:
        t = m["summary"]["totals"]
        omega = ", ".join(f"{w:.6f}" for w in m["omega"])
        lines.append(f"| {m['method']} | {m['rtol']:.3g} | {omega} | {m['wall_median']:.3f} | "
                     f"{m['wall_spread']:.3f} | {t['steps']} | "
                     f"{t['rejected']} | {t['rhs']} | {t['newton']} | {t['jacobians']} | "
                     f"{t['lus']} | {m['summary']['events']} | "
                     f"{'yes' if m['same_as_untraced'] else 'NO'} |")
    lines += ["", "### Per stretch (median over stretches; mean in brackets)", "",
              "| method | stretches | duration (T) | steps | rejected | RHS | Newton | "
              "Jacobians | LUs | Newton/step | steps/Jacobian | steps/LU |", "|" + "---|" * 12]
    for m in methods:
        s = m["summary"]
        med, mean = s["per_stretch_median"], s["per_stretch_mean"]
        cells = " | ".join(f"{med[k]:.0f} ({mean[k]:.1f})" for k in WORK_KEYS)
        lines.append(f"| {m['method']} | {s['stretches']} | {s['stretch_duration_median']:.4f} "
                     f"| {cells} | {s['newton_per_step']:.2f} | {s['steps_per_jacobian']:.1f} "
                     f"| {s['steps_per_lu']:.1f} |")
    lines += ["", "### Order", "", "| method | steps at order 1 | 2 | 3 | 4 | 5 | median of the "
              "stretch's mean order | stretches whose highest order is 1 / 2 / 3 / 4 / 5 |",
              "|" + "---|" * 8]
    for m in methods:
        s = m["summary"]
        h = s["order_histogram"]
        mx = s["max_order_reached_histogram"]
        lines.append(f"| {m['method']} | " + " | ".join(str(h.get(q, h.get(str(q), 0)))
                                                        for q in range(1, 6))
                     + f" | {s['mean_order_median']:.2f} | "
                     + " / ".join(str(mx.get(q, mx.get(str(q), 0))) for q in range(1, 6)) + " |")
    lines += ["", "### Ramp-up after a restart (median over stretches of the k-th step)", "",
              "| k | " + " | ".join(f"{m['method']} h | order | Newton" for m in methods) + " |",
              "|---|" + "---|---|---|" * len(methods)]
    for k in range(RAMP_STEPS):
        cells = []
        for m in methods:
            r = m["summary"]["ramp"][k]
            cells.append(f"{r['h_median']:.3g} | {r['order_median']:.0f} | "
                         f"{r['newton_mean']:.2f}" if r["h_median"] is not None else "- | - | -")
        lines.append(f"| {k + 1} | " + " | ".join(cells) + " |")
    lines += ["", "| method | first step after an event (median) | median step | steps until h "
              ">= half the stretch's median h | fraction of the stretch's time by then |",
              "|---|---|---|---|---|"]
    for m in methods:
        s = m["summary"]
        lines.append(f"| {m['method']} | {s['first_step_median']:.3g} | {s['step_median']:.3g} "
                     f"| {s['steps_to_half_median_h']:.0f} | "
                     f"{s['time_fraction_to_half_median_h']:.3f} |")
    lines += ["", "### Newton iterations per accepted step (its rejected tries included)", "",
              "| method | 0 | 1 | 2 | 3 | 4 | 5 | 6 | 7+ |", "|" + "---|" * 9]
    for m in methods:
        h = m["summary"]["newton_histogram"]
        lines.append(f"| {m['method']} | " + " | ".join(str(h.get(k, h.get(str(k), 0)))
                                                        for k in range(8)) + " |")
    lines += ["", "### Jacobians formed inside a stretch (after its first step)", "",
              "| method | steps that formed one | of the stretches' steps | Newton iterations "
              "of those steps | of the stretches' Newton iterations | steps since the one "
              "before (median) |", "|---|---|---|---|---|---|"]
    for m in methods:
        r = m["summary"]["reforms"]
        lines.append(f"| {m['method']} | {r['steps']} | {r['steps_in_stretches']} | "
                     f"{r['newton']} | {r['newton_in_stretches']} | {r['age_median']} |")
    lines += ["", "### Work per step at each order", "",
              "| method | order | steps | median h | Newton/step | LUs/step | Jacobians/step | "
              "rejected/step |", "|" + "---|" * 8]
    for m in methods:
        for q, b in m["summary"]["by_order"].items():
            lines.append(f"| {m['method']} | {q} | {b['steps']} | {b['h_median']:.3g} | "
                         f"{b['newton_per_step']:.2f} | {b['lus_per_step']:.2f} | "
                         f"{b['jacobians_per_step']:.3f} | {b['rejected_per_step']:.3f} |")
    for m in methods:
        if m.get("nni_check"):
            checked, equal = m["nni_check"]
            lines += ["", f"{m['method']}: Newton iterations equal RHS evaluations on {equal} of "
                      f"{checked} steps inside a stretch."]
    return "\n".join(lines) + "\n"


def parse_method(text: str) -> tuple[str, float]:
    name, _, rtol = text.partition("=")
    if name not in TRACEABLE or not rtol:
        raise ParameterError(f"--method must be NAME=RTOL with NAME one of "
                             f"{', '.join(TRACEABLE)}, got {text!r}")
    value = float(rtol)
    if not 0.0 < value < 1.0:
        raise ParameterError(f"--method rtol must be in (0, 1), got {value!r}")
    return name, value


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    add_scene_arguments(p)
    p.add_argument("--case", required=True, help="case name: the report goes to "
                   "OUT/CASE.md and OUT/CASE.json")
    p.add_argument("--method", action="append", required=True, metavar="NAME=RTOL",
                   help=f"a method ({', '.join(TRACEABLE)}) and its rtol = atol; repeatable")
    p.add_argument("--T", type=float, default=20.0, help="end time (default 20)")
    p.add_argument("--Tstar", type=float, default=15.0, help="omega window start (default 15)")
    p.add_argument("--repeats", type=int, default=3, help="interleaved timed rounds (default 3)")
    p.add_argument("--out", default="reports/work_spend", help="output directory")
    args = p.parse_args(argv)
    if args.repeats < 1:
        raise ParameterError(f"--repeats must be >= 1, got {args.repeats}")
    methods = [parse_method(m) for m in args.method]
    scene = build_scene(args)
    sample_dt = max(args.T / 200, 2e-3)  # as the work-precision study samples
    command = "python benchmarks/work_spend.py " + " ".join(sys.argv[1:])
    prov = Provenance.start(command)
    for name, rtol in methods:  # warm-up: compiles
        integrate(scene, name, 0.05, rtol=rtol, atol=rtol, sample_dt=sample_dt)
    times: dict[str, list[float]] = {name: [] for name, _ in methods}
    plain: dict[str, Any] = {}
    for r in range(args.repeats):
        for name, rtol in methods:
            run = integrate(scene, name, args.T, rtol=rtol, atol=rtol, sample_dt=sample_dt)
            times[name].append(run.wall_seconds)
            plain[name] = run
            print(f"round {r + 1}: {name} rtol={rtol:g}: {run.wall_seconds:.3f} s", flush=True)
    entries = []
    for name, rtol in methods:
        t0 = time.perf_counter()
        result, log, nni_check = traced_run(scene, name, rtol, args.T, sample_dt)
        ref = plain[name]
        same = (np.array_equal(result.event_t, ref.event_t)
                and result.stats["steps"] == ref.stats["steps"]
                and result.stats["rhs_evals"] == ref.stats["rhs_evals"])
        summary = summarize(log, 5)
        print(f"{name}: traced in {time.perf_counter() - t0:.1f} s; same as untraced: {same}",
              flush=True)
        entries.append({"method": name, "rtol": rtol, "omega": omega_of(ref, args.Tstar),
                        "wall_seconds": times[name],
                        "wall_median": statistics.median(times[name]),
                        "wall_spread": max(times[name]) - min(times[name]),
                        "stats": ref.stats, "same_as_untraced": bool(same),
                        "nni_check": nni_check if name != "bdf" else None,
                        "summary": summary})
    prov.finish()
    report = {"case": args.case, "scene": scene_label(scene), "T": args.T, "Tstar": args.Tstar,
              "provenance": prov.as_dict() if hasattr(prov, "as_dict") else prov.__dict__,
              "methods": entries}
    report["provenance"] = {k: v for k, v in report["provenance"].items()
                            if not k.startswith("_")}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.case}.json").write_text(json.dumps(report, indent=1, default=str) + "\n")
    (out / f"{args.case}.md").write_text(markdown(report))
    print(markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
