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
export OMP_WAIT_POLICY=PASSIVE  # what geosem sets itself (it re-executes once without it)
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

# A short run (2 rig positions: the evidence filter is relaxed, with a warning) for the report cases.
"$B" run --sequence "$SEQ" --depth gt --labels gt --out r0 --quiet --no-eval >/dev/null 2>r0.err || { echo "run failed: $(cat r0.err)"; exit 1; }
mkdir -p victim/vcam_0 && cp st/vcam_0/* victim/vcam_0/ && echo "the user's own file" > victim/keep.txt

# Every input and every file a case must not touch: contents, and links by their targets.
sums() {
  find data st fused r0 victim L.png R.png -type f ! -name '*.eval.json' -print0 2>/dev/null | sort -z | xargs -0 sha1sum
  find data st fused r0 victim -type l -printf '%p -> %l\n' 2>/dev/null | sort
}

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
expect_refusal "run --weighting bogus" "--weighting 'bogus': unknown part 'bogus'" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --weighting bogus --out r3 --quiet
expect_refusal "run --stereo-agreement 1.5" "--stereo-agreement must be in " -- "$B" run --sequence "$SEQ" --stereo-agreement 1.5 --out r4 --quiet
expect_refusal "run --stereo-agreement without network depth" "they need --depth net" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --stereo-agreement 0.1 --out r5 --quiet
expect_refusal "fuse --voxel 0" "--voxel \(TsdfMapOptions.voxel_size\) must be 0.001 to 1 metres, got 0" -- "$B" fuse --sequence "$SEQ" --voxel 0 --out f12 --quiet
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

# ---- issue 24: no path to a user's data through symlinks, --overwrite or caches
expect_refusal "report --out over its run's sequence, --overwrite" "--out data/clear_0003 is the input sequence of --run r0" -- "$B" report --run r0 --out "$SEQ" --overwrite --no-viewer --quiet
mkdir -p adopt_ds && cp -r "$SEQ" adopt_ds/clear_0003 && rm adopt_ds/clear_0003/geosem-manifest.json && "$B" manifest --dir adopt_ds/clear_0003 >/dev/null
n_adopt=$(find adopt_ds -type f | wc -l)
expect_refusal "report --overwrite over a sequence adopted with geosem manifest" "holds a finished run of 'geosem manifest', not of 'geosem report'" -- "$B" report --run fused --out adopt_ds/clear_0003 --overwrite --no-viewer --quiet
[ "$(find adopt_ds -type f | wc -l)" = "$n_adopt" ] || fail "report --overwrite removed files of an adopted sequence"
expect_refusal "report --overwrite over a finished stereo folder" "holds a finished run of 'geosem stereo', not of 'geosem report'" -- "$B" report --run fused --out st --overwrite --no-viewer --quiet
mkdir -p O1 && ln -s "$PWD/$SEQ/vcam_0" O1/vcam_0
expect_refusal "stereo --out with a link into the sequence inside it" "--out O1 holds the symbolic link vcam_0 -> .*clear_0003/vcam_0" -- "$B" stereo --sequence "$SEQ" --out O1 --quiet
mkdir -p O2 && ln -s "$PWD/victim" O2/only_link
expect_refusal "a folder holding only a link is not empty" "--out O2 holds the symbolic link only_link" -- "$B" stereo --sequence "$SEQ" --out O2 --quiet
cp -r st st_link && rm -r st_link/vcam_0 && ln -s "$PWD/victim/vcam_0" st_link/vcam_0
expect_refusal "--overwrite of a finished folder whose vcam_0 is a link to a user's folder" "--out st_link holds the symbolic link vcam_0" -- "$B" stereo --sequence "$SEQ" --out st_link --overwrite --quiet
ln -s "$PWD/$SEQ/new_run" dangling_out
expect_refusal "--out is a dangling link into the sequence" "--out dangling_out lies inside the input --sequence" -- "$B" fuse --sequence "$SEQ" --out dangling_out --quiet
mkdir -p cam_ds && cp -r "$SEQ" cam_ds/clear_0003 && rm cam_ds/clear_0003/geosem-manifest.json && rm cam_ds/clear_0003/vcam_2/*
CS=cam_ds/clear_0003
expect_refusal "stereo: a camera emptied (vcam_2)" "vcam_2_f00001_undist.png: missing \(rig position 1 has images of other cameras; vcam_2 has no frames\)" -- "$B" stereo --sequence $CS --out st_cam --quiet
expect_refusal "fuse: a camera emptied (vcam_2)" "vcam_2: rig position 1 is missing \(other cameras have it; vcam_2 has no frames\).*--skip-bad-frames" -- "$B" fuse --sequence $CS --out f_cam --quiet
"$B" stereo --sequence $CS --out st_cam2 --skip-bad-frames --quiet > out.txt 2> err.txt || fail "stereo --skip-bad-frames refused an emptied camera: $(cat err.txt)"
grep -q "left cameras 0,2,4,6,8" out.txt && grep -q "skipped .*vcam_2_f00001_undist.png" err.txt && grep -q "8 frames" out.txt || fail "stereo --skip-bad-frames: summary or skip note wrong: $(cat out.txt err.txt)"
echo "| stereo --skip-bad-frames with vcam_2 emptied | \`geosem stereo --sequence $CS --skip-bad-frames ...\` | (exit 0) $(head -1 err.txt); $(tail -1 out.txt | cut -c1-90) |" >> "$TABLE"
"$B" stereo --sequence $CS --cams 0,4,6,8 --out st_cam3 --quiet > out.txt 2>&1 || fail "stereo with an explicit --cams leaving out the empty camera failed: $(cat out.txt)"
python3 - <<'PY'
import struct, zlib
def chunk(t, d): return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
w = h = 16000
c = zlib.compressobj(9)
row = b'\x00' * (w + 1)
data = b''.join(c.compress(row) for _ in range(h)) + c.flush()
open('huge.png', 'wb').write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 0, 0, 0, 0)) + chunk(b'IDAT', data) + chunk(b'IEND', b''))
PY
mkdir -p huge_ds && cp -r "$SEQ" huge_ds/clear_0003 && rm huge_ds/clear_0003/geosem-manifest.json && cp huge.png huge_ds/clear_0003/vcam_0/vcam_0_f00001_undist.png
expect_refusal "stereo: an all-zero 16000x16000 PNG (750 KB) as a left image" "vcam_0_f00001_undist.png: image is 16000x16000 \(256 megapixels\), above geosem's limit" -- "$B" stereo --sequence huge_ds/clear_0003 --cams 0 --out st_huge --quiet
"$B" check --dataset huge_ds/clear_0003 --quiet > check.txt 2>&1; grep -q "above geosem's limit" check.txt || fail "check does not refuse the 16000x16000 image the same way"
expect_refusal "run --net-work-size 99999x99999" "--net-work-size 99999x99999: each side must be 8 to 4096" -- "$B" run --sequence "$SEQ" --net-work-size 99999x99999 --out r6 --quiet
for v in 0 -1 nan 1e-9; do
  expect_refusal "run --voxel $v" "--voxel .*must be 0.001 to 1 metres, got" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --voxel $v --out r7 --quiet
done
expect_refusal "run --range 5,0.5" "--range expects 0 < min < max metres, got 5,0.5" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --range 5,0.5 --out r8 --quiet
expect_refusal "run --range 0,1e9" "--range expects 0 < min < max metres, got 0,1e\+09" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --range 0,1e9 --out r8 --quiet
expect_refusal "fuse --range 5,0.5 (says what is allowed)" "--range expects 0 < min < max metres" -- "$B" fuse --sequence "$SEQ" --range 5,0.5 --out f16 --quiet
expect_refusal "fuse --range 0,5" "--range expects 0 < min < max metres, got 0,5" -- "$B" fuse --sequence "$SEQ" --range 0,5 --out f16 --quiet
expect_refusal "run --gradient nan" "--gradient must be a relative threshold >= 0 \(0 = off\), got nan" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --gradient nan --out r9 --quiet
expect_refusal "stereo --method sgbm --ndisp 100000" "--ndisp \(MatcherConfig.num_disparities\) must be 1..4096" -- "$B" stereo --sequence "$SEQ" --method sgbm --ndisp 100000 --out st10 --quiet
expect_refusal "eval depth --min-depth 10 --max-depth 1" "--max-depth \(DepthMetricsOptions.max_depth_m\) must be above --min-depth \(10 m\), got 1" -- "$B" eval depth --pred st --sequence "$SEQ" --min-depth 10 --max-depth 1 --json ed.json --quiet
expect_refusal "eval mesh --crop-z nan" "--crop-z \(MeshEvalOptions.crop_z_max_m\) must be a finite height" -- "$B" eval mesh --mesh fused/mesh.ply --gt data/model_10mm_0003.ply --crop-z nan --json e2.json --quiet
mkdir -p one_ds && cp -r "$SEQ" one_ds/clear_0003 && rm one_ds/clear_0003/geosem-manifest.json
python3 - one_ds/clear_0003/vcam_0/vcam_0_f00001_undist.png one_ds/clear_0003/vcam_1/vcam_1_f00001_undist.png <<'PY'
import struct, sys, zlib
def chunk(t, d): return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
for p in sys.argv[1:]:
    open(p, 'wb').write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', 1, 1, 8, 2, 0, 0, 0))
                        + chunk(b'IDAT', zlib.compress(b'\x00\x01\x02\x03')) + chunk(b'IEND', b''))
PY
expect_refusal "stereo: a 1x1 stereo pair" "vcam_0_f00001_undist.png.*only 1 pixel\(s\) wide: too small for stereo matching" -- "$B" stereo --sequence one_ds/clear_0003 --cams 0 --out st11 --quiet
mkdir -p fwd_ds && cp -r "$SEQ" fwd_ds/clear_0003 && rm fwd_ds/clear_0003/geosem-manifest.json
python3 - fwd_ds/clear_0003/vcam_0/vcam_0_f00001_cam.txt fwd_ds/clear_0003/vcam_1/vcam_1_f00001_cam.txt <<'PY'
import sys
v = open(sys.argv[1]).read().split()
# The right camera 30 cm in front of the left one: its centre moved along the left optical axis.
import math
fx, fy, cx, cy, qw, qx, qy, qz, tx, ty, tz = map(float, v)
# R (cam_from_world) from q; the optical axis in world = third row of R.
R = [[1-2*(qy*qy+qz*qz), 2*(qx*qy-qz*qw), 2*(qx*qz+qy*qw)], [2*(qx*qy+qz*qw), 1-2*(qx*qx+qz*qz), 2*(qy*qz-qx*qw)], [2*(qx*qz-qy*qw), 2*(qy*qz+qx*qw), 1-2*(qx*qx+qy*qy)]]
# t' = t - R * (0.3 * axis_world) = t - 0.3 * e_z (in camera coordinates)
open(sys.argv[2], 'w').write(' '.join(repr(x) for x in [fx, fy, cx, cy, qw, qx, qy, qz, tx, ty, tz - 0.3]) + '\n')
PY
expect_refusal "stereo: a right camera 30 cm in front of the left (blamed on the cam.txt files)" "vcam_1_f00001_cam.txt \(with .*vcam_0_f00001_cam.txt\): the stereo baseline is mostly along the optical axis" -- "$B" stereo --sequence fwd_ds/clear_0003 --cams 0 --out st12 --quiet
"$B" check --dataset fwd_ds/clear_0003 --quiet > check.txt 2>&1 && fail "check accepts a forward baseline"
grep -q "vcam_1_f00001_cam.txt (with .*): the stereo baseline is mostly along the optical axis" check.txt || fail "check does not name the forward baseline: $(tail -2 check.txt)"
mkdir -p model_dir && mkfifo model.fifo
expect_refusal "--model is a directory" "model_dir: model file is a directory, not a file" -- "$B" model-info --model model_dir
expect_refusal "--model is a FIFO" "model.fifo: model file is a named pipe \(FIFO\), not a file" -- "$B" model-info --model model.fifo
expect_refusal "--model is /dev/zero" "/dev/zero: model file is a device, not a file" -- "$B" model-info --model /dev/zero
expect_refusal "an unknown command is named" "unknown command 'frobnicate'; the commands are: check, " -- "$B" frobnicate
expect_refusal "an unknown subcommand of eval is named" "unknown command 'frob' of 'eval'; the commands of 'eval' are: depth, disparity, mesh, semantics" -- "$B" eval frob
"$B" --version > out.txt 2>&1; rc=$?
[ $rc -eq 0 ] && [ "$(cat out.txt)" = "geosem 0.1.0" ] && [ "$(wc -l < out.txt)" = 1 ] || fail "--version: exit $rc, '$(cat out.txt)'"
echo "| geosem --version | \`geosem --version\` | (exit 0) $(cat out.txt) |" >> "$TABLE"
grep -q "warning: only .* of the observed voxels were seen 4 times (a short sequence?): the evidence filter was relaxed from --min-weight 4 to" r0.err || fail "run on 2 rig positions did not say what it relaxed: $(cat r0.err)"
echo "| run on 2 rig positions (default evidence filter) | \`geosem run --sequence $SEQ --depth gt --labels gt ...\` | (exit 0) $(head -1 r0.err) |" >> "$TABLE"
printf 'ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n' > empty.ply
SECONDS=0
expect_refusal "run --gt with an empty PLY fails before the pipeline" "empty.ply: .*(no points|has 0)" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --gt empty.ply --out r10 --quiet
[ ! -e r10 ] || fail "run --gt empty.ply created its output folder before refusing"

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
  # issue 24: the network's commands
  mkdir -p O3 && ln -s "$PWD/$SEQ/vcam_0" O3/vcam_0
  expect_refusal "infer --cams 0 --out with a link into the sequence inside it" "--out O3 holds the symbolic link vcam_0" -- "$B" infer --sequence "$SEQ" --cams 0 --out O3 --quiet
  expect_refusal "infer: a camera emptied (vcam_2)" "vcam_2_f00001_undist.png: missing \(rig position 1 has images of other cameras; vcam_2 has no frames\)" -- "$B" infer --sequence $CS --out inf2 --quiet
  expect_refusal "infer --work-size 99999x99999" "--work-size 99999x99999: each side must be 8 to 4096" -- "$B" infer --sequence "$SEQ" --work-size 99999x99999 --out inf3 --quiet
  # The raw-depth cache: a plausible constant map planted over a cached file is caught by its
  # checksum and recomputed, never trained on.
  mkdir -p train_ds && cp -r "$SEQ" train_ds/clear_0003 && rm train_ds/clear_0003/geosem-manifest.json
  TS=train_ds/clear_0003
  "$B" train --data $TS --epochs 1 --max-images 2 --work-size 64x48 --crop 32x24 --width 0.0625 --out tc.pt --quiet > out.txt 2>&1 || fail "tiny training failed: $(tail -2 out.txt)"
  cf=$(ls $TS/.geosem-cache/raw-sgbm-*/*_dmap.bin | head -1)
  python3 -c "import struct; open('$cf','wb').write(struct.pack('>f', 2.0) * (160*120))"
  "$B" train --data $TS --epochs 1 --max-images 2 --work-size 64x48 --crop 32x24 --width 0.0625 --out tc2.pt --quiet > out.txt 2> err.txt || fail "training after a damaged cache entry failed: $(tail -2 err.txt)"
  grep -q "$(basename "$cf"): changed since it was cached (CRC-32 mismatch); recomputing it" err.txt || fail "a damaged cache file was used without a word: $(cat err.txt)"
  python3 -c "import struct,sys; d=open('$cf','rb').read(); sys.exit(0 if d != struct.pack('>f', 2.0)*(160*120) else 1)" || fail "the damaged cache file was not recomputed"
  echo "| train on a damaged raw-depth cache file | \`geosem train --data $TS ...\` | (exit 0) $(head -1 err.txt | sed 's/.*\.geosem-cache/…\/.geosem-cache/') |" >> "$TABLE"
  # Fine-tuning keeps what it promises: settings not given come from the --init model.
  "$B" train --model multitask --init "$REPO/models/multitask_3way.pt" --freeze encoder,depth --data $TS --epochs 1 --max-images 1 --out ft.pt --quiet > out.txt 2>&1 || fail "fine-tuning with --init failed: $(tail -2 out.txt)"
  grep -q "train: from the --init model .*: --work-size 240x180, --crop 192x144" out.txt || fail "fine-tuning did not take the init model's settings: $(head -3 out.txt)"
  "$B" model-info --model ft.pt > mi.txt 2>&1
  head -20 mi.txt | grep -q '"work_width": 240' && head -20 mi.txt | grep -q '"work_height": 180' || fail "the fine-tuned model's working size is not the init model's: $(grep -m2 work_ mi.txt)"
  # Every depth weight frozen: its depth is the shipped model's, bit for bit.
  "$B" infer --sequence "$SEQ" --cams 0 --model ft.pt --out inf_ft --no-vis --quiet >/dev/null 2>&1 &&
    "$B" infer --sequence "$SEQ" --cams 0 --out inf_shipped --no-vis --quiet >/dev/null 2>&1 || fail "infer with the fine-tuned model failed"
  cmp -s inf_ft/vcam_0/vcam_0_f00001_dmap.bin inf_shipped/vcam_0/vcam_0_f00001_dmap.bin || fail "fine-tuning with a frozen depth branch changed the depth output"
  echo "| train --init ... --freeze encoder,depth, no other flag | \`geosem train --init models/multitask_3way.pt --freeze encoder,depth ...\` | (exit 0) $(head -1 out.txt | sed "s|$REPO/||") |" >> "$TABLE"
  # The SGBM variant is recorded in the model, and inference computes the raw depth with it.
  "$B" train --data $TS --epochs 1 --max-images 2 --work-size 64x48 --crop 32x24 --width 0.0625 --sgbm-mode 3way --gray --out t3.pt --quiet > out.txt 2>&1 || fail "training on 3way gray failed: $(tail -2 out.txt)"
  "$B" model-info --model t3.pt 2>&1 | grep -q '"stereo_config": ".*mode=3way use_color=false' || fail "the model does not record its SGBM variant: $("$B" model-info --model t3.pt 2>&1 | grep -m1 stereo_config)"
  "$B" train --data $TS --init t3.pt --epochs 1 --max-images 2 --out t3b.pt --quiet > out.txt 2>&1 || fail "fine-tuning a 3way model failed: $(tail -2 out.txt)"
  grep -q "train: from the --init model .*--sgbm-mode 3way, --gray on" out.txt || fail "fine-tuning did not take the init model's SGBM variant: $(head -2 out.txt)"
  "$B" infer --sequence "$SEQ" --cams 0 --model t3b.pt --out inf_t3 --no-vis --quiet > out.txt 2> err.txt || fail "infer with a 3way model failed: $(cat err.txt)"
  grep -q '"raw_stereo_config": ".*mode=3way use_color=false' inf_t3/metrics.json || fail "infer did not use the model's SGBM variant: $(grep -o '"raw_stereo_config": "[^"]*' inf_t3/metrics.json)"
  ! grep -q "warning" err.txt || fail "infer warned on the model's own variant: $(cat err.txt)"
  "$B" infer --sequence "$SEQ" --cams 0 --model t3b.pt --color --sgbm-mode sgbm --out inf_t3c --no-vis --quiet > out.txt 2> err.txt || fail "infer --color --sgbm-mode sgbm failed: $(cat err.txt)"
  grep -q "warning: raw depth '.*mode=sgbm use_color=true.*' differs from what t3b.pt was trained on ('.*mode=3way use_color=false" err.txt || fail "another variant than the model's gave no warning naming both: $(cat err.txt)"
  expect_refusal "infer --gray --color" "--gray and --color: give one of them" -- "$B" infer --sequence "$SEQ" --cams 0 --model t3b.pt --gray --color --out inf_t3d --quiet
  expect_refusal "train --sgbm-mode fast" "SGBM mode 'fast': expected one of sgbm, hh, 3way, hh4" -- "$B" train --data $TS --epochs 1 --max-images 2 --sgbm-mode fast --out t4.pt --quiet
  # --sgbm-pad-left is recorded like the variant, and inference uses it without a word.
  "$B" train --data $TS --epochs 1 --max-images 2 --work-size 64x48 --crop 32x24 --width 0.0625 --sgbm-mode 3way --sgbm-pad-left --out tp.pt --quiet > out.txt 2>&1 || fail "training with --sgbm-pad-left failed: $(tail -2 out.txt)"
  "$B" model-info --model tp.pt 2>&1 | grep -q '"stereo_config": ".*mode=3way use_color=true pad_left=true' || fail "the model does not record pad_left: $("$B" model-info --model tp.pt 2>&1 | grep -m1 stereo_config)"
  "$B" infer --sequence "$SEQ" --cams 0 --model tp.pt --out inf_tp --no-vis --quiet > out.txt 2> err.txt || fail "infer with a pad_left model failed: $(cat err.txt)"
  grep -q '"raw_stereo_config": ".*pad_left=true' inf_tp/metrics.json && ! grep -q warning err.txt || fail "infer did not use the model's pad_left quietly: $(cat err.txt)"
  # --int8: the int8 file beside the model must exist, be readable and be made from that model.
  if [ -f "$REPO/models/multitask_3way_unc.int8.pt" ]; then
    expect_refusal "infer --int8, no int8 file" "t3b.pt: no int8 version of this model beside it \(t3b.int8.pt\)" -- "$B" infer --sequence "$SEQ" --cams 0 --model t3b.pt --int8 --out inf_q1 --quiet
    cp "$REPO/models/multitask_3way_unc.int8.pt" t3b.int8.pt
    expect_refusal "infer --int8, another model's int8 file" "t3b.int8.pt: made from another model file" -- "$B" infer --sequence "$SEQ" --cams 0 --model t3b.pt --int8 --out inf_q2 --quiet
    head -c 5000 "$REPO/models/multitask_3way_unc.int8.pt" > t3b.int8.pt
    expect_refusal "infer --int8, truncated int8 file" "t3b.int8.pt: not a readable int8 network" -- "$B" infer --sequence "$SEQ" --cams 0 --model t3b.pt --int8 --out inf_q3 --quiet
    "$B" run --sequence "$SEQ" --pairs 0 --int8 --out run_q --quiet --save-frames 0 --no-eval > out.txt 2> err.txt || fail "run --int8 with the shipped int8 file failed: $(tail -2 err.txt)"
  fi
fi

# ---- uncertainty maps fed to fuse (issue 20): bad files are one line naming the file, never fused
mkdir -p unc/vcam_0 unc/vcam_2 unc/vcam_4 unc/vcam_6 unc/vcam_8
for k in 0 2 4 6 8; do
  for f in 1 2; do
    cp "$SEQ/vcam_$k/vcam_${k}_f0000${f}_dmap.bin" unc/vcam_$k/
    python3 -c "import struct; open('unc/vcam_$k/vcam_${k}_f0000${f}_dsigma.bin','wb').write(struct.pack('>f', 0.02) * (160*120))"
  done
done
"$B" manifest --dir unc >/dev/null || fail "manifest of a handmade uncertainty folder"
"$B" fuse --sequence "$SEQ" --depth unc --labels gt --weighting uncertainty-depth --min-weight 0.1 --out fu0 --quiet >/dev/null 2>fu0.err \
  || fail "fuse --weighting uncertainty-depth of valid files: $(cat fu0.err)"
grep -q "property float confidence" fu0/mesh.ply || fail "mesh.ply has no confidence property"
unc_case() {  # unc_case NAME PATTERN PYTHON-WRITER
  rm -rf ub && cp -r unc ub && rm ub/geosem-manifest.json
  python3 -c "$3"
  "$B" manifest --dir ub >/dev/null || fail "manifest of $1"
  expect_refusal "$1" "$2" -- "$B" fuse --sequence "$SEQ" --depth ub --labels gt --weighting uncertainty-depth --out fu1 --quiet
}
unc_case "fuse: an uncertainty map of the wrong size" "vcam_2_f00001_dsigma.bin: has 400 bytes, expected 76800" \
  "import struct; open('ub/vcam_2/vcam_2_f00001_dsigma.bin','wb').write(struct.pack('>f', 0.02) * 100)"
unc_case "fuse: NaN in an uncertainty map" "vcam_4_f00002_dsigma.bin: depth uncertainty at pixel \(0, 3\) is nan" \
  "import struct; d=[0.02]*(160*120); d[3]=float('nan'); open('ub/vcam_4/vcam_4_f00002_dsigma.bin','wb').write(struct.pack('>%df' % len(d), *d))"
unc_case "fuse: inf in an uncertainty map" "vcam_0_f00001_dsigma.bin: depth uncertainty at pixel \(0, 0\) is inf" \
  "import struct; d=[0.02]*(160*120); d[0]=float('inf'); open('ub/vcam_0/vcam_0_f00001_dsigma.bin','wb').write(struct.pack('>%df' % len(d), *d))"
unc_case "fuse: a negative uncertainty" "vcam_8_f00001_dsigma.bin: depth uncertainty at pixel \(0, 1\) is -0.5 \(must be finite and >= 0 m\)" \
  "import struct; d=[0.02]*(160*120); d[1]=-0.5; open('ub/vcam_8/vcam_8_f00001_dsigma.bin','wb').write(struct.pack('>%df' % len(d), *d))"
unc_case "fuse: an uncertainty map missing" "vcam_6_f00002_dsigma.bin" "import os; os.remove('ub/vcam_6/vcam_6_f00002_dsigma.bin')"
expect_refusal "fuse --weighting uncertainty with GT depth" "needs --depth DIR with the network's _dsigma.bin files" -- "$B" fuse --sequence "$SEQ" --depth gt --labels gt --weighting uncertainty-depth --out fu2 --quiet
expect_refusal "run --weighting uncertainty with GT depth" "needs --depth net" -- "$B" run --sequence "$SEQ" --depth gt --labels gt --weighting uncertainty --out fu3 --quiet
if "$B" model-info --help >/dev/null 2>&1; then
  expect_refusal "run --weighting uncertainty with a model without the head" "multitask_3way.pt: this model has no uncertainty head" -- "$B" run --sequence "$SEQ" --model "$REPO/models/multitask_3way.pt" --weighting uncertainty --out fu4 --quiet
  expect_refusal "infer --uncertainty with a model without the head" "multitask_3way.pt: this model has no uncertainty head" -- "$B" infer --sequence "$SEQ" --model "$REPO/models/multitask_3way.pt" --uncertainty --out fu5 --quiet
fi

echo "reliability: $(grep -c . "$TABLE") cases, $FAILS failures"
[ "$FAILS" -eq 0 ]
