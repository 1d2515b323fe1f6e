#!/usr/bin/env bash
# Hostile-user cases (issue 12): every case must exit 2 with one line naming the file or flag and
# the problem, leave every input byte-identical, and leave earlier outputs untouched or clearly
# replaced. Also writes the table of cases for docs/reliability.md when REL_TABLE=FILE is set.
#   reliability.sh <geosem binary> <shared data dir>
set -uo pipefail
B=$1
SHARED=$2
REPO=$(cd "$(dirname "$0")/.." && pwd)
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cd "$T"
TABLE=${REL_TABLE:-$T/table.md}
: > "$TABLE"
FAILS=0
fail() { echo "FAIL: $*"; FAILS=$((FAILS + 1)); }

# PNG writer (palette or gray, 8-bit) in plain python3: test inputs geosem's writers would refuse.
cat > png.py <<'EOF'
import struct, sys, zlib
def png(path, w, h, pix, palette=None):
    raw = b''.join(b'\x00' + bytes(pix[y * w:(y + 1) * w]) for y in range(h))
    def chunk(t, d):
        return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
    ct = 3 if palette else 0
    out = b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, ct, 0, 0, 0))
    if palette: out += chunk(b'PLTE', bytes(palette))
    out += chunk(b'IDAT', zlib.compress(raw)) + chunk(b'IEND', b'')
    open(path, 'wb').write(out)
mode, path, w, h, value = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
pal = [0, 0, 0] * 256 if mode == 'palette' else None
png(path, w, h, [value] * (w * h), pal)
EOF

"$B" synth --scene 3 --frames 2 --width 160 --height 120 --out data --quiet >/dev/null || { echo "synth failed"; exit 1; }
SEQ=data/clear_0003
"$B" stereo --sequence "$SEQ" --out st --quiet >/dev/null || { echo "stereo failed"; exit 1; }
"$B" fuse --sequence "$SEQ" --depth gt --labels gt --out fused --quiet --min-weight 1 >/dev/null || { echo "fuse failed"; exit 1; }
cp "$SHARED/stereo/middlebury2014-motorcycle-quarter/im0.png" L.png
cp "$SHARED/stereo/middlebury2014-motorcycle-quarter/im1.png" R.png

sums() { find data st fused L.png R.png -type f ! -name '*.eval.json' -print0 2>/dev/null | sort -z | xargs -0 sha1sum; }

# expect_refusal NAME PATTERN -- command...: exit 2, one line matching PATTERN, printable, inputs unchanged.
expect_refusal() {
  local name=$1 pattern=$2
  shift 3
  local before after
  before=$(sums)
  "$@" >out.txt 2>err.txt
  local rc=$?
  after=$(sums)
  local msg
  msg=$(cat err.txt)
  [ "$rc" -eq 2 ] || fail "$name: exit $rc, expected 2 ($msg)"
  [ "$(grep -c . err.txt)" -le 2 ] || fail "$name: more than one line: $msg"
  grep -qE -- "$pattern" err.txt || fail "$name: message does not match '$pattern': $msg"
  LC_ALL=C grep -qP '[^\x09\x20-\x7e]' err.txt && fail "$name: message has non-printable bytes"
  [ "$before" = "$after" ] || fail "$name: an input changed"
  local shown=${*#"$B"}
  shown=${shown//|/\\|}
  echo "| $name | \`geosem${shown}\` | ${msg//|/\\|} |" >> "$TABLE"
}
SP='(sequence|--sequence)'

# ---- outputs on inputs
expect_refusal "stereo --out is the sequence" "is the input --sequence" -- "$B" stereo --sequence "$SEQ" --out "$SEQ" --quiet
expect_refusal "stereo --out inside the sequence" "lies inside the input --sequence" -- "$B" stereo --sequence "$SEQ" --out "$SEQ/vcam_0" --quiet
expect_refusal "stereo pair: preview PNG over the left image" "preview PNG L.png is the input --left" -- "$B" stereo --left L.png --right R.png --ndisp 64 --out L.pfm
expect_refusal "stereo pair: preview PNG over the right image (via ./x/..)" "preview PNG ./x/../R.png is the input --right" -- "$B" stereo --left L.png --right R.png --ndisp 64 --out ./x/../R.pfm
expect_refusal "eval mesh --json over the mesh" "--json fused/mesh.ply is the input --mesh" -- "$B" eval mesh --mesh fused/mesh.ply --gt data/model_10mm_0003.ply --json fused/mesh.ply --no-protocol --quiet
expect_refusal "fuse --out is the --depth folder" "is the input --depth" -- "$B" fuse --sequence "$SEQ" --depth st --out st --quiet
expect_refusal "run --out inside the sequence" "lies inside the input --sequence" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --out "$SEQ/run" --quiet
expect_refusal "render --out over the GT cloud" "is the input --gt" -- "$B" render --mesh fused/mesh.ply --gt data/model_10mm_0003.ply --out data/model_10mm_0003.ply

# ---- finished, unfinished and foreign folders
expect_refusal "synth again into a finished sequence" "already holds a finished run of 'geosem synth'.*--overwrite" -- "$B" synth --scene 3 --frames 1 --width 160 --height 120 --out data --quiet
expect_refusal "stereo elas into a finished sgbm folder" "already holds a finished run of 'geosem stereo'" -- "$B" stereo --sequence "$SEQ" --method elas --out st --quiet
mkdir -p foreign && echo "my notes" > foreign/notes.txt
expect_refusal "output folder with a user's files" "is not empty and holds no geosem run \(e.g. notes.txt\)" -- "$B" stereo --sequence "$SEQ" --out foreign --quiet
[ "$(cat foreign/notes.txt)" = "my notes" ] || fail "the user's file was touched"
cp -r st st_user && echo "mine" > st_user/notes.txt
expect_refusal "--overwrite with a user's file in the folder" "holds notes.txt, which its manifest does not list" -- "$B" stereo --sequence "$SEQ" --out st_user --overwrite --quiet
[ -f st_user/notes.txt ] && [ -f st_user/vcam_0/vcam_0_f00001_dmap.bin ] || fail "--overwrite refusal removed files"
cp -r st st_extra && cp st_extra/vcam_0/vcam_0_f00001_dmap.bin st_extra/vcam_0/vcam_0_f00009_dmap.bin
expect_refusal "fuse --depth with a stale extra map" "vcam_0_f00009_dmap.bin is not in its run's manifest" -- "$B" fuse --sequence "$SEQ" --depth st_extra --out f2 --quiet
cp -r st st_bad && printf 'x' | dd of=st_bad/vcam_2/vcam_2_f00002_dmap.bin bs=1 seek=10 conv=notrunc 2>/dev/null
expect_refusal "eval depth on a changed map" "vcam_2_f00002_dmap.bin differs from the file its run wrote" -- "$B" eval depth --pred st_bad --sequence "$SEQ" --quiet
cp -r st st_trunc && truncate -s 100 st_trunc/vcam_4/vcam_4_f00001_dmap.bin
expect_refusal "fuse --depth with a truncated map" "has 100 bytes, its manifest says" -- "$B" fuse --sequence "$SEQ" --depth st_trunc --out f3 --quiet
cp -r st st_killed && mv st_killed/geosem-manifest.json st_killed/.geosem-incomplete
expect_refusal "fuse --depth of an unfinished run" "an unfinished geosem run" -- "$B" fuse --sequence "$SEQ" --depth st_killed --out f4 --quiet
mkdir -p handmade/vcam_0 && cp st/vcam_0/* handmade/vcam_0/
expect_refusal "eval depth on a folder without manifest" "no geosem-manifest.json: not a finished geosem run" -- "$B" eval depth --pred handmade --sequence "$SEQ" --quiet
# An unfinished run is replaced by a rerun, and dead processes' temporaries go with it.
cp -r st st_rerun && mv st_rerun/geosem-manifest.json st_rerun/.geosem-incomplete
touch st_rerun/vcam_0/vcam_0_f00001_dmap.bin.tmp-999999-0 st_rerun/stereo_run.json.tmp-999998
"$B" stereo --sequence "$SEQ" --method elas --out st_rerun --quiet >/dev/null 2>&1 || fail "rerun over an unfinished folder failed"
[ -z "$(find st_rerun -name '*.tmp-*')" ] || fail "stale temporaries left"
grep -q '"method": "elas"' st_rerun/stereo_run.json || fail "rerun did not replace the unfinished run"
"$B" fuse --sequence "$SEQ" --depth st_rerun --out f5 --quiet --min-weight 1 >/dev/null || fail "the rerun's folder does not verify"
"$B" stereo --sequence "$SEQ" --method elas --out st --overwrite --quiet >/dev/null || fail "--overwrite failed"
grep -q '"method": "elas"' st/stereo_run.json || fail "--overwrite did not replace stereo_run.json"

# Reports about a finished run written into its folder are annexes: the folder still verifies.
"$B" eval mesh --mesh fused/mesh.ply --gt data/model_10mm_0003.ply --no-protocol --quiet >/dev/null || fail "eval mesh failed"
"$B" manifest --dir fused --verify >/dev/null || fail "eval mesh's default report broke the fused folder's manifest"
"$B" report --run fused --out rep --no-viewer --quiet >/dev/null || fail "report refuses a fused folder with an eval annex"
expect_refusal "fuse --out inside a finished run folder" "lies inside the finished run folder" -- "$B" fuse --sequence "$SEQ" --out st/inner --quiet
# Results made outside geosem are adopted explicitly.
cp -r handmade adopted && "$B" manifest --dir adopted >/dev/null && "$B" eval depth --pred adopted --sequence "$SEQ" --json ad.json --quiet >/dev/null || fail "an adopted folder is not read"

# ---- what check refuses, every command refuses
mkdir -p bad && cp -r "$SEQ" bad/clear_0003 && rm -f bad/clear_0003/geosem-manifest.json
BS=bad/clear_0003
python3 png.py palette $BS/vcam_0/vcam_0_f00001_gtr.png 160 120 200
expect_refusal "fuse: class id 200 in a GT label PNG" "vcam_0_f00001_gtr.png: class ids 200 outside 0..11" -- "$B" fuse --sequence $BS --out f6 --quiet
"$B" check --dataset $BS --quiet > check.txt 2>&1; grep -q "class ids 200 outside" check.txt || fail "check does not report id 200 the same way"
cp "$SEQ/vcam_0/vcam_0_f00001_gtr.png" $BS/vcam_0/
python3 png.py gray $BS/vcam_2/vcam_2_f00001_gtr.png 160 120 3
"$B" check --dataset $BS --quiet > check.txt 2>&1 || fail "check refuses a gray label PNG ($(tail -1 check.txt))"
"$B" fuse --sequence $BS --out f7 --quiet --min-weight 1 >/dev/null 2>&1 || fail "fuse refuses a gray label PNG that check accepts"
python3 -c "import struct; open('$BS/vcam_4/vcam_4_f00001_dmap.bin','wb').write(struct.pack('>f', float('nan')) * (160*120))"
expect_refusal "fuse: all-NaN GT depth" "every depth value is NaN or infinite" -- "$B" fuse --sequence $BS --out f8 --quiet
python3 -c "import struct; open('$BS/vcam_4/vcam_4_f00001_dmap.bin','wb').write(struct.pack('>f', -2.0) * (160*120))"
expect_refusal "fuse: negative depth" "19200 depth values are negative" -- "$B" fuse --sequence $BS --out f9 --quiet
python3 -c "
import struct; d=open('$SEQ/vcam_4/vcam_4_f00001_dmap.bin','rb').read()
open('$BS/vcam_4/vcam_4_f00001_dmap.bin','wb').write(b''.join(d[i:i+4][::-1] for i in range(0,len(d),4)))"
expect_refusal "fuse: byte-swapped GT depth" "looks byte-swapped" -- "$B" fuse --sequence $BS --out f10 --quiet
cp "$SEQ/vcam_4/vcam_4_f00001_dmap.bin" $BS/vcam_4/
rm $BS/vcam_3/vcam_3_f00002_undist.png
expect_refusal "stereo: a missing right image" "vcam_3_f00002_undist.png: missing \(the right image of" -- "$B" stereo --sequence $BS --out st6 --quiet
python3 - $BS/vcam_0/vcam_0_f00002_undist.png <<'PY'
import struct, sys, zlib
def chunk(t, d): return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
open(sys.argv[1], 'wb').write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', 1, 1, 8, 2, 0, 0, 0))
                             + chunk(b'IDAT', zlib.compress(b'\x00\x01\x02\x03')) + chunk(b'IEND', b''))
PY
expect_refusal "fuse: a 1x1 image beside 160x120 labels and depth" "vcam_0_f00002_undist.png: image is 1x1 but its label image and depth map are 160x120.*the image is the odd one out" -- "$B" fuse --sequence $BS --cams 0 --out f15 --quiet
cp "$SEQ/vcam_0/vcam_0_f00002_undist.png" $BS/vcam_0/
mkdir -p empty_ds/clear_0001/vcam_0 empty_ds/clear_0001/vcam_1
"$B" check --dataset empty_ds/clear_0001 --quiet > check.txt 2>&1 && fail "check passes a sequence with zero frames"
grep -q "no frames" check.txt || fail "check does not say the sequence has no frames"
python3 - <<'EOF'
pts = ["0 0 0 200", "1 0 0 200", "0 1 0 200"]
open("gt200.ply", "w").write("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar scalar_s\nend_header\n" + "\n".join(pts) + "\n")
EOF
expect_refusal "eval mesh: GT labels 200" "gt200.ply: point labels 200 outside 0..11" -- "$B" eval mesh --mesh fused/mesh.ply --gt gt200.ply --json e.json --quiet

# ---- options
expect_refusal "stereo --cams 0,0,0" "--cams lists camera 0 twice" -- "$B" stereo --sequence "$SEQ" --cams 0,0,0 --out st7 --quiet
expect_refusal "fuse --cams 0,0,0" "--cams lists camera 0 twice" -- "$B" fuse --sequence "$SEQ" --cams 0,0,0 --out f11 --quiet
expect_refusal "run --pairs 1,1" "--pairs lists pair 1 twice" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --pairs 1,1 --out r1 --quiet
expect_refusal "stereo --speckle-range -3" "--speckle-range" -- "$B" stereo --sequence "$SEQ" --speckle-range -3 --out st8 --quiet
expect_refusal "stereo --ndisp 0 (sequence mode)" "--ndisp" -- "$B" stereo --sequence "$SEQ" --ndisp 0 --out st9 --quiet
expect_refusal "run --weight-ref-depth -1" "--weight-ref-depth must be > 0" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --weighting inverse-square --weight-ref-depth -1 --out r2 --quiet
expect_refusal "run --weighting bogus" "--weighting expects constant or inverse-square" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --weighting bogus --out r3 --quiet
expect_refusal "run --stereo-agreement 1.5" "--stereo-agreement must be in " -- "$B" run --sequence "$SEQ" --stereo-agreement 1.5 --out r4 --quiet
expect_refusal "run --stereo-agreement without network depth" "they need --depth net" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --stereo-agreement 0.1 --out r5 --quiet
expect_refusal "fuse --voxel 0" "--voxel must be > 0" -- "$B" fuse --sequence "$SEQ" --voxel 0 --out f12 --quiet
expect_refusal "fuse --min-weight too high" "--min-weight 1000.*removed all" -- "$B" fuse --sequence "$SEQ" --min-weight 1000 --out f13 --quiet

# ---- bounded work, honest messages
expect_refusal "eval mesh --density 1e12" "--density 1e\+12 on fused/mesh.ply .* asks for .* sample points" -- "$B" eval mesh --mesh fused/mesh.ply --gt data/model_10mm_0003.ply --density 1e12 --json e.json --quiet
python3 - <<'EOF'
n = 1000
v = ["0 0 0", "1 0 0", "0 1 0", "2 2 2"]
f = ["3 0 1 2"] * n + ["3 0 0 1"] * n + ["3 0 1 3"]
open("degenerate.ply", "w").write("ply\nformat ascii 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nelement face %d\nproperty list uchar int vertex_indices\nend_header\n%s\n%s\n" % (len(v), len(f), "\n".join(v), "\n".join(f)))
EOF
timeout 120 "$B" eval mesh --mesh degenerate.ply --gt data/model_10mm_0003.ply --json deg.json --quiet --ignore-colors > out.txt 2> err.txt
rc=$?
[ $rc -eq 0 ] || fail "eval mesh on 2001 degenerate/coincident faces: exit $rc ($(tail -1 err.txt))"
grep -qF "skipped 1999 degenerate faces (1000 with a repeated vertex, 0 of zero area, 999 duplicates)" err.txt || fail "degenerate faces not counted: $(cat err.txt)"
echo "| eval mesh: 1000 coincident + 1000 degenerate faces | \`geosem eval mesh --mesh degenerate.ply ...\` | (exit 0) $(head -1 err.txt) |" >> "$TABLE"
printf 'fx\x01\xff\xfe 1 2 3 4 5 6 7 8 9 10\n' > $BS/vcam_0/vcam_0_f00001_cam.txt
expect_refusal "binary bytes in cam.txt are not echoed raw" "vcam_0_f00001_cam.txt: 'fx\\\\x01\\\\xff\\\\xfe' is not a number" -- "$B" fuse --sequence $BS --out f14 --quiet

# ---- model files (a build with the network only)
if "$B" model-info --help >/dev/null 2>&1; then
  python3 - "$REPO/models/multitask_sgbm.pt" <<'EOF'
import sys
b = bytearray(open(sys.argv[1], 'rb').read())
i = b.find(b'geosem_meta')
b[i + 2] ^= 1  # one flipped bit, as a disk or a bad copy makes it
open('bitflip.pt', 'wb').write(b)
open('cut.pt', 'wb').write(b[:len(b) // 3])
EOF
  expect_refusal "model file with one flipped bit" "bitflip.pt: not a readable model file .*fails its CRC-32 check" -- "$B" model-info --model bitflip.pt
  expect_refusal "model file cut to a third" "cut.pt: not a readable model file \(not a zip archive" -- "$B" model-info --model cut.pt
  cp "$REPO/fuzz/regressions/fuzz_model/damaged_deflated_code_segv" code.pt
  expect_refusal "model file whose code record crashed LibTorch (SIGSEGV)" "code.pt: not a readable model file .*fails its CRC-32 check" -- "$B" model-info --model code.pt
  cp "$REPO/fuzz/regressions/fuzz_model/memo_index_huge_multitask" memo.pt
  expect_refusal "model file that made LibTorch ask for 28 GB" "memo.pt: not a readable model file" -- "$B" infer --sequence "$SEQ" --model memo.pt --out inf1 --quiet
fi

echo "reliability: $(grep -c . "$TABLE") cases, $FAILS failures"
[ "$FAILS" -eq 0 ]
