#!/usr/bin/env bash
# The whole test suite: installs what is missing, then formatting, clippy
# and every test (each Vulkan test runs with validation and synchronization
# validation on lavapipe and fails on any message).
set -euo pipefail
mkdir -p target
cd "$(dirname "$0")/.."
source scripts/setup.sh
export NPR_VALIDATE=1
cargo fmt --all -- --check
cargo clippy --release --all-targets --quiet -- -D warnings
cargo test --release 2>&1 | tee target/test.log
# One closing line over all test binaries.
awk '/^test result:/ { p += $4; f += $6; i += $8 } END { printf "all tests: %d passed, %d failed, %d ignored\n", p, f, i }' target/test.log
