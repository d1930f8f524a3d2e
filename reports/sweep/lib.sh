# Shared by the scripts of reports/sweep (sourced, not run): a time stamp with the load,
# and a command timed in wall seconds. A sweep with failed runs exits 1 after storing them
# (their errors are rows of the store): the script goes on to the next grid.
stamp() { echo "== $(date -u +%H:%M:%S) $* | load: $(cut -d' ' -f1-3 /proc/loadavg)"; }
timed() {
  local t0; t0=$(date +%s.%N)
  "$@" || echo "exit $?: the failed runs are rows of the store (sweep show lists them)"
  echo "wall_seconds $(echo "$(date +%s.%N) - $t0" | bc)"
}
