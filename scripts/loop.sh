#!/usr/bin/env bash
# Whole gardens (issue 19): one loop of each garden's paved route, mapped in one run, measured.
#   scripts/loop.sh OUT [FRAMES] [GARDENS] [LIGHTINGS]
#   e.g. scripts/loop.sh ../geosem-loop 100 "288 301" "clear twilight"
# For every garden x lighting: renders FRAMES rig positions spaced so that they cover the route
# loop once (geosem synth prints the loop length), runs the online pipeline at its defaults
# (network depth and labels; peak RSS with /usr/bin/time), runs GT depth + GT labels through the
# same settings (the completeness a perfect depth would reach), and reports 3DRMS accuracy and
# completeness over the whole GT cloud, wall time, the per-pair time of the first and the last
# fifth of the stream, the mesh stage's time and blocks re-meshed in each fifth, peak RSS, map
# size and bytes per allocated voxel, and the top-down class raster (map raster). Results:
# OUT/loop_results.json, OUT/loop_results.md, OUT/<garden>_<lighting>_top.png. Gardens 0288 and
# 0301-0303 are held out from the network's training.
set -euo pipefail
OUT=${1:?usage: scripts/loop.sh OUT [FRAMES] [GARDENS] [LIGHTINGS]}
FRAMES=${2:-100}
GARDENS=${3:-288 301}
LIGHTINGS=${4:-clear twilight}
REPO=$(cd "$(dirname "$0")/.." && pwd)
B=${GEOSEM:-$REPO/build/geosem}
MODEL=${GEOSEM_LOOP_MODEL:-$REPO/models/multitask_sgbm.pt}
mkdir -p "$OUT"
export OMP_WAIT_POLICY=PASSIVE
CPU=$(lscpu | sed -n 's/^Model name:[ \t]*//p' | head -1)
for g in $GARDENS; do
  for e in $LIGHTINGS; do
    name=$(printf '%04d_%s' "$g" "$e")
    seq=$OUT/data_$name/${e}_$(printf '%04d' "$g")
    if [ ! -f "$seq/geosem-manifest.json" ]; then
      loop=$("$B" synth --scene "$g" --env "$e" --frames 1 --width 32 --height 24 --no-gt --out "$OUT/probe_$name" --quiet |
             sed -n 's/^route: a \([0-9.]*\) m loop.*/\1/p')
      rm -rf "$OUT/probe_$name"
      step=$(python3 -c "print(round($loop / $FRAMES, 4))")
      echo "[loop] $name: route loop $loop m, $FRAMES rig positions $step m apart"
      "$B" synth --scene "$g" --env "$e" --frames "$FRAMES" --step "$step" --out "$OUT/data_$name" --quiet
    fi
    if [ ! -f "$OUT/run_$name/geosem-manifest.json" ] || ! grep -q mesh_faces "$OUT/run_$name/timings.json"; then
      /usr/bin/time -v "$B" run --sequence "$seq" --model "$MODEL" --save-frames 2 --out "$OUT/run_$name" --overwrite \
        --quiet 2> "$OUT/run_$name.time" | tail -3
    fi
    if [ ! -f "$OUT/gt_$name/geosem-manifest.json" ]; then
      "$B" run --sequence "$seq" --depth gt --labels gt --save-frames 0 --out "$OUT/gt_$name" --overwrite --quiet | tail -1
    fi
    "$B" map info --map "$OUT/run_$name/map.gstsdf" --json > "$OUT/run_$name.mapinfo.json"
    "$B" map raster --map "$OUT/run_$name/map.gstsdf" --out "$OUT/${name}_top.png" > /dev/null
  done
done
python3 - "$OUT" "$FRAMES" "$CPU" $GARDENS -- $LIGHTINGS <<'PY'
import json, os, re, statistics, sys
out, frames, cpu = sys.argv[1], int(sys.argv[2]), sys.argv[3]
rest = sys.argv[4:]
gardens, lightings = rest[:rest.index('--')], rest[rest.index('--') + 1:]
rows = []
for g in gardens:
    for e in lightings:
        name = '%04d_%s' % (int(g), e)
        run, gt = os.path.join(out, 'run_' + name), os.path.join(out, 'gt_' + name)
        t = json.load(open(os.path.join(run, 'timings.json')))
        ev = json.load(open(os.path.join(run, 'submission.eval.json')))['rdms']
        evg = json.load(open(os.path.join(gt, 'submission.eval.json')))['rdms']
        r = json.load(open(os.path.join(run, 'run.json')))
        info = json.load(open(os.path.join(out, 'run_%s.mapinfo.json' % name)))
        rss = int(re.search(r'Maximum resident set size \(kbytes\): (\d+)', open(os.path.join(out, 'run_%s.time' % name)).read()).group(1))
        iv, mesh, mb = t['frame_interval_ms'], t['mesh_ms'], t['mesh_blocks']
        mf = t.get('mesh_faces') or [0] * len(mesh)  # runs before mesh_faces was written have none
        n = len(iv); f = max(1, n // 5)
        med = lambda v: statistics.median(v)
        row = {
            'garden': int(g), 'lighting': e, 'rig_positions': frames, 'pairs': t['pairs'],
            'rdms_accuracy_m': ev['accuracy_m'], 'completeness': ev['completeness'],
            'gt_depth_rdms_accuracy_m': evg['accuracy_m'], 'gt_depth_completeness': evg['completeness'],
            'completeness_of_gt_depths': ev['completeness'] / evg['completeness'],
            'stream_s': t['stream_ms'] / 1000, 'per_pair_ms': t['per_pair_ms'],
            'per_pair_ms_first_fifth': med(iv[:f]), 'per_pair_ms_last_fifth': med(iv[-f:]),
            'last_over_first': med(iv[-f:]) / med(iv[:f]),
            'mesh_ms_first_fifth': med(mesh[:f]), 'mesh_ms_last_fifth': med(mesh[-f:]),
            'mesh_blocks_first_fifth': med(mb[:f]), 'mesh_blocks_last_fifth': med(mb[-f:]),
            'mesh_faces_first_fifth': med(mf[:f]), 'mesh_faces_last_fifth': med(mf[-f:]),
            'mesh_ns_per_face_first_fifth': med([1e6 * m / x for m, x in zip(mesh[:f], mf[:f]) if x] or [0]),
            'mesh_ns_per_face_last_fifth': med([1e6 * m / x for m, x in zip(mesh[-f:], mf[-f:]) if x] or [0]),
            'stereo_ms_median': med(t['stereo_ms']), 'net_ms_median': med(t['net_ms']),
            'peak_rss_mb': rss / 1024, 'map_blocks': info['blocks'], 'map_memory_mb': info['memory_bytes'] / 1e6,
            'bytes_per_allocated_voxel': info['memory_bytes'] / info['voxels_allocated'],
            'voxels_observed': info['voxels_observed'], 'mesh_faces': r['mesh_faces'],
        }
        rows.append(row)
res = {'cpu': cpu, 'frames': frames, 'rows': rows,
       'definitions': 'per-pair time = interval between consecutive pairs leaving the pipeline (timings.json frame_interval_ms), '
                      'median over the first and the last fifth of the stream; 3DRMS accuracy (90 % quantile of mesh->GT) and '
                      'completeness (GT points within 5 cm) over the whole GT cloud; GT depth = GT depth and labels through the same settings'}
json.dump(res, open(os.path.join(out, 'loop_results.json'), 'w'), indent=2)
md = ['# Whole-garden loops (%d rig positions, %s)' % (frames, cpu), '',
      'Reference measured in the same run: SGBM (the stereo stage) and network medians per pair.', '',
      '| garden | lighting | pairs | 3DRMS acc. | completeness | GT depth: acc. / compl. | of GT depth\'s | wall | per pair first / last fifth | SGBM / net ms | mesh ms (blocks, faces) first / last fifth | mesh ns per face first / last | peak RSS | map | B / voxel |',
      '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
for r in rows:
    md.append('| %04d | %s | %d | %.4f m | %.1f %% | %.4f m / %.1f %% | %.0f %% | %.0f s | %.0f / %.0f ms (x%.2f) | %.0f / %.0f | %.1f (%d, %d) / %.1f (%d, %d) | %.0f / %.0f | %.0f MB | %d blocks, %.0f MB | %.1f |' % (
        r['garden'], r['lighting'], r['pairs'], r['rdms_accuracy_m'], 100 * r['completeness'], r['gt_depth_rdms_accuracy_m'],
        100 * r['gt_depth_completeness'], 100 * r['completeness_of_gt_depths'], r['stream_s'], r['per_pair_ms_first_fifth'],
        r['per_pair_ms_last_fifth'], r['last_over_first'], r['stereo_ms_median'], r['net_ms_median'], r['mesh_ms_first_fifth'], r['mesh_blocks_first_fifth'],
        r['mesh_faces_first_fifth'], r['mesh_ms_last_fifth'], r['mesh_blocks_last_fifth'], r['mesh_faces_last_fifth'],
        r['mesh_ns_per_face_first_fifth'], r['mesh_ns_per_face_last_fifth'], r['peak_rss_mb'], r['map_blocks'], r['map_memory_mb'],
        r['bytes_per_allocated_voxel']))
open(os.path.join(out, 'loop_results.md'), 'w').write('\n'.join(md) + '\n')
print('\n'.join(md))
PY
