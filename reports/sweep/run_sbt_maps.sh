#!/usr/bin/env bash
# The paper's grids under the slender-body model (sbt, a = 0.05) into one store
# (resumable: rerun to continue), at the same pinned integrator setting as the literal maps
# (run_paper_maps.sh: bdf rtol = atol = 3.16e-6) and the same horizons (lib.sh HORIZONS:
# chosen for >= 50 beats of the literal single filament; sbt beats faster at every M_b, so
# they hold more than 50 sbt beats).
#
# Resolution. N = 40 where the convergence study puts omega's GCI below 1 %: M_b <= 2. The
# single filament's omega (reports/converge_N_sbt_Mb2: N = 20, 40, 80 at M_b = 2, p = 1.98)
# gives N = 40 a GCI of 0.88 % (GCI_32 = asymptotic ratio x 2^p x GCI(fine)), and
# reports/converge_N_sbt (M_b = 1) 0.2 %. At M_b = 3 N = 40 has 2.0 %
# (reports/converge_N_sbt_Mb3, levels 20, 40, 80) and N = 54 1.12 %
# (reports/converge_N_sbt_Mb3_r1.5: 24, 36, 54), so the rows M_b >= 2.2 need N = 60 (about
# 0.9 % at M_b = 3, from the N^-2 error there), run last, in the same store (the rows of the
# two resolutions differ in N, so they are different runs of one store; session 13 computed
# them in a store of their own and merged it in with `stokesfil sweep merge`). Run from the
# repository root; then
#   python -m stokesfil sweep plot reports/sweep/sbt_maps.sqlite --per-row N \
#       --out reports/sweep/sbt_maps
#   python benchmarks/paper_maps_report.py reports/sweep/sbt_maps --out reports/sweep/sbt_maps.md \
#       --store reports/sweep/sbt_maps.sqlite --check reports/sweep/sbt_maps_check.sqlite
#   stokesfil fidelity --report-only --maps literal=reports/sweep/paper_maps \
#       sbt=reports/sweep/sbt_maps --out reports
set -euo pipefail
OUT=reports/sweep
SETTING="--hydrodynamics sbt --integrator bdf --rtol 3.16e-6 --atol 3.16e-6"
SW="python -m stokesfil sweep --quiet --workers ${WORKERS:-2} $SETTING"
SW40="$SW --store $OUT/sbt_maps.sqlite --N 40"
SW60="$SW --store $OUT/sbt_maps.sqlite --N 60"
MC="--mc 20 --seed 1"
STARTS="--dphi0 0,0.01,0.49,0.5"
. "$(dirname "$0")/lib.sh"  # stamp, timed, HORIZONS
stamp "single filament, N = 40 (figure 7 and the pair-over-single omega ratios)"
timed $SW40 --kind filament --Mb 0.6:2.0:0.2 --T 20 --Tstar 15
stamp "figure 6c-d, T = 20 (>= 50 beats at M_b = 2): M_b = 2, N = 40"
timed $SW40 --Mb 2 --d 0.45:1.1:0.05 $STARTS --T 20 --Tstar 15 $MC
stamp "figure 6a-b, T = 20: d = 0.7, M_b 0.6 .. 2, N = 40"
timed $SW40 --Mb 0.6:2.0:0.2 --d 0.7 $STARTS --T 20 --Tstar 15 $MC
for pair in $HORIZONS; do
  mb=${pair%%:*}; T=${pair##*:}; Ts=$(echo "0.75 * $T" | bc)
  stamp "figure 6a-b at >= 50 beats: M_b = $mb, T = $T, N = 40"
  timed $SW40 --Mb "$mb" --d 0.7 $STARTS --T "$T" --Tstar "$Ts" $MC
done
# Accuracy of the map cells: the fixed starts dphi0 = 0.01, 0.49 at d = 0.5 and 1.1 of every
# M_b row, at both horizons, at the maps' setting (figure-8 points: the map store) and at
# rtol = atol 100x tighter (sbt_maps_check.sqlite); benchmarks/paper_maps_report.py --store
# sbt_maps.sqlite --check sbt_maps_check.sqlite grades them
CHECK="python -m stokesfil sweep --quiet --workers ${WORKERS:-2} --hydrodynamics sbt --N 40 --integrator bdf --rtol 3.16e-8 --atol 3.16e-8 --store $OUT/sbt_maps_check.sqlite"
for run in "$SW40" "$CHECK"; do
  stamp "accuracy sample at T = 20: ${run##*--store }"
  timed $run --Mb 0.6:2.0:0.2 --d 0.5,1.1 --dphi0 0.01,0.49 --T 20 --Tstar 15
  for pair in $HORIZONS; do
    mb=${pair%%:*}; T=${pair##*:}; Ts=$(echo "0.75 * $T" | bc)
    stamp "accuracy sample at >= 50 beats: M_b = $mb, T = $T: ${run##*--store }"
    timed $run --Mb "$mb" --d 0.5,1.1 --dphi0 0.01,0.49 --T "$T" --Tstar "$Ts"
  done
done
stamp "figure 8, T = 20: M_b 0.6 .. 2, N = 40"
timed $SW40 --Mb 0.6:2.0:0.2 --d 0.5:1.1:0.1 --dphi0 0.01,0.49 --T 20 --Tstar 15 $MC
for pair in $HORIZONS; do
  mb=${pair%%:*}; T=${pair##*:}; Ts=$(echo "0.75 * $T" | bc)
  stamp "figure 8 at >= 50 beats: M_b = $mb, T = $T, N = 40"
  timed $SW40 --Mb "$mb" --d 0.5:1.1:0.1 --dphi0 0.01,0.49 --T "$T" --Tstar "$Ts" $MC
done
stamp "single filament, N = 60, M_b 2.2 .. 3"
timed $SW60 --kind filament --Mb 2.2:3.0:0.2 --T 20 --Tstar 15
stamp "figure 6a-b, T = 20 (>= 50 beats): d = 0.7, M_b 2.2 .. 3, N = 60"
timed $SW60 --Mb 2.2:3.0:0.2 --d 0.7 $STARTS --T 20 --Tstar 15 $MC
# the accuracy sample of the N = 60 rows (T = 20 holds >= 50 beats there: one horizon)
CHECK60="${CHECK/--N 40/--N 60}"
for run in "$SW60" "$CHECK60"; do
  stamp "accuracy sample at T = 20, N = 60: ${run##*--store }"
  timed $run --Mb 2.2:3.0:0.2 --d 0.5,1.1 --dphi0 0.01,0.49 --T 20 --Tstar 15
done
stamp "figure 8, T = 20: M_b 2.2 .. 3, N = 60"
timed $SW60 --Mb 2.2:3.0:0.2 --d 0.5:1.1:0.1 --dphi0 0.01,0.49 --T 20 --Tstar 15 $MC
stamp done
