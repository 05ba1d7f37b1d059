#!/usr/bin/env bash
# Puts the dashboard's front-end assets where `jetcodesign serve` serves them (static/):
#   static/vendor/plotly.min.js   from npm (plotly.js-dist-min, pinned in web/package-lock.json)
#   static/vendor/meshcat.min.js  from PyPI (meshcat 0.3.2's viewer bundle)
#   static/app/                   the page scripts and style sheet, copied from web/src/
# Everything under static/ is generated (git-ignored); nothing is fetched at run time.
# Safe to re-run: npm and pip run only when their package is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

MESHCAT_VERSION=0.3.2
PYTHON=${PYTHON:-python3}

need() {
  command -v "$1" >/dev/null 2>&1 || { echo "setup-assets: '$1' is needed ($2)" >&2; exit 1; }
}

# Plotly (and playwright-core for the browser test) from web/package-lock.json.
if [ ! -f web/node_modules/plotly.js-dist-min/plotly.min.js ] \
   || [ ! -f web/node_modules/playwright-core/package.json ] \
   || [ web/package-lock.json -nt web/node_modules/.package-lock.json ]; then
  need npm "Node.js 20 with npm: apt-get install nodejs npm"
  (cd web && npm ci --no-audit --no-fund --loglevel=error)
fi

# The meshcat viewer bundle ships inside the Python package.
meshcat_dir() {
  "$PYTHON" - <<PY 2>/dev/null
import importlib.metadata as m, os
import meshcat
assert m.version("meshcat") == "$MESHCAT_VERSION", m.version("meshcat")
print(os.path.dirname(meshcat.__file__))
PY
}
if ! dir=$(meshcat_dir); then
  need "$PYTHON" "Python 3 with pip"
  "$PYTHON" -m pip install --quiet --disable-pip-version-check "meshcat==$MESHCAT_VERSION"
  dir=$(meshcat_dir) || { echo "setup-assets: meshcat $MESHCAT_VERSION did not install" >&2; exit 1; }
fi
bundle="$dir/viewer/dist/main.min.js"
[ -f "$bundle" ] || { echo "setup-assets: $bundle is missing from the meshcat package" >&2; exit 1; }

mkdir -p static/vendor static/app
cp web/node_modules/plotly.js-dist-min/plotly.min.js static/vendor/plotly.min.js
cp "$bundle" static/vendor/meshcat.min.js
# Mirror web/src exactly (a script deleted there must not linger in static/app).
rm -rf static/app.tmp
cp -R web/src static/app.tmp
rm -rf static/app
mv static/app.tmp static/app
echo "setup-assets: static/vendor (plotly $(node -p "require('./web/node_modules/plotly.js-dist-min/package.json').version" 2>/dev/null || echo '?'), meshcat $MESHCAT_VERSION) and static/app ready"
