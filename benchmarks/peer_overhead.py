"""Peer vs the same library called directly: what the package's peer drivers cost.

For each peer (scipy-bdf, scipy-radau, scipy-lsoda, cvode) two runs of the pair
(M_b = 2, d = 0.7, dphi0 = 0.49) at the same settings (rtol = atol, the library's own first
step, the analytic Jacobian, samples every sample_dt):

* the peer: ``stokesfil.integrate(scene, peer, ...)``;
* direct: the library called by hand on the same callbacks (``sf.ode(scene)``'s ``rhs``,
  ``jac`` and ``switch``), written as a user would: one solve call per stretch between
  switches with the switch functions as terminal events, alpha flipped and the solver
  restarted at each event, the samples kept.

Two cases: a switch-free segment (from the state just after the 6th switch to 90 % of the
way to the 7th) and a whole run over [0, T]. Repeats are interleaved (peer, direct, peer,
...) and the table gives the median time ratio peer / direct with its spread (min and max of
the per-repeat ratios), and the libraries' work counts side by side (they must be equal: the
same library on the same callbacks takes the same steps).

    PYTHONPATH=. python benchmarks/peer_overhead.py [--repeats 5] [--T 5] [--rtol 1e-6]
        [--peers scipy-bdf cvode ...] [--out reports/peers/overhead.md]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

import stokesfil as sf
from stokesfil.integrators.peers import SCIPY_METHODS, _sample_times

PEERS = (*SCIPY_METHODS, "cvode")


def direct_scipy(ode, method: str, y0, alpha0, t_end: float, rtol: float,
                 sample_dt: float) -> dict:
    """scipy solve_ivp by hand on sf.ode's callbacks (module docstring)."""
    from scipy.integrate import solve_ivp

    alpha = alpha0.copy()
    t, y = 0.0, y0.copy()
    events = []
    for k in range(ode.n_switches):
        def g(tt, yy, k=k):
            return ode.switch(yy, alpha)[k]
        g.terminal, g.direction = True, 1.0
        events.append(g)
    counts = {"rhs_evals": 0, "jacobian_evals": 0, "lu_decompositions": 0}
    samples_t, samples_y, n_events = [], [], 0
    while t < t_end:
        sol = solve_ivp(lambda tt, yy: ode.rhs(tt, yy, alpha), (t, t_end), y,
                        method=method, jac=lambda tt, yy: ode.jac(tt, yy, alpha),
                        rtol=rtol, atol=rtol, events=events,
                        t_eval=_sample_times(t, t_end, sample_dt, include_stop=True))
        counts["rhs_evals"] += sol.nfev
        counts["jacobian_evals"] += sol.njev
        counts["lu_decompositions"] += sol.nlu
        samples_t.append(np.asarray(sol.t))
        samples_y.append(np.asarray(sol.y).reshape(y.size, -1).T)
        if sol.status != 1:
            break
        t, k = min((te[0], k) for k, te in enumerate(sol.t_events) if te.size)
        y = sol.y_events[k][0].copy()
        n_events += len(ode.flip(alpha, y, k))
    return {**counts, "events": n_events}


def direct_cvode(ode, y0, alpha0, t_end: float, rtol: float, sample_dt: float) -> dict:
    """scikit-sundae's CVODE by hand on sf.ode's callbacks (module docstring)."""
    import sksundae

    alpha = alpha0.copy()

    def rhsfn(tt, yy, yp):
        ode.rhs_into(yy, alpha, yp)

    def jacfn(tt, yy, yp, jj):
        ode.jac_into(yy, alpha, jj)

    def eventsfn(tt, yy, out):
        ode.switch_into(yy, alpha, out)

    eventsfn.terminal = [True] * ode.n_switches
    eventsfn.direction = [1] * ode.n_switches
    solver = sksundae.cvode.CVODE(rhsfn, method="BDF", rtol=rtol, atol=rtol,
                                  linsolver="dense", jacfn=jacfn, eventsfn=eventsfn,
                                  num_events=ode.n_switches, max_num_steps=100_000)
    t, y = 0.0, y0.copy()
    counts = {"rhs_evals": 0, "jacobian_evals": 0}
    samples, n_events = [], 0
    while t < t_end:
        tspan = np.concatenate([[t], _sample_times(t, t_end, sample_dt, include_stop=True)])
        res = solver.solve(tspan, y)
        counts["rhs_evals"] += int(res.nfev)
        counts["jacobian_evals"] += int(res.njev)
        samples.append(res.y)
        if res.status != 2:
            break
        t, y = float(res.t[-1]), np.array(res.y[-1])
        k = int(np.flatnonzero(np.asarray(res.i_events)[-1])[0])
        n_events += len(ode.flip(alpha, y, k))
    return {**counts, "events": n_events}


def run_direct(peer: str, scene, y0, alpha0, t_end, rtol, sample_dt) -> dict:
    ode = sf.ode(scene, y0, alpha0)
    if peer == "cvode":
        return direct_cvode(ode, ode.y0, ode.alpha0, t_end, rtol, sample_dt)
    return direct_scipy(ode, SCIPY_METHODS[peer], ode.y0, ode.alpha0, t_end, rtol, sample_dt)


def run_peer(peer: str, scene, y0, alpha0, t_end, rtol, sample_dt) -> dict:
    r = sf.integrate(scene, peer, t_end, rtol=rtol, atol=rtol, y0=y0, alpha0=alpha0,
                     sample_dt=sample_dt)
    keys = ("steps", "rhs_evals", "jacobian_evals", "lu_decompositions")
    return {**{k: r.stats[k] for k in keys}, "events": int(r.event_t.size)}


def segment_start(scene, n_events: int = 6):
    """(y, alpha, length): the state right after the n-th switch and 90 % of the time to the
    next one (a reference run with the native bdf at rtol 1e-8)."""
    r = sf.integrate(scene, "bdf", 20.0, rtol=1e-8, stop_after_events=n_events + 1)
    t_n, t_next = r.event_t[n_events - 1], r.event_t[n_events]
    i = int(np.flatnonzero(r.t == t_n)[-1])  # the sample stored after the flip
    return r.y[i].copy(), r.alpha[i].copy(), 0.9 * (t_next - t_n)


def measure(peer, scene, y0, alpha0, t_end, rtol, sample_dt, repeats) -> dict:
    """Interleaved repeats of the peer and the direct call; times and counts."""
    run_peer(peer, scene, y0, alpha0, min(t_end, 0.01), rtol, sample_dt)  # warm up
    peer_times, direct_times = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        peer_counts = run_peer(peer, scene, y0, alpha0, t_end, rtol, sample_dt)
        peer_times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        direct_counts = run_direct(peer, scene, y0, alpha0, t_end, rtol, sample_dt)
        direct_times.append(time.perf_counter() - t0)
    ratios = [p / d for p, d in zip(peer_times, direct_times, strict=True)]
    return {"peer": statistics.median(peer_times), "direct": statistics.median(direct_times),
            "ratio": statistics.median(ratios), "ratio_min": min(ratios),
            "ratio_max": max(ratios), "peer_counts": peer_counts,
            "direct_counts": direct_counts}


def _counts(c: dict) -> str:
    keys = ("steps", "rhs_evals", "jacobian_evals", "lu_decompositions", "events")
    return " / ".join("-" if c.get(k) is None else str(c[k]) for k in keys)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--T", type=float, default=5.0, help="end of the whole run")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--sample-dt", type=float, default=1e-3)
    ap.add_argument("--peers", nargs="+", default=list(PEERS))
    ap.add_argument("--out", default=None, help="also write the table here (markdown)")
    args = ap.parse_args()
    scene = sf.pair_scene(0.7, 0.49, 2.0)
    y_seg, a_seg, t_seg = segment_start(scene)
    rows = []
    load = os.getloadavg()
    for peer in args.peers:
        for case, y0, alpha0, t_end in (("switch-free segment", y_seg, a_seg, t_seg),
                                        (f"whole run [0, {args.T:g}]", None, None, args.T)):
            m = measure(peer, scene, y0, alpha0, t_end, args.rtol, args.sample_dt,
                        args.repeats)
            row = (f"| {peer} | {case} | {m['peer']:.3f} | {m['direct']:.3f} | "
                   f"{m['ratio']:.3f} ({m['ratio_min']:.3f}-{m['ratio_max']:.3f}) | "
                   f"{_counts(m['peer_counts'])} | {_counts(m['direct_counts'])} |")
            print(row, flush=True)
            rows.append(row)
    header = ("| peer | case | peer s | direct s | peer / direct (min-max) | peer counts | "
              "direct counts |\n|---|---|---|---|---|---|---|")
    text = (f"Pair M_b = 2, d = 0.7, dphi0 = 0.49 (80 unknowns), rtol = atol = {args.rtol:g}, "
            f"sample_dt = {args.sample_dt:g}; switch-free segment of {t_seg:.4f} T from the "
            f"state after the 6th switch; {args.repeats} interleaved repeats, medians. Counts: "
            "steps / RHS / Jacobians / LUs / switch events ('-': not reported; the direct "
            "scipy calls do not count steps, scikit-sundae reports only RHS and Jacobians). "
            f"Load average at the start: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}.\n\n"
            + header + "\n" + "\n".join(rows) + "\n")
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
