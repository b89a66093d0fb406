#!/usr/bin/env bash
# Instructions of `tactus bench --mixed`'s haptic case, deterministic (one thread): callgrind over the
# measured steps of examples/mixed_steps, its settling and warm-up run uninstrumented.
# Usage: tools/callgrind_mixed.sh OUT.callgrind PARTICLES WARMUP STEPS [VARIANT] (binary: $MIXED_STEPS,
# default target/release/examples/mixed_steps). Prints the example's line and the collected total.
set -euo pipefail
out=$1; shift
bin=${MIXED_STEPS:-target/release/examples/mixed_steps}
log=$(mktemp)
RAYON_NUM_THREADS=1 MIXED_STEPS_PAUSE=3 valgrind --tool=callgrind --instr-atstart=no --collect-atstart=no \
  --toggle-collect='*timed_steps*' --callgrind-out-file="$out" "$bin" "$@" >"$log" 2>"$log.err" &
pid=$!
until grep -q '^warm' "$log"; do
  if ! kill -0 "$pid" 2>/dev/null; then cat "$log" "$log.err"; exit 1; fi
  sleep 0.2
done
callgrind_control -i on "$pid" >/dev/null
wait "$pid"
grep -v '^warm' "$log"
grep -h 'Collected' "$log.err" || true
rm -f "$log" "$log.err"
