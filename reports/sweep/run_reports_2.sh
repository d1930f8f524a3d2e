#!/usr/bin/env bash
# Second part of the reports/sweep/ stores, after run_reports.sh's figure 6b line. The
# machine was shared with five other agents at load 15-19 (runs 5-10x slower than alone),
# so run_reports.sh's figure 6c-d line (--mc 8) was killed (SIGKILL) after 12 runs and is
# resumed here with --mc 4 (its first 4 draws are the same), the figure-8 map has 4 Monte
# Carlo draws per cell, not 6, and the long-horizon check covers d = 0.7 only.
# Figure-8 map, then Q at a horizon of at least 50 beats of the slower (anti-phase) pair
# where the paper's T = 20 is fewer, i.e. M_b <= 1.4 (one filament beats 0.28 cycles per T at
# M_b = 0.6 .. 1.5 at 1.4), at d = 0.7; T* = 0.75 T as in the paper.
set -euo pipefail
OUT=reports/sweep
SW="nice -n 10 python -m stokesfil sweep --quiet --workers 2 --store $OUT/pair.sqlite"
. "$(dirname "$0")/lib.sh"  # stamp, timed
stamp "fig6c-d (M_b = 2), resumed with --mc 4"
timed $SW --Mb 2 --d 0.5:1.1:0.1 --dphi0 0,0.01,0.49,0.5 --mc 4 --seed 1 --T 20 --Tstar 15
stamp "fig8 map"
timed $SW --Mb 0.6:3.0:0.6 --d 0.5:1.1:0.2 --dphi0 0.01,0.49 --mc 4 --seed 1 --T 20 --Tstar 15
for pair in 0.6:240 0.8:160 1.0:100 1.2:70 1.4:50; do
  mb=${pair%%:*}; T=${pair##*:}; Ts=$(echo "0.75 * $T" | bc)
  stamp "horizon M_b = $mb, T = $T, d = 0.7"
  timed $SW --Mb $mb --d 0.7 --dphi0 0,0.01,0.49,0.5 --mc 8 --seed 1 --T $T --Tstar $Ts
done
stamp done
