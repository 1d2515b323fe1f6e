#!/usr/bin/env bash
# Whole-garden fusion check (issue 4): render a full loop of the synthetic garden, fuse its GT
# depth and GT labels, and evaluate the mesh (paper Tables 4 and 5, 3DRMS protocol) four ways:
#   mesh.ply (everything fused, Background faces included), mesh.ply --drop-background,
#   submission.ply (3DRMS format: labels from face colours), and submission.ply with
#   --max-gt-distance 0.05 (Table 5 over the GT points within 5 cm of the mesh).
# Writes docs/results/fusion_loop.json (or $RESULT) with the numbers and the wall-clock times.
#
#   scripts/eval_fusion_loop.sh                         # build/ , 96 rig positions = one loop
#   BUILD=build-x WORK=/tmp/loop FRAMES=96 scripts/eval_fusion_loop.sh
#
# Environment: BUILD (build folder, default build), WORK (scratch folder for the dataset and the
# fused outputs, default /tmp/geosem_fusion_loop), FRAMES (rig positions, default 96: scene 0001's
# route is 24 m and the rig drives 0.25 m per frame, so frame 97 is back at frame 1), SCENE
# (default 0001), RESULT (output JSON), JOBS (ninja -j, default 2), KEEP=1 keeps WORK.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${BUILD:-build}
case "$BUILD" in /*) ;; *) BUILD="$ROOT/$BUILD" ;; esac
WORK=${WORK:-/tmp/geosem_fusion_loop}
FRAMES=${FRAMES:-96}
SCENE=${SCENE:-0001}
RESULT=${RESULT:-$ROOT/docs/results/fusion_loop.json}
JOBS=${JOBS:-2}

now() { date +%s.%N; }
elapsed() { python3 -c "import sys; print(round(float(sys.argv[2]) - float(sys.argv[1]), 2))" "$1" "$2"; }

echo "== build ($BUILD)"
t0=$(now)
cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
ninja -C "$BUILD" -j"$JOBS" geosem
t_build=$(elapsed "$t0" "$(now)")
G="$BUILD/geosem"

rm -rf "$WORK"
mkdir -p "$WORK"
LOAD_START=$(cut -d' ' -f1-3 /proc/loadavg)
echo "== synth: scene $SCENE, $FRAMES rig positions"
t0=$(now)
"$G" synth --scene "$SCENE" --env clear --frames "$FRAMES" --out "$WORK/data" --quiet
t_synth=$(elapsed "$t0" "$(now)")
SEQ="$WORK/data/clear_$SCENE"
GT="$WORK/data/model_10mm_$SCENE.ply"

echo "== fuse: GT depth + GT labels"
t0=$(now)
"$G" fuse --sequence "$SEQ" --depth gt --labels gt --voxel 0.03 --trunc 0.09 --range 0.5,5 --cams 0,2,4,6,8 \
  --out "$WORK/fused" --quiet
t_fuse=$(elapsed "$t0" "$(now)")

declare -A T_EVAL
run_eval() {  # name, mesh, extra flags...
  local name=$1 mesh=$2
  shift 2
  echo "== eval mesh: $name"
  local t
  t=$(now)
  "$G" eval mesh --mesh "$mesh" --gt "$GT" --json "$WORK/eval_$name.json" --quiet "$@"
  T_EVAL[$name]=$(elapsed "$t" "$(now)")
}
run_eval mesh "$WORK/fused/mesh.ply"
run_eval mesh_drop_background "$WORK/fused/mesh.ply" --drop-background
run_eval submission "$WORK/fused/submission.ply"
run_eval submission_near "$WORK/fused/submission.ply" --max-gt-distance 0.05

mkdir -p "$(dirname "$RESULT")"
python3 - "$WORK" "$RESULT" "$SCENE" "$FRAMES" "$t_build" "$t_synth" "$t_fuse" \
  "${T_EVAL[mesh]}" "${T_EVAL[mesh_drop_background]}" "${T_EVAL[submission]}" "${T_EVAL[submission_near]}" \
  "$(nproc)" "$LOAD_START" "$(cut -d' ' -f1-3 /proc/loadavg)" <<'EOF'
import json, os, sys, datetime
work, result, scene, frames = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
t_build, t_synth, t_fuse = map(float, sys.argv[5:8])
t_eval = dict(zip(["mesh", "mesh_drop_background", "submission", "submission_near"], map(float, sys.argv[8:12])))
machine = {"cores": int(sys.argv[12]), "load_average_start": sys.argv[13], "load_average_end": sys.argv[14]}
fuse = json.load(open(os.path.join(work, "fused", "timings.json")))
def scores(s):
    return {k: s[k] for k in ("total", "overall_accuracy", "mean_accuracy", "mean_iou")} | {
        "class_accuracy": {c["name"]: c["accuracy"] for c in s["per_class"] if c["gt_count"]},
        "class_iou": {c["name"]: c["iou"] for c in s["per_class"] if c["gt_count"] or c["pred_count"]}}
evals = {}
for name in t_eval:
    j = json.load(open(os.path.join(work, "eval_%s.json" % name)))
    t4 = j["table4"]
    part = lambda p: {"gt_to_rec_mean_m": p["gt_to_rec"]["mean"], "gt_to_rec_q90_m": p["gt_to_rec"]["quantile"],
                      "rec_to_gt_mean_m": p["rec_to_gt"]["mean"], "rec_to_gt_within_5cm": p["rec_to_gt"]["frac_below"]}
    e = {"mesh": os.path.basename(j["mesh"]), "options": {k: j["options"][k] for k in ("drop_background", "max_gt_distance_m")},
         "mesh_labels_from": j["mesh_labels_from"], "mesh_vertices_used": j["mesh_vertices_used"],
         "mesh_faces": j["mesh_faces"], "gt_points": j["gt_points"],
         "table4": {"full": part(t4["full"]), "cropped": part(t4["cropped"])},
         "table5": {"full": scores(j["table5"]["full"]), "cropped": scores(j["table5"]["cropped"]),
                    "gt_excluded": j["table5"]["gt_excluded"]},
         "table5_by_distance": j["table5_by_distance"],
         "rdms": {"accuracy_m": j["rdms"]["accuracy_m"], "completeness": j["rdms"]["completeness"]},
         "eval_wall_s": t_eval[name], "eval_stage_ms": j["timings_ms"]}
    evals[name] = e
out = {"what": "scripts/eval_fusion_loop.sh: synthetic garden, one full loop, GT depth + GT labels fused at 3 cm",
       "date_utc": datetime.datetime.utcnow().strftime("%Y-%m-%d %H:%M"),
       "scene": scene, "frames": frames, "cams": [0, 2, 4, 6, 8],
       "fuse": {k: fuse[k] for k in ("depth_maps", "integrate_ms_median", "mesh_ms", "filter_ms", "blocks",
                                     "voxels_observed", "bytes_per_voxel", "mesh_vertices", "mesh_faces",
                                     "submission_faces")},
       "wall_s": {"build": t_build, "synth": t_synth, "fuse": t_fuse}, "machine": machine,
       "eval": evals}
with open(result + ".tmp", "w") as f:
    json.dump(out, f, indent=2)
    f.write("\n")
os.replace(result + ".tmp", result)
print("wrote", result)
for name, e in evals.items():
    t5 = e["table5"]
    print("%-22s OA %.4f (cropped %.4f) macc %.4f mIoU %.4f excluded %d | rec->GT <5cm %.4f | completeness %.4f acc %.4f m"
          % (name, t5["full"]["overall_accuracy"], t5["cropped"]["overall_accuracy"], t5["full"]["mean_accuracy"],
             t5["full"]["mean_iou"], t5["gt_excluded"], e["table4"]["full"]["rec_to_gt_within_5cm"],
             e["rdms"]["completeness"], e["rdms"]["accuracy_m"]))
EOF
[ "${KEEP:-0}" = 1 ] || rm -rf "$WORK"
