#!/usr/bin/env bash
# What an asymmetric beat selects: the pair map (figure-8 grid) and rows of filaments with
# tilted switch targets, one store per model and asymmetry (resumable: rerun to continue;
# a store computes only the runs it lacks). Run from the repository root:
#   bash reports/asymmetric/run_asymmetric.sh [PART ...]
# PART is one of literal-tilt literal-tilt8 literal-narrow sbt-tilt sbt-tilt8 sbt-narrow
# rows, with an optional :short (maps: T = 20 only; rows: the rows of 8) or :long (maps: the
# >= 50-beat horizons; rows: of 16 and 32); the default order puts the cheapest first. WORKERS
# (default 2) sets the local pool; SCHEDULER=tcp://HOST:PORT sends the runs to a dask
# cluster instead.
# Then: bash reports/asymmetric/make_report.sh (figures and asymmetric.md from the stores).
#
# The asymmetries (signed targets theta_L, theta_R from the wall normal; docs/model.md §5):
#   tilt    the paper's figure 4a: mean pi/4, half-width 0.15 pi: 0.1 pi, 0.4 pi
#   tilt8   mean pi/8, half-width 0.15 pi: -0.025 pi, 0.275 pi
#   narrow  mean pi/4, half-width 0.1 pi: 0.15 pi, 0.35 pi
# Setting: the literal model at N = 20 (stokeslets) and sbt (a = 0.05) at the per-row N of
# the symmetric sbt maps (N = 40 for M_b <= 2, 60 above; reports/sweep/run_sbt_maps.sh says
# why), bdf rtol = atol = 3.16e-6 as the symmetric maps. Horizons: T = 20 (T* = 15), and
# for the M_b rows where T = 20 holds fewer than 50 beats of the literal single filament
# (which beats slower than sbt's at every M_b), T = 50 / omega rounded up to 5, T* = 0.75 T:
#   tilt    0.6:215 0.8:140 1.0:95 1.2:65 1.4:45 1.6:30   (omega 0.233 .. 1.79 there)
#   tilt8   0.6:185 0.8:120 1.0:80 1.2:55 1.4:35 1.6:25   (omega 0.271 .. 2.37)
#   narrow  0.6:115 0.8:65 1.0:35                          (omega 0.446 .. 1.45)
# Accuracy sample: dphi0 = 0.01, 0.49 at d = 0.5 and 1.1 of every M_b row at every horizon,
# 100x tighter (rtol = atol = 3.16e-8) into <store>_check.sqlite.
set -euo pipefail
OUT=${OUT:-reports/asymmetric}
mkdir -p "$OUT"
. reports/sweep/lib.sh  # stamp, timed
PI=3.141592653589793
target() { python -c "import math; print(repr($1 * math.pi))"; }
declare -A TARGETS=(
  [tilt]="--theta-left $(target 0.1) --theta-right $(target 0.4)"
  [tilt8]="--theta-left $(target -0.025) --theta-right $(target 0.275)"
  [narrow]="--theta-left $(target 0.15) --theta-right $(target 0.35)"
)
declare -A HORIZONS=(
  [tilt]="0.6:215 0.8:140 1.0:95 1.2:65 1.4:45 1.6:30"
  [tilt8]="0.6:185 0.8:120 1.0:80 1.2:55 1.4:35 1.6:25"
  [narrow]="0.6:115 0.8:65 1.0:35"
)
EXEC="--workers ${WORKERS:-2}"
[ -n "${SCHEDULER:-}" ] && EXEC="--scheduler $SCHEDULER"
SETTING="--integrator bdf --rtol 3.16e-6 --atol 3.16e-6"
TIGHT="--integrator bdf --rtol 3.16e-8 --atol 3.16e-8"
MC="--mc 20 --seed 1"

# pair_map MODEL ASYM [short|long|all]: singles, the figure-8 grid and its accuracy sample
# at T = 20 (short), at >= 50 beats (long) or both
pair_map() {
  local model=$1 asym=$2 store="$OUT/$1_$2.sqlite" check="$OUT/$1_$2_check.sqlite"
  local which=${3:-all} pair mb T Ts n res
  for res in low high; do
    if [ "$model" = literal ]; then
      [ $res = high ] && continue
      n="--N 20"; rows="0.6:3.0:0.2"
    else
      n="--hydrodynamics sbt --N 40"; rows="0.6:2.0:0.2"
      [ $res = high ] && { n="--hydrodynamics sbt --N 60"; rows="2.2:3.0:0.2"; }
    fi
    local base="python -m stokesfil sweep --quiet $EXEC ${TARGETS[$2]} $n"
    if [ "$which" != long ]; then
    stamp "$model $asym ($n): single filaments, T = 20"
    timed $base $SETTING --store "$store" --kind filament --Mb "$rows" --T 20 --Tstar 15
    stamp "$model $asym ($n): figure-8 grid, T = 20"
    timed $base $SETTING --store "$store" --Mb "$rows" --d 0.5:1.1:0.1 --dphi0 0.01,0.49 \
      --T 20 --Tstar 15 $MC
    stamp "$model $asym ($n): accuracy sample, T = 20"
    timed $base $TIGHT --store "$check" --Mb "$rows" --d 0.5,1.1 --dphi0 0.01,0.49 \
      --T 20 --Tstar 15
    fi
    [ $res = high ] || [ "$which" = short ] && continue
    for pair in ${HORIZONS[$2]}; do
      mb=${pair%%:*}; T=${pair##*:}; Ts=$(echo "0.75 * $T" | bc)
      stamp "$model $asym ($n): M_b = $mb at >= 50 beats, T = $T"
      timed $base $SETTING --store "$store" --kind filament --Mb "$mb" --T "$T" --Tstar "$Ts"
      timed $base $SETTING --store "$store" --Mb "$mb" --d 0.5:1.1:0.1 --dphi0 0.01,0.49 \
        --T "$T" --Tstar "$Ts" $MC
      timed $base $TIGHT --store "$check" --Mb "$mb" --d 0.5,1.1 --dphi0 0.01,0.49 \
        --T "$T" --Tstar "$Ts"
    done
  done
}

# rows: the paper's tilt under the literal model, from random starts. Rows of 8 at T = 20
# as reports/rows/rows.md (the symmetric rows, same setting: bdf at its row default); rows
# of 16 and 32 at >= 50 beats (M_b = 1: T = 95; M_b = 2, 3: T = 20 holds 94 and 278 beats)
rows() {
  local store="$OUT/rows_tilt.sqlite" base n which=${1:-all}
  base="python -m stokesfil sweep --quiet $EXEC --kind filament-row ${TARGETS[tilt]} --store $store"
  if [ "$which" != long ]; then
    stamp "rows of 8, tilt, T = 20 (the settings of reports/rows/rows.md)"
    timed $base --filaments 8 --Mb 1,2,3 --d 0.6,0.9 --start-seed 0:2:1 --T 20
  fi
  [ "$which" = short ] && return
  for n in 16 32; do
    stamp "rows of $n, tilt, M_b = 2, 3, T = 20"
    timed $base --filaments $n --Mb 2,3 --d 0.6,0.9 --start-seed 0:5:1 --T 20
    stamp "rows of $n, tilt, M_b = 1, T = 95"
    timed $base --filaments $n --Mb 1 --d 0.6,0.9 --start-seed 0:5:1 --T 95
  done
}

parts=("$@")
[ ${#parts[@]} -eq 0 ] && parts=(literal-tilt:short rows:short literal-tilt:long sbt-tilt:short
  rows:long literal-tilt8:short literal-narrow:short sbt-tilt8:short sbt-narrow:short
  sbt-tilt:long literal-tilt8:long literal-narrow:long sbt-tilt8:long sbt-narrow:long)
for part in "${parts[@]}"; do
  which=all; [[ $part == *:* ]] && { which=${part##*:}; part=${part%%:*}; }
  case $part in
    rows) rows "$which" ;;
    literal-*|sbt-*) pair_map "${part%%-*}" "${part#*-}" "$which" ;;
    *) echo "unknown part $part" >&2; exit 2 ;;
  esac
done
stamp done
