# Shared by the scripts of reports/sweep (sourced, not run): a time stamp with the load,
# and a command timed in wall seconds.
stamp() { echo "== $(date -u +%H:%M:%S) $* | load: $(cut -d' ' -f1-3 /proc/loadavg)"; }
timed() { local t0; t0=$(date +%s.%N); "$@"; echo "wall_seconds $(echo "$(date +%s.%N) - $t0" | bc)"; }
