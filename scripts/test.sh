#!/usr/bin/env bash
# The whole test suite: installs what is missing, then formatting, clippy
# and every test (each Vulkan test runs with validation and synchronization
# validation on lavapipe and fails on any message).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh
export NPR_VALIDATE=1
cargo fmt --all -- --check
cargo clippy --release --all-targets --quiet -- -D warnings
cargo test --release
