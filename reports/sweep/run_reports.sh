#!/usr/bin/env bash
# Regenerates the stores behind reports/sweep/ (run from the repository root).
# The figure-6a grid twice, on 1 and on 2 workers, into separate stores (the speed-up);
# then the 2-worker store grows into pair.sqlite: figures 6b, 6c-d, 7, the figure-8 map
# and the long-horizon check, each line reusing every run the store already has.
set -euo pipefail
OUT=reports/sweep
SW="python -m stokesfil sweep --quiet"
FIG6A="--Mb 0.6:3.0:0.2 --d 0.7 --dphi0 0,0.01,0.49,0.5 --T 20 --Tstar 15"
. "$(dirname "$0")/lib.sh"  # stamp, timed

stamp "fig6a, 1 worker";  timed $SW $FIG6A --workers 1 --store $OUT/fig6a_workers1.sqlite
stamp "fig6a, 2 workers"; timed $SW $FIG6A --workers 2 --store $OUT/fig6a_workers2.sqlite
cp $OUT/fig6a_workers2.sqlite $OUT/pair.sqlite
N="nice -n 10"
stamp "single filament (figure 7)"; timed $N $SW --kind filament --Mb 0.6:3.0:0.2 --T 20 --Tstar 15 --workers 2 --store $OUT/pair.sqlite
stamp "fig6b (Monte Carlo at d = 0.7)"; timed $N $SW $FIG6A --mc 8 --seed 1 --workers 2 --store $OUT/pair.sqlite
stamp "fig6c-d (M_b = 2)"; timed $N $SW --Mb 2 --d 0.5:1.1:0.1 --dphi0 0,0.01,0.49,0.5 --mc 8 --seed 1 --T 20 --Tstar 15 --workers 2 --store $OUT/pair.sqlite
stamp "fig8 map"; timed $N $SW --Mb 0.6:3.0:0.6 --d 0.5:1.1:0.2 --dphi0 0.01,0.49 --mc 6 --seed 1 --T 20 --Tstar 15 --workers 2 --store $OUT/pair.sqlite
stamp done
