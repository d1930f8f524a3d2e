#!/usr/bin/env bash
# The paper's own grids for the literal model at its horizon T = 20, T* = 15 (issue "the
# pair question at the paper's resolution", part 1 at T = 20): figure 6a-b (d = 0.7), figure
# 6c-d (M_b = 2) and figure 8 (the map), each with the four fixed starts of the paper and 20
# Monte Carlo draws of dphi0 ~ U(-0.5, 0.5), into one store (resumable: rerun to continue).
# The paper's d = 0.4 column is left out: the model is stated for d > 0.4 (docs/model.md
# §1), and a run at d = 0.4 is refused. Run from the repository root; then
# `python -m stokesfil sweep plot reports/sweep/paper_T20.sqlite --out reports/sweep/paper_T20`.
# Measured on the 2-core AMD EPYC, 2 workers, load 2 to 2.6 (2026-12-19): figure 6a-b 312
# runs in 341 s, figure 6c-d 312 new runs in 328 s, figure 8 1,584 new runs in 1,345 s (3 of
# them failed: at M_b = 0.6, d = 0.5 near anti-phase the tips touch, t = 1.6 to 1.9).
set -euo pipefail
OUT=reports/sweep
# the pair default when this store was made (bdf rtol 1e-4), pinned: the default is now
# 3.16e-6, and run_paper_maps.sh has the grids at that setting in a store of their own
SW="python -m stokesfil sweep --quiet --workers 2 --store $OUT/paper_T20.sqlite --integrator bdf --rtol 1e-4 --atol 1e-4"
. "$(dirname "$0")/lib.sh"  # stamp, timed, paper_grids
paper_grids $SW
stamp done
