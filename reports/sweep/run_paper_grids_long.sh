#!/usr/bin/env bash
# The same grids as run_paper_grids.sh at a horizon of at least 50 beats of the single
# filament (T* = 0.75 T), into the same store. The single filament's rate (cycles per T, the
# figure-7 rows of pair.sqlite: 0.282, 0.438, 0.657, 0.983, 1.520 and 2.55 at M_b = 0.6 ..
# 1.6) gives T = 50 / rate rounded up to 5: 180, 115, 80, 55, 35 for M_b = 0.6 .. 1.4; from
# M_b = 1.6 on the paper's T = 20 already holds 50 beats (51 at 1.6, 139 at M_b = 2), so the
# long horizon is the paper's there and figure 6c-d (M_b = 2) needs no second run.
# Measured on the 2-core AMD EPYC, 2 workers, load about 2 (2026-12-19): the long horizons
# 780 new runs in about 14 min (M_b = 0.6 alone 339 s; 2 failed, the tips touching at d =
# 0.5 as at T = 20); the accuracy sample 72 runs in 2 min.
set -euo pipefail
OUT=reports/sweep
# the pair default when this store was made (bdf rtol 1e-4), pinned: the default is now
# 3.16e-6, and run_paper_maps.sh has the grids at that setting in a store of their own
SW="python -m stokesfil sweep --quiet --workers 2 --store $OUT/paper_T20.sqlite --integrator bdf --rtol 1e-4 --atol 1e-4"
. "$(dirname "$0")/lib.sh"  # stamp, timed, paper_grids_long, HORIZONS
stamp "single filament (figure 7, and the pair-over-single omega ratios), the pairs' setting"
timed $SW --kind filament --Mb 0.6:3.0:0.2 --T 20 --Tstar 15
paper_grids_long $SW
# Accuracy of the map cells: the fixed starts dphi0 = 0.01, 0.49 at d = 0.5 and 1.1 of every
# M_b row, at both horizons, again at a tighter rtol = atol, into a store of its own;
# benchmarks/paper_maps_report.py --store STORE --check paper_T20_check.sqlite compares them
accuracy_sample() {  # STORE RTOL
  local run="python -m stokesfil sweep --quiet --workers 2 --store $OUT/$1"
  local tol="--integrator bdf --rtol $2 --atol $2"
  stamp "accuracy sample at T = 20, rtol $2"
  timed $run --Mb 0.6:3.0:0.2 --d 0.5,1.1 --dphi0 0.01,0.49 --T 20 --Tstar 15 $tol
  for pair in $HORIZONS; do
    local mb=${pair%%:*} T=${pair##*:}; local Ts; Ts=$(echo "0.75 * $T" | bc)
    stamp "accuracy sample at >= 50 beats: M_b = $mb, T = $T, rtol $2"
    timed $run --Mb "$mb" --d 0.5,1.1 --dphi0 0.01,0.49 --T "$T" --Tstar "$Ts" $tol
  done
}
# the reference: 100x tighter than the pair default (1e-4)
accuracy_sample paper_T20_check.sqlite 1e-6
# the candidate setting for the maps, 10x tighter than the default (measured: 69 of 70
# meet; the miss is omega of a run still in transition at T = 20, (M_b, d, dphi0) =
# (1, 0.5, 0.01), Q = 0.66, whose window-based omega differs by 1.2e-2 between rtol 1e-5
# and 1e-6)
accuracy_sample paper_T20_rtol1e-5.sqlite 1e-5
stamp done
