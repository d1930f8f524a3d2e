# Shared by the scripts of reports/sweep (sourced, not run): a time stamp with the load,
# and a command timed in wall seconds. A sweep with failed runs exits 1 after storing them
# (their errors are rows of the store): the script goes on to the next grid.
stamp() { echo "== $(date -u +%H:%M:%S) $* | load: $(cut -d' ' -f1-3 /proc/loadavg)"; }
timed() {
  local t0; t0=$(date +%s.%N)
  "$@" || echo "exit $?: the failed runs are rows of the store (sweep show lists them)"
  echo "wall_seconds $(echo "$(date +%s.%N) - $t0" | bc)"
}
# The paper's grids, each with the four fixed starts of the paper (figure 8: two of them)
# and 20 Monte Carlo draws of dphi0 ~ U(-0.5, 0.5), run by the sweep command given as the
# arguments (its store and setting included). paper_grids: at the paper's T = 20, T* = 15;
# paper_grids_long: at >= 50 beats of the single filament (T* = 0.75 T) where T = 20 holds
# fewer, i.e. M_b = 0.6 .. 1.4 (HORIZONS; run_paper_grids_long.sh says how they were
# chosen); figure 6c-d (M_b = 2) needs no second horizon.
HORIZONS="1.4:35 1.2:55 1.0:80 0.8:115 0.6:180"  # M_b:T
paper_grids() {
  local H="--T 20 --Tstar 15 --mc 20 --seed 1"
  stamp "figure 6a-b, T = 20: d = 0.7"
  timed "$@" --Mb 0.6:3.0:0.2 --d 0.7 --dphi0 0,0.01,0.49,0.5 $H
  stamp "figure 6c-d, T = 20: M_b = 2"
  timed "$@" --Mb 2 --d 0.45:1.1:0.05 --dphi0 0,0.01,0.49,0.5 $H
  stamp "figure 8, T = 20: the map"
  timed "$@" --Mb 0.6:3.0:0.2 --d 0.5:1.1:0.1 --dphi0 0.01,0.49 $H
}
paper_grids_long() {
  local pair mb T Ts H
  for pair in $HORIZONS; do
    mb=${pair%%:*}; T=${pair##*:}; Ts=$(echo "0.75 * $T" | bc)
    H="--T $T --Tstar $Ts --mc 20 --seed 1"
    stamp "figure 6a-b at >= 50 beats: M_b = $mb, T = $T"
    timed "$@" --Mb "$mb" --d 0.7 --dphi0 0,0.01,0.49,0.5 $H
    stamp "figure 8 at >= 50 beats: M_b = $mb, T = $T"
    timed "$@" --Mb "$mb" --d 0.5:1.1:0.1 --dphi0 0.01,0.49 $H
  done
}
