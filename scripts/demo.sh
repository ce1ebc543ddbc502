#!/usr/bin/env bash
# The main job on the built-in input: installs what is missing, builds, and
# runs the live AR loop (`npr-ar live`).
# - With a display (DISPLAY or WAYLAND_DISPLAY set): opens the window on the
#   first camera, or on the built-in demo scene when there is none; F1 lists
#   the keys, Esc quits. Arguments are passed on (e.g. --style oil).
# - Without one (a server, CI): runs the same loop on the demo scene in a
#   virtual X server (Xvfb): first 60 frames with validation and
#   synchronization validation (the pass/fail: any message fails), then 300
#   frames without it (validation roughly halves lavapipe's frame rate, so
#   the speed is measured without), writing a screenshot, the timing summary
#   and a Chrome trace to a new folder under out/.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh
cargo build --release --quiet
bin=./target/release/npr-ar
if [ -n "${DISPLAY:-}" ] || [ -n "${WAYLAND_DISPLAY:-}" ]; then
  exec "$bin" live "$@"
fi
# Never reuse a folder: out/live, then out/live-2, out/live-3, ...
dest=out/live; n=2
while [ -e "$dest" ]; do dest="out/live-$n"; n=$((n + 1)); done
mkdir -p "$dest"
d=99
while [ -e "/tmp/.X11-unix/X$d" ] || [ -e "/tmp/.X$d-lock" ]; do d=$((d + 1)); done
Xvfb ":$d" -screen 0 1280x1024x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb 2>/dev/null || true' EXIT
for _ in $(seq 100); do [ -e "/tmp/.X11-unix/X$d" ] && break; sleep 0.05; done
echo "no display: running the live loop on the demo scene in a virtual X server (:$d)" >&2
DISPLAY=":$d" "$bin" --validate live --source demo --frames 60 "$@"
echo "validated run passed; now 300 frames without validation, for the timing" >&2
DISPLAY=":$d" "$bin" live --source demo --frames 300 "$@" \
  --screenshot-at 150 "$dest/frame-150.png" \
  --summary-json "$dest/summary.json" --trace "$dest/trace.json"
echo "live demo written to $(pwd)/$dest: frame-150.png, summary.json, trace.json (open in https://ui.perfetto.dev)"
