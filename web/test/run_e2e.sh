#!/usr/bin/env bash
# ctest report/browser: a tiny synthetic garden -> fuse -> eval mesh -> geosem report (one run,
# and two runs side by side), then opens both reports in headless Chromium (report_e2e.mjs); then
# a 301 088-triangle synthetic mesh, to check and time the level of detail drawn while moving.
# Exit 77 (ctest: skipped) with the reason when Chromium, node or web/node_modules is absent.
# Artifacts (screenshots, reports, browser_summary.json) stay in ARTIFACT_DIR.
#   run_e2e.sh GEOSEM_BINARY ARTIFACT_DIR
set -euo pipefail
bin=$1
art=$2
web=$(cd "$(dirname "$0")/.." && pwd)
chromium=${GEOSEM_CHROMIUM:-/usr/bin/chromium}
skip() { echo "SKIPPED: $*"; exit 77; }
[ -x "$chromium" ] || skip "$chromium not found (apt-get install chromium, or scripts/install-deps.sh)"
command -v node >/dev/null || skip "node not found (apt-get install nodejs npm)"
[ -d "$web/node_modules/playwright-core" ] || skip "web/node_modules is missing (the build runs npm ci when npm is found)"
viewer=$(dirname "$bin")/web/viewer.js
[ -f "$viewer" ] || skip "viewer bundle $viewer not built (target geosem_web)"

rm -rf "$art"
mkdir -p "$art"
"$bin" synth --scene 1 --env clear --frames 1 --width 320 --height 240 --ao-samples 0 --gt-spacing 0.02 \
  --out "$art/data" --quiet >/dev/null
"$bin" fuse --sequence "$art/data/clear_0001" --depth gt --labels gt --voxel 0.05 --min-weight 1 \
  --out "$art/run" --quiet >/dev/null
"$bin" eval mesh --mesh "$art/run/mesh.ply" --gt "$art/data/model_10mm_0001.ply" --heatmaps "$art/run/heat" \
  --json "$art/run/submission.eval.json" --density 2000 --quiet >/dev/null
"$bin" report --run "$art/run" --sequence "$art/data/clear_0001" --out "$art/report" --quiet
"$bin" report --run "$art/run" --run "$art/run" --name A --name B --out "$art/compare" --quiet
mkdir -p "$art/single" "$art/side_by_side"
node "$web/test/report_e2e.mjs" "$art/report" "$art/run/mesh.ply" "$art/single"
node "$web/test/report_e2e.mjs" "$art/compare" "$art/run/mesh.ply" "$art/side_by_side"
# A ~300k-triangle mesh (389 x 389 grid, 301 088 triangles): the level of detail while moving.
mkdir -p "$art/big/run" "$art/big/browser"
node "$web/test/make_grid_ply.mjs" "$art/big/run/mesh.ply" 388 >/dev/null
"$bin" manifest --dir "$art/big/run" >/dev/null  # a mesh made outside geosem: adopt it
"$bin" report --run "$art/big/run" --out "$art/big/report" --frames 0 --quiet
node "$web/test/report_e2e.mjs" "$art/big/report" "$art/big/run/mesh.ply" "$art/big/browser" --orbit 20 --expect-lod
echo "screenshots: $art/single/*.png $art/side_by_side/*.png"
