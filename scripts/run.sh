#!/usr/bin/env bash
# The main job on the built-in iRonCub-Mk3 model. Until the dashboard lands this generates the
# 5000 designs, clusters them into 100 representatives and prints the summary.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --quiet -- designs run --count 5000 --k 100 --seed 1 --out-dir target/jetcodesign "$@"
