#!/usr/bin/env bash
# Measures the control page: e-stop click → torque-off write (median, p99 over $RUNS
# shows, default 20), the page's update rate, the CPU cost of --ui, and saves the
# screenshots docs/control-page.png and docs/control-page-phone.png.
# Needs chromium and chromium-driver (.ci/setup). About 4 minutes on the 2-core box.
set -euo pipefail
cd "$(dirname "$0")/../.."
export RAYON_NUM_THREADS=1
cargo build --release -p firmware-host --bin mathdance
cargo run --release -p mathdance-e2e --example control_page_bench
