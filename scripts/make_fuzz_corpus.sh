#!/usr/bin/env bash
# Writes the fuzzers' seed corpus (fuzz/corpus/<target>/): small real files from ../shared/data and
# small outputs of geosem itself. Run once; the corpus is committed.
#   scripts/make_fuzz_corpus.sh [geosem binary]
set -euo pipefail
cd "$(dirname "$0")/.."
B=${1:-build/geosem}
S=../shared/data
C=fuzz/corpus
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
rm -rf "$C"
mkdir -p "$C"/{fuzz_png,fuzz_ply,fuzz_pfm,fuzz_cam_txt,fuzz_calib_txt,fuzz_dmap,fuzz_map,fuzz_scores,fuzz_manifest}
"$B" synth --scene 5 --frames 1 --width 32 --height 24 --gt-spacing 0.5 --out "$T/d" --quiet >/dev/null
Q="$T/d/clear_0005"
cp "$Q/vcam_0/vcam_0_f00001_undist.png" "$C/fuzz_png/synth_rgb.png"
cp "$Q/vcam_0/vcam_0_f00001_gtr.png" "$C/fuzz_png/synth_labels_palette.png"
cp "$S/3drms/real-2017-sample/uvc_camera_cam_0_f00140_gtr.png" "$C/fuzz_png/real2017_labels.png"
cp "$S/rgbd/7scenes-frames-150-199/frame-000150.depth.png" "$C/fuzz_png/7scenes_depth16.png"
for k in 0 3; do cp "$Q/vcam_$k/vcam_${k}_f00001_cam.txt" "$C/fuzz_cam_txt/"; done
# cam.txt / dmap targets: two leading bytes give the image size (cam: x8; dmap: as is).
for f in "$C"/fuzz_cam_txt/*; do { printf '\x04\x03'; cat "$f"; } > "$f.seed" && mv "$f.seed" "$f"; done
{ printf '\x20\x18'; cat "$Q/vcam_0/vcam_0_f00001_dmap.bin"; } > "$C/fuzz_dmap/synth_32x24_dmap.bin"
cp "$S/stereo/middlebury2014-motorcycle-quarter/calib.txt" "$C/fuzz_calib_txt/middlebury_calib.txt"
cp "$S/stereo/playground/calib.txt" "$C/fuzz_calib_txt/eth3d_calib.txt"
"$B" fuse --sequence "$Q" --depth gt --labels gt --voxel 0.3 --trunc 0.6 --cams 0 --min-weight 1 --out "$T/f" --quiet >/dev/null
cp "$T/f/map.gstsdf" "$C/fuzz_map/map_v2.gstsdf"  # format 2 (metadata); map.gstsdf is a format-1 seed kept from before
cp "$T/f/geosem-manifest.json" "$C/fuzz_manifest/fuse_manifest.json"
cp "$Q/geosem-manifest.json" "$C/fuzz_manifest/synth_manifest.json"
python3 - "$T/f/submission.ply" "$T/f/mesh.ply" "$C/fuzz_ply" <<'PY'
import struct, sys
sub, mesh, out = sys.argv[1], sys.argv[2], sys.argv[3]
# The first faces of the ASCII submission, and hand-made meshes in both binary orders.
lines = open(sub).read().split("\n")
open(out + "/submission_head.ply", "w").write("\n".join(lines[:40]) + "\n")
def binary(order, path):
    tag = "binary_little_endian" if order == "<" else "binary_big_endian"
    v = [(0, 0, 0, 1), (1, 0, 0, 2), (0, 1, 0, 3), (1, 1, 0.5, 9)]
    hdr = ("ply\nformat %s 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
           "property uchar label\nelement face 2\nproperty list uchar int vertex_indices\nproperty uchar red\n"
           "property uchar green\nproperty uchar blue\nend_header\n" % tag).encode()
    body = b"".join(struct.pack(order + "fffB", *p) for p in v)
    body += struct.pack(order + "Biii", 3, 0, 1, 2) + bytes([10, 200, 30])
    body += struct.pack(order + "Biii", 3, 1, 3, 2) + bytes([90, 90, 90])
    open(path, "wb").write(hdr + body)
binary("<", out + "/mesh_le.ply")
binary(">", out + "/mesh_be.ply")
open(out + "/cloud_ascii.ply", "w").write("ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
    "property double z\nproperty float scalar_s\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    "0 0 0 1 255 0 0\n1 0 0 2 0 255 0\n0 1 0 8 0 0 255\n")
PY
"$B" stereo --left "$Q/vcam_0/vcam_0_f00001_undist.png" --right "$Q/vcam_1/vcam_1_f00001_undist.png" --ndisp 16 --no-vis --out "$T/d.pfm" >/dev/null
cp "$T/d.pfm" "$C/fuzz_pfm/synth_32x24.pfm"
python3 - "$C/fuzz_pfm" <<'PY'
import struct, sys
open(sys.argv[1] + "/gray_be_3x2.pfm", "wb").write(b"Pf\n3 2\n1.0\n" + struct.pack(">6f", 1, 2, 3, 4, float("inf"), 6))
open(sys.argv[1] + "/color_le_2x1.pfm", "wb").write(b"PF\n2 1\n-1.0\n" + struct.pack("<6f", 1, 2, 3, 4, 5, 6))
PY
if "$B" infer --help >/dev/null 2>&1; then
  "$B" infer --sequence "$Q" --cams 0 --scores --no-vis --ndisp 16 --out "$T/i" --quiet >/dev/null
  cp "$T/i/vcam_0/vcam_0_f00001_scores.bin" "$C/fuzz_scores/"
fi
if "$B" train --help >/dev/null 2>&1; then  # model files (fuzz_model, GEOSEM_FUZZ_TORCH=1): tiny, 2 steps
  mkdir -p "$C/fuzz_model"
  "$B" synth --scene 7 --frames 1 --width 64 --height 48 --out "$T/m" --quiet --no-gt >/dev/null
  for a in multitask unet; do
    "$B" train --model $a --depth-input gt --width 0.02 --work-size 64x48 --crop 32x32 --batch 2 --epochs 1 \
      --data "$T/m" --out "$T/$a.pt" --quiet --threads 1 >/dev/null
  done
  cp "$T/multitask.pt" "$C/fuzz_model/multitask_w002.pt"
  cp "$T/unet.pt" "$C/fuzz_model/unet_w002.pt"
  head -c 2000 "$T/unet.pt" > "$C/fuzz_model/unet_truncated.pt"
fi
du -sh "$C"; find "$C" -type f | wc -l
