#!/usr/bin/env bash
# The main job on the built-in input: installs what is missing, builds, and
# stylizes the procedurally made demo scene (30 frames, 640x480) with the
# thesis style into a new folder under out/.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh
cargo build --release --quiet
# Never reuse a folder: out/demo, then out/demo-2, out/demo-3, ...
dest=out/demo; n=2
while [ -e "$dest" ]; do dest="out/demo-$n"; n=$((n + 1)); done
./target/release/npr-ar --validate stylize demo -o "$dest" --style "${1:-thesis}"
echo "demo frames written to $(pwd)/$dest (00000.png ... 00029.png)"
