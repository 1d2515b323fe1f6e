#!/usr/bin/env bash
# The ESDF (geosem map esdf) over a whole-loop map against SciPy's Euclidean distance transform
# (scipy.ndimage.distance_transform_edt) on the same occupancy grid and against a k-d tree over
# the same surface points, in one run, beside the machine's SGEMM GFLOP/s (NumPy) as the
# reference figure. Writes docs/results/esdf/<name>.json and prints a table row.
#   scripts/bench_esdf.sh MAP [CLASS|all] [MAX_DISTANCE_M] [REPS]
#   scripts/bench_esdf.sh ../geosem-loop/run_0288_clear/map.gstsdf Hedge 1.0 3
# (scripts/loop.sh makes whole-loop maps.) Needs python3-scipy (scripts/install-deps.sh --bench).
set -euo pipefail
cd "$(dirname "$0")/.."
MAP=$1
CLASS=${2:-all}
MAXD=${3:-1.0}
REPS=${4:-3}
B=${GEOSEM:-build/geosem}
OUT=${OUT:-docs/results/esdf}
export OMP_WAIT_POLICY=PASSIVE
scripts/install-deps.sh --bench >/dev/null
[ -x "$B" ] || { echo "bench_esdf.sh: build geosem first ($B)"; exit 2; }
mkdir -p "$OUT"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
NAME=$(basename "$(dirname "$MAP")")_${CLASS}_${MAXD}m
CLS=()
[ "$CLASS" = all ] || CLS=(--class "$CLASS")
# geosem: REPS builds (median), the last one also against the k-d tree, exporting the grid.
for r in $(seq 1 "$REPS"); do
  extra=()
  [ "$r" -eq "$REPS" ] && extra=(--compare-exact --export-occupancy "$T/occ.npy" --export-sample "$T/sample.csv" --out "$OUT/${NAME}_slice.png")
  /usr/bin/time -f "%M" -o "$T/rss_$r" "$B" map esdf --map "$MAP" "${CLS[@]}" --max-distance "$MAXD" --json "$T/esdf_$r.json" "${extra[@]}"
done
VOX=$(python3 -c "import json; print(json.load(open('$T/esdf_1.json'))['voxel_size_m'])")
/usr/bin/python3 bench/esdf_scipy.py "$T/occ.npy" "$T/sample.csv" "$(python3 -c "print($MAXD / $VOX)")" "$REPS" "$T/scipy.json" >/dev/null
python3 - "$T" "$REPS" "$OUT/$NAME.json" "$MAP" <<'PY'
import json, statistics, subprocess, sys
t, reps, out, map_path = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
runs = [json.load(open(f'{t}/esdf_{r}.json')) for r in range(1, reps + 1)]
rss = [int(open(f'{t}/rss_{r}').read().split()[-1]) / 1024 for r in range(1, reps + 1)]
sc = json.load(open(f'{t}/scipy.json'))
cpu = next((l.split(':', 1)[1].strip() for l in subprocess.run(['lscpu'], capture_output=True, text=True).stdout.splitlines()
            if l.startswith('Model name')), 'unknown')
last = runs[-1]
esdf_ms = statistics.median(r['build_ms'] for r in runs)
res = {
    'map': map_path, 'class': last['class'], 'max_distance_m': last['max_distance_m'], 'voxel_size_m': last['voxel_size_m'],
    'cpu': cpu, 'sgemm_gflops': sc['sgemm_gflops'],
    'esdf': {'build_ms_median': esdf_ms, 'build_ms_all': [r['build_ms'] for r in runs], 'voxels': last['voxels'],
             'blocks': last['blocks'], 'sites': last['sites'], 'memory_mb': last['memory_bytes'] / 1e6,
             'process_peak_rss_mb_median': statistics.median(rss)},
    'against_exact_kd_tree': last['exact'],
    'scipy': sc,
    'scipy_over_esdf': sc['scipy_edt_s_median'] * 1000 / esdf_ms,
    'kd_tree_over_esdf': last['exact']['kd_all_voxels_ms'] / esdf_ms,
}
json.dump(res, open(out, 'w'), indent=2)
print(f"| {map_path} | {res['class']} | {res['max_distance_m']} m | {last['sites']} | {last['voxels']/1e6:.1f} M in {last['blocks']} blocks, "
      f"{res['esdf']['memory_mb']:.0f} MB | {esdf_ms/1000:.2f} s | {sc['grid_voxels']/1e6:.0f} M voxels: {sc['scipy_edt_s_median']:.2f} s, "
      f"{sc['scipy_peak_rss_mb']:.0f} MB (x{res['scipy_over_esdf']:.1f}) | {last['exact']['kd_all_voxels_ms']/1000:.2f} s (x{res['kd_tree_over_esdf']:.1f}) | "
      f"{100*last['exact']['fraction_within_voxel']:.3f} % / {100*last['exact']['fraction_equal']:.2f} % / worst {last['exact']['worst_voxels']:.3f} | "
      f"{100*sc['sample_fraction_within_one_voxel']:.2f} % | {cpu}, SGEMM {sc['sgemm_gflops']:.0f} GFLOP/s |")
PY
