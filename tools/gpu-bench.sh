#!/usr/bin/env bash
# GPU benchmarks of tactus (issue 14), for a machine with a GPU (NVIDIA or any Vulkan one): builds, then
# runs the fluid block at 100k and 1M particles, the deformable block at 100k, the fluid block with DFSPH
# (world.solver.pressure = "dfsph") at 100k on the GPU and on the CPU, the haptic mixed case through the
# pipelined path a haptic session uses (one step per submission, the host never waiting for the step it
# just submitted; age of the proxy state and read-back latency recorded) growing ×1.5 from 20k particles
# until it falls below real time (dt = 1 ms), the haptic case at 100k with 2 and 4 steps per submission
# (steps/s against the proxy state's age, docs/gpu.md), and the CPU fluid 100k for the ratio.
# Writes gpu-bench.json (one JSON object per run) and gpu-bench.log (each run's stderr: the adapter, a
# panic) into $OUT when it is set (the device machine's result folder), else into the current folder.
# One overall time limit, GPU_BENCH_SECONDS (default 540, the build included): each part gets its own
# cap or what is left, whichever is less; a part that runs out, or is not reached, is recorded as an
# error, not lost.
#
#   tools/gpu-bench.sh [OUT.json]
#
# GPU_BENCH_SCALE=k divides every particle count and GPU_BENCH_STEP_DIV=k every step count (a smoke test
# on a machine without a GPU, e.g. on lavapipe: GPU_BENCH_SCALE=100 GPU_BENCH_STEP_DIV=20).
set -uo pipefail
cd "$(dirname "$0")/.."
DIR=${OUT:-.}
mkdir -p "$DIR"
JSON=${1:-$DIR/gpu-bench.json}
LOG=${JSON%.json}.log
START=$(date +%s)
END=$((START + ${GPU_BENCH_SECONDS:-540}))
S=${GPU_BENCH_SCALE:-1}
D=${GPU_BENCH_STEP_DIV:-1}
: > "$LOG"

if ! timeout $((END - START)) cargo build --release --locked -p tactus-gpu --example gpu_bench 2>> "$LOG"; then
  echo "build failed or ran past the time limit (see $LOG)" >&2
  exit 1
fi
BIN=target/release/examples/gpu_bench

# run CAP ARGS...: one JSON object per line, or an error object; at most CAP seconds and never past END.
run() {
  local limit=$1
  shift
  local left=$((END - $(date +%s)))
  if [ "$left" -lt 5 ]; then
    echo "{\"scene\": \"$1\", \"requested\": $2, \"error\": \"not run: the overall time limit was reached\"}"
    return
  fi
  [ "$left" -lt "$limit" ] && limit=$left
  echo "== $*" >> "$LOG"
  local out
  out=$(timeout "$limit" "$BIN" "$@" 2>> "$LOG")
  local rc=$?
  [ -n "$out" ] && echo "$out"
  if [ $rc -ne 0 ]; then
    echo "{\"scene\": \"$1\", \"requested\": $2, \"args\": \"$*\", \"error\": \"exit $rc (124: over the ${limit} s limit)\"}"
  fi
}

RUNS=$(
  {
    run 45 fluid $((100000 / S)) $((200 / D))
    run 110 fluid $((1000000 / S)) $((100 / D))
    run 45 deformable $((100000 / S)) $((200 / D))
    run 60 fluid-dfsph $((100000 / S)) $((100 / D))
    run 60 fluid-dfsph $((100000 / S)) $((10 / D + 1)) cpu
    run 100 grow $((20000 / S)) $((300 / D))
    run 15 haptic $((100000 / S)) $((200 / D)) pipelined 2
    run 15 haptic $((100000 / S)) $((200 / D)) pipelined 4
    run 30 fluid $((100000 / S)) $((20 / D + 1)) cpu
  } | paste -sd, -
)
cat > "$JSON" <<EOF
{
  "tool": "tools/gpu-bench.sh",
  "date": "$(date -u +%Y-%m-%dT%H:%M:%SZ)",
  "commit": "$(git rev-parse --short HEAD 2>/dev/null || echo unknown)",
  "host_cpus": $(nproc),
  "seconds": $(( $(date +%s) - START )),
  "runs": [$RUNS]
}
EOF
echo "wrote $JSON and $LOG ($(( $(date +%s) - START )) s)"
