#!/usr/bin/env bash
# Measure `tactus view` on the surgery scene with the mouse driving the probe (docs/performance.md,
# "Surgery in the viewer"): an X server without a screen (Xvfb), Mesa's software Vulkan (lavapipe) for the
# window, and xdotool moving the mouse like a hand: onto the probe, press the muscle, lift, push the probe
# back (wheel) over the intestine, press it, hold. The viewer prints its real-time factor when it closes.
#
# Usage: tools/view_surgery_mouse.sh [TACTUS] [SCENE] [SECONDS] [extra tactus view options...]
#   TACTUS  default target/release/tactus; SCENE default scenes/surgery.toml; SECONDS default 30
# Needs Xvfb and xdotool. Prints the viewer's summary lines, the load average before and after, and the
# CPU seconds each of the viewer's threads used (sampled every 0.5 s: the last sample before it closed;
# `llvmpipe-N` are lavapipe's rasterizer threads, `tactus-sim-N` the simulation's pool, the unnamed main
# thread is the window);
# SHOT=path.png saves the last frame.
set -euo pipefail
tactus=${1:-target/release/tactus}
scene=${2:-scenes/surgery.toml}
secs=${3:-30}
shift $(( $# < 3 ? $# : 3 ))
display=:$(( 60 + $$ % 100 ))
tmp=$(mktemp -d)
Xvfb "$display" -screen 0 1280x800x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb 2>/dev/null; rm -rf "$tmp"' EXIT
for _ in $(seq 100); do [ -e "/tmp/.X11-unix/X${display#:}" ] && break; sleep 0.1; done
export DISPLAY=$display XDG_RUNTIME_DIR=$tmp
load0=$(cut -d' ' -f1-3 /proc/loadavg)
shot=()
[ -n "${SHOT:-}" ] && shot=(--screenshot "$SHOT")
"$tactus" view "$scene" --size 960x600 --exit-after "$secs" "${shot[@]}" "$@" >"$tmp/out" 2>"$tmp/err" &
view=$!
# Per-thread CPU (utime + stime, clock ticks) until the viewer closes: every 0.5 s a line a thread.
( while kill -0 $view 2>/dev/null; do
    for t in /proc/$view/task/*; do echo "${t##*/} $(cat $t/comm 2>/dev/null) $(awk '{print $14 + $15}' $t/stat 2>/dev/null)"; done >>"$tmp/threads"
    sleep 0.5; done ) &
for _ in $(seq 600); do grep -q "window open" "$tmp/err" 2>/dev/null && break; sleep 0.1; done
# Glide the cursor from (x0, y0) to (x1, y1) in n moves over s seconds.
glide() { local x0=$1 y0=$2 x1=$3 y1=$4 n=$5 s=$6 i; for i in $(seq "$n"); do
  xdotool mousemove $(( x0 + (x1 - x0) * i / n )) $(( y0 + (y1 - y0) * i / n )); sleep "$(echo "$s / $n" | bc -l)"; done; }
# The default camera of scenes/surgery.toml in a 960x600 window: the probe at about (232, 285), the loop's
# crest at about (400, 250). Slow moves: the coupling pulls the probe after the cursor in simulated time.
xdotool mousemove 232 285; sleep 1
xdotool mousedown 1
glide 232 285 232 330 30 4     # down onto the muscle
glide 232 330 232 260 20 3     # lift
xdotool mouseup 1
for _ in $(seq 5); do xdotool click 4; sleep 0.5; done   # push back along the line of sight, over the loop
xdotool mousemove 232 260; sleep 0.3
xdotool mousedown 1
glide 232 260 400 240 30 4     # over the loop
glide 400 240 400 290 40 6     # press it
sleep "$(( secs > 22 ? secs - 22 : 1 ))"
xdotool mouseup 1
wait $view || true
grep "^view:" "$tmp/out" || { cat "$tmp/out" "$tmp/err"; exit 1; }
echo "load average: $load0 before, $(cut -d' ' -f1-3 /proc/loadavg) after"
hz=$(getconf CLK_TCK)
# Each thread's last sample (the largest count: a thread that ended keeps its last), summed by name.
[ -s "$tmp/threads" ] && awk -v hz="$hz" 'NF == 3 && $3 > m[$1] { m[$1] = $3; n[$1] = $2 } END { for (t in m) c[n[t]] += m[t]; printf "threads (CPU s):"; for (k in c) if (c[k] > 0) printf " %s %.2f", k, c[k] / hz; print "" }' "$tmp/threads"
