#!/usr/bin/env bash
# The main job: the dashboard on the built-in iRonCub-Mk3 model. Sets up the front-end assets
# (first run: npm + the meshcat wheel; later runs only refresh static/app), builds the release
# binary and starts `jetcodesign serve`, which prints the URL to open. Extra arguments go to
# `serve` (e.g. --port 8081, --db FILE, --host 0.0.0.0 with an access token). Ctrl-C stops the
# server; running studies resume on the next start.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup-assets.sh
cargo build --release --quiet
exec cargo run --release --quiet -- serve "$@"
