#!/usr/bin/env bash
# Figures and reports/asymmetric/asymmetric.md from the stores of run_asymmetric.sh (run
# from the repository root; a store not computed yet is skipped and the report says so):
#   bash reports/asymmetric/make_report.sh
set -euo pipefail
OUT=${OUT:-reports/asymmetric}
for model in literal sbt; do
  for asym in tilt tilt8 narrow; do
    store="$OUT/${model}_${asym}.sqlite"
    [ -f "$store" ] || continue
    per_row=""; [ $model = sbt ] && per_row="--per-row N"  # N = 40 / 60 by M_b row
    python -m stokesfil sweep plot "$store" --out "$OUT/${model}_${asym}" $per_row
  done
done
[ -f "$OUT/rows_tilt.sqlite" ] && python -m stokesfil sweep plot "$OUT/rows_tilt.sqlite" \
  --out "$OUT/rows"
python benchmarks/asymmetric_report.py "$OUT"
