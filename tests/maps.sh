#!/usr/bin/env bash
# Maps that last (issue 19) through the CLI: a run continued from its saved map (--map-in) equals
# the run of all frames (voxel data bit for bit, mesh byte for byte); `map mesh` gives the mesh
# `run` wrote; `map merge` of two disjoint halves has the whole run's blocks and voxels; `map
# raster` and `map query` write what they promise; and every bad input is one line, exit 2, the
# input map untouched.
#   maps.sh <geosem binary>
set -uo pipefail
B=$1
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cd "$T"
export OMP_WAIT_POLICY=PASSIVE
FAILS=0
fail() { echo "FAIL: $*"; FAILS=$((FAILS + 1)); }
info() { "$B" map info --map "$1" --json | python3 -c "import json,sys; j=json.load(sys.stdin); print(j['$2'])"; }

"$B" synth --scene 5 --frames 4 --width 160 --height 120 --out data --quiet >/dev/null || { echo "synth failed"; exit 1; }
S=data/clear_0005
R="run --sequence $S --depth gt --labels gt --no-eval --save-frames 0 --quiet"
# shellcheck disable=SC2086
"$B" $R --out full >/dev/null 2>&1 || fail "run failed"
# shellcheck disable=SC2086
"$B" $R --last-frame 2 --out part1 >/dev/null 2>&1 || fail "run of the first half failed"
# shellcheck disable=SC2086
"$B" $R --first-frame 3 --map-in part1/map.gstsdf --out cont >/dev/null 2>&1 || fail "run --map-in failed"
# shellcheck disable=SC2086
"$B" $R --first-frame 3 --out part2 >/dev/null 2>&1 || fail "run of the second half failed"

[ "$(info full/map.gstsdf voxel_data_crc32)" = "$(info cont/map.gstsdf voxel_data_crc32)" ] || fail "a continued map differs from the map of all frames"
cmp -s full/mesh.ply cont/mesh.ply || fail "a continued run's mesh differs from the run of all frames"
[ "$("$B" map info --map cont/map.gstsdf --json | python3 -c "import json,sys; print(len(json.load(sys.stdin)['provenance']))")" = 2 ] || fail "the continued map does not list both runs"
"$B" map mesh --map full/map.gstsdf --out m.ply >/dev/null || fail "map mesh failed"
cmp -s m.ply full/mesh.ply || fail "map mesh at the run's settings differs from the run's mesh.ply"
"$B" map mesh --map full/map.gstsdf --out hedge.ply --class hedge >/dev/null || fail "map mesh --class hedge failed"
"$B" map merge --map part1/map.gstsdf --map part2/map.gstsdf --out merged.gstsdf >/dev/null || fail "map merge failed"
[ "$(info merged.gstsdf blocks)" = "$(info full/map.gstsdf blocks)" ] && [ "$(info merged.gstsdf voxels_observed)" = "$(info full/map.gstsdf voxels_observed)" ] ||
  fail "merging two halves does not give the whole run's blocks and voxels"
"$B" map raster --map full/map.gstsdf --out top.png >/dev/null || fail "map raster failed"
python3 -c "import json; j=json.load(open('top.json')); assert j['width'] > 50 and j['resolution_m'] == 0.05 and j['classes']" || fail "raster world file"
printf 'x,y,z\n5,8,0.5\n500,500,500\n' > q.csv
"$B" map query --map full/map.gstsdf --points q.csv --out q_out.csv --class Hedge >/dev/null || fail "map query failed"
python3 - <<'PY' || fail "query output"
import csv
rows = list(csv.DictReader(open('q_out.csv')))
assert list(rows[0].keys())[:6] == ['x', 'y', 'z', 'distance_m', 'nearest_class', 'class_distance_m'], rows[0].keys()
assert rows[0]['distance_known'] == '1' and float(rows[0]['distance_m']) < 2, rows[0]
assert rows[1]['nearest_class'] == 'unknown' and float(rows[1]['distance_m']) == 2.0 and rows[1]['distance_known'] == '0', rows[1]
PY

# The distance field on a garden: the ESDF (default) against the exact k-d tree distances over the
# same mesh, at 3000 random points over the garden: within one voxel for >= 99 % of the points
# within the maximum distance, per class too; `map esdf` writes its slice and statistics.
python3 - <<'PY'
import random
random.seed(5)
with open('qr.csv', 'w') as f:
    f.write('x,y,z\n')
    for _ in range(3000):
        f.write('%.4f,%.4f,%.4f\n' % (random.uniform(0, 12), random.uniform(0, 12), random.uniform(-0.2, 2.5)))
PY
"$B" map query --map full/map.gstsdf --points qr.csv --out qe.csv --class Hedge --max-distance 1 >/dev/null || fail "map query (esdf) failed"
"$B" map query --map full/map.gstsdf --points qr.csv --out qx.csv --class Hedge --max-distance 1 --method exact >/dev/null || fail "map query --method exact failed"
python3 - <<'PY' || fail "the ESDF is not within a voxel of the exact distance"
import csv
e = list(csv.DictReader(open('qe.csv'))); x = list(csv.DictReader(open('qx.csv')))
assert len(e) == len(x) == 3000
for col, known in (('distance_m', 'distance_known'), ('class_distance_m', 'class_distance_known')):
    pairs = [(float(a[col]), float(b[col])) for a, b in zip(e, x) if b[known] == '1']
    within = sum(abs(abs(a) - abs(b)) <= 0.03 for a, b in pairs)
    print('ESDF %s: %d of %d within one voxel of the exact distance' % (col, within, len(pairs)))
    assert len(pairs) > 300 and within >= 0.99 * len(pairs), (within, len(pairs))
PY
"$B" map esdf --map full/map.gstsdf --class Hedge --max-distance 0.6 --out esdf.png --json esdf_stats.json --compare-exact >/dev/null || fail "map esdf failed"
python3 -c "
import json; j = json.load(open('esdf_stats.json')); w = json.load(open('esdf.json'))
assert j['voxels'] > 1000 and j['exact']['fraction_within_voxel'] >= 0.99 and j['class'] == 'Hedge', j
assert w['width'] > 10 and w['resolution_m'] == 0.03 and w['max_distance_m'] == 0.6, w" || fail "map esdf statistics or world file"
[ -s esdf.png ] || fail "map esdf wrote no slice image"

# The report shows the saved map from above beside the GT on the same grid, and map info's numbers.
"$B" report --run full --out rep --no-viewer --quiet >/dev/null 2>&1 || fail "report on a run with a map failed"
grep -q "Whole garden: the saved map from above" rep/index.html && [ -s rep/img/run0_garden_classes.png ] && [ -s rep/img/run0_garden_gt.png ] ||
  fail "the report has no whole-garden view"
grep -q "observed voxels: Hedge" rep/index.html || fail "the report does not show map info's per-class numbers"

# Bad input: one line, exit 2, the input map untouched.
cp full/map.gstsdf keep.gstsdf
SUM=$(sha1sum keep.gstsdf)
refuse() {
  local name=$1 pattern=$2
  shift 2
  "$@" >out.txt 2>err.txt
  local rc=$?
  [ $rc -eq 2 ] || fail "$name: exit $rc ($(cat err.txt))"
  [ "$(grep -c . err.txt)" -le 1 ] || fail "$name: more than one line: $(cat err.txt)"
  grep -qE -- "$pattern" err.txt || fail "$name: '$(cat err.txt)' does not match '$pattern'"
  [ "$(sha1sum keep.gstsdf)" = "$SUM" ] || fail "$name: the input map changed"
  echo "| $name | \`geosem${*#"$B"}\` | $(cat err.txt) |"
}
head -c 1000 keep.gstsdf > cut.gstsdf
refuse "map info: truncated map" "cut.gstsdf: truncated map file" "$B" map info --map cut.gstsdf
cp keep.gstsdf flip.gstsdf && printf '\x55' | dd of=flip.gstsdf bs=1 seek=5000 conv=notrunc 2>/dev/null
refuse "map mesh: damaged map (checksum)" "flip.gstsdf: checksum mismatch" "$B" map mesh --map flip.gstsdf --out x.ply
cp keep.gstsdf ver.gstsdf && printf '\x07' | dd of=ver.gstsdf bs=1 seek=8 conv=notrunc 2>/dev/null
refuse "map info: another format version" "ver.gstsdf: map format version 7 is not supported" "$B" map info --map ver.gstsdf
# shellcheck disable=SC2086
refuse "run --map-in at another voxel size" "the map was fused with --voxel 0.03, this run gives 0.05" "$B" $R --map-in keep.gstsdf --voxel 0.05 --out c2
# shellcheck disable=SC2086
refuse "run --map-in with Bayesian fusion of an averaged map" "classes by average, this run by bayesian" "$B" $R --map-in keep.gstsdf --bayes --out c3
# shellcheck disable=SC2086
refuse "run --map-in is the output map" "--out's map full/map.gstsdf is the input --map-in full/map.gstsdf" "$B" $R --map-in full/map.gstsdf --out full --overwrite
cmp -s full/map.gstsdf keep.gstsdf || fail "run --map-in over its own output changed the map"
refuse "map mesh --class not in the map" "--class 'Sky': " "$B" map mesh --map keep.gstsdf --out x.ply --class Sky
printf 'x,y,z\n1,2,3\n1,two,3\n' > bad.csv
refuse "map esdf: a class not in the map" "--class 'Sky': " "$B" map esdf --map keep.gstsdf --class Sky
refuse "map esdf: --max-distance not positive" "--max-distance must be > 0" "$B" map esdf --map keep.gstsdf --max-distance -1
refuse "map query: a point that is not numbers" "bad.csv:3: expected three finite numbers x,y,z, got '1,two,3'" "$B" map query --map keep.gstsdf --points bad.csv --out qb.csv
"$B" synth --scene 6 --frames 1 --width 160 --height 120 --out data6 --quiet >/dev/null
"$B" fuse --sequence data6/clear_0006 --voxel 0.05 --out f5 --quiet --min-weight 1 >/dev/null 2>&1
refuse "map merge of maps of different voxel sizes" "f5/map.gstsdf: voxel size 0.05 m, the first map's is 0.03 m" "$B" map merge --map keep.gstsdf --map f5/map.gstsdf --out bad_merge.gstsdf
[ ! -e bad_merge.gstsdf ] || fail "a refused merge wrote its output"
refuse "map merge of maps fused with other settings" "fused with max_weight" "$B" map merge --map keep.gstsdf --map "$(
  "$B" fuse --sequence $S --max-weight 64 --out f64 --quiet --min-weight 1 >/dev/null 2>&1; echo f64/map.gstsdf)" --out bad2.gstsdf
"$B" fuse --sequence data6/clear_0006 --out f6 --quiet --min-weight 1 >/dev/null 2>&1
refuse "map merge of maps of two gardens (two world frames)" "f6/map.gstsdf: a map of garden 0006, keep.gstsdf is of garden 0005" "$B" map merge --map keep.gstsdf --map f6/map.gstsdf --out bad3.gstsdf
echo "maps: $FAILS failures"
[ "$FAILS" -eq 0 ]
