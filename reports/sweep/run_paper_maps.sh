#!/usr/bin/env bash
# The paper's grids for the literal model at the validated pair setting, both horizons, into
# one store (resumable: rerun to continue). The setting is pinned, bdf rtol = atol =
# 3.16e-6: the pair default since it met omega error <= 1e-3 and |dQ| <= 0.01 on every
# point of the validation set (reports/defaults/defaults.md: M_b 0.6 .. 3, d 0.5 and 1.1,
# dphi0 0.01 and 0.49, at T = 20 and at >= 50 beats, against rtol 3.16e-8), which is the
# maps' accuracy sample. paper_T20.sqlite holds the same grids at the old default 1e-4.
#   figure 6a-b: d = 0.7, M_b 0.6:3.0:0.2, dphi0 0, 0.01, 0.49, 0.5 and 20 draws of U(-0.5, 0.5)
#   figure 6c-d: M_b = 2, d 0.45:1.1:0.05 (d = 0.4 is outside the model's range), same starts
#   figure 8:    M_b 0.6:3.0:0.2 x d 0.5:1.1:0.1, dphi0 0.01, 0.49 and 20 draws
# each at the paper's T = 20, T* = 15 and at >= 50 beats of the single filament (T* = 0.75
# T; T = 180, 115, 80, 55, 35 at M_b 0.6 .. 1.4, run_paper_grids_long.sh says why; from M_b
# 1.6 on T = 20 holds 50 beats). Run from the repository root; then
#   python -m stokesfil sweep plot reports/sweep/paper_maps.sqlite --out reports/sweep/paper_maps
#   python benchmarks/paper_maps_report.py reports/sweep/paper_maps --out reports/sweep/paper_maps.md
set -euo pipefail
OUT=reports/sweep
SETTING="--integrator bdf --rtol 3.16e-6 --atol 3.16e-6"
SW="python -m stokesfil sweep --quiet --workers ${WORKERS:-2} --store $OUT/paper_maps.sqlite $SETTING"
. "$(dirname "$0")/lib.sh"  # stamp, timed, paper_grids, paper_grids_long
stamp "single filament (figure 7 and the pair-over-single omega ratios)"
timed $SW --kind filament --Mb 0.6:3.0:0.2 --T 20 --Tstar 15
paper_grids $SW
paper_grids_long $SW
stamp done
