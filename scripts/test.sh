#!/usr/bin/env bash
# Runs every test of jetcodesign. Sets up what the tests need first (Python reference
# libraries for cross-checks, front-end assets), so it works on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check -r tests/requirements.txt
./scripts/setup-assets.sh
node --test tests/browser/pareto.test.mjs
cargo test --workspace
