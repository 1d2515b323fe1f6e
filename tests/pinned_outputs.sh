#!/usr/bin/env bash
# Outputs pinned byte for byte (issue 22: a refactor changes no output). On a small generated
# garden, runs `run` (network, GT and SGBM sources), `fuse` (GT, and the network's files through
# --depth/--labels DIR --scores), `infer`, `experiment table4` and `report`, and compares the
# SHA-256 of every output file with tests/pinned_outputs.txt. Files that are all times or dates
# (timings.json, run.json, manifests, logs) are left out, other JSON files are compared without
# their timing fields and HTML / Markdown with times and dates masked; the map file is compared
# by its voxel data (map info's voxel_data_crc32), since its metadata records when it was made.
#
# Floating-point results depend on the CPU (Embree's, OpenBLAS's and oneDNN's kernels are chosen
# at run time), so pins are kept per machine signature (the CPU's vendor, family, model and the
# flags that select those kernels, and the LibTorch version). The generated sequence itself is pinned first: when it
# matches the pins of this signature, every output must match too; a machine whose signature has
# no pins says so and compares nothing (GEOSEM_PIN_REQUIRE=1 makes that a failure).
#   pinned_outputs.sh <geosem binary>            compare
#   pinned_outputs.sh <geosem binary> --update   (re)write this signature's pins (only with a
#                                                commit that explains the change of output)
set -uo pipefail
B=$1
MODE=${2:-compare}
HERE=$(cd "$(dirname "$0")" && pwd)
export PIN_REPO=$(cd "$HERE/.." && pwd -P)
PINS=$HERE/pinned_outputs.txt
T=$(mktemp -d)
[ -n "${GEOSEM_PIN_KEEP:-}" ] || trap 'rm -rf "$T"' EXIT
cd "$T"
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=2
FLAGS=$(grep -m1 '^flags' /proc/cpuinfo | tr ' ' '\n' | grep -E '^(sse4_2|avx|avx2|fma|avx512f|avx512bw|avx512vl|avx512_vnni|avx512_bf16|amx_tile)$' | sort | tr '\n' ',')
# OpenBLAS and oneDNN pick kernels by CPU model, not only by flags: the model is part of it.
CPU=$(grep -m4 -E '^(vendor_id|cpu family|model|model name)' /proc/cpuinfo | sed 's/.*: *//' | tr ' ' '_' | tr '\n' '/')
TORCH=$(dpkg-query -W -f='${Version}' libtorch-dev 2>/dev/null || echo none)
SIG="cpu=$CPU$FLAGS torch=$TORCH threads=2"

# SHA-256 of each file named on stdin; JSON without its timing and date fields, HTML and Markdown
# with times ("12.3 ms", "4 s"), dates, the report's timing table and charts, the path of the
# binary that made a run and the checkout's own path masked: they change from run to run and from
# clone to clone.
NORMALISE='
import hashlib, json, os, re, sys
TIMING = re.compile(r"(_ms|_s|_seconds)$|^timings|time|date|wall|elapsed")
def clean(x):
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items() if not TIMING.search(k)}
    if isinstance(x, list):
        return [clean(v) for v in x]
    return x
REPO = os.environ["PIN_REPO"]
for path in sys.stdin.read().split():
    data = open(path, "rb").read()
    if path.endswith((".json", ".html", ".md")):  # mask the path of this checkout (the model file in run.json)
        data = data.replace(REPO.encode(), b"<repo>")
    if path.endswith(".json"):
        data = json.dumps(clean(json.loads(data)), sort_keys=True).encode()
    elif path.endswith((".html", ".md")):
        text = data.decode()
        text = re.sub(r"\d{4}-\d{2}-\d{2}[ T]\d{2}:\d{2}(:\d{2})?Z?", "<date>", text)
        text = re.sub(r"\d+(\.\d+)?( |&nbsp;)?(ms|s)\b", "<time>", text)
        text = re.sub(r"<section id=\"timings\">.*?</section>", "<timings/>", text, flags=re.S)
        text = re.sub(r"<svg[^>]*>(?:(?!</svg>).)*?(stage times|_ms<|>ms<).*?</svg>", "<timing-chart/>", text, flags=re.S)
        text = re.sub(r"<code>\S+ ", "<code>geosem ", text)  # the binary that ran
        data = text.encode()
    print("out %s  %s" % (hashlib.sha256(data).hexdigest(), path))
'

step() { "$@" >log.txt 2>&1 || { echo "FAIL: $* ($(tail -2 log.txt))"; exit 1; }; }
step "$B" synth --scene 5 --frames 2 --width 160 --height 120 --out data --quiet
S=data/clear_0005
Q=(--quiet --save-frames 1)
step "$B" run --sequence "$S" --depth gt --labels gt "${Q[@]}" --out run_gt
step "$B" run --sequence "$S" --depth sgbm --labels gt "${Q[@]}" --out run_sgbm
step "$B" run --sequence "$S" "${Q[@]}" --out run_net
step "$B" fuse --sequence "$S" --quiet --out fuse_gt
step "$B" infer --sequence "$S" --scores --quiet --out infer
step "$B" fuse --sequence "$S" --depth infer --labels infer --scores --quiet --out fuse_infer
step "$B" experiment table4 --sequence "$S" --frames 2 --min-weight 1 --quiet --out exp
step "$B" report --run run_net --run run_gt --out report --quiet

{
  # The sequence the outputs come from.
  find data -type f ! -name '*.json' | sort | xargs sha256sum | sed 's/^/seq /'
  for d in run_gt run_sgbm run_net fuse_gt fuse_infer; do
    echo "map $("$B" map info --map $d/map.gstsdf --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["voxel_data_crc32"])')  $d/map.gstsdf"
  done
  find run_gt run_sgbm run_net fuse_gt fuse_infer infer exp report -type f \
    ! -name 'timings.json' ! -name 'run.json' ! -name 'geosem-manifest.json' ! -name '*.gstsdf' ! -name '*.log' \
    ! -path '*/.geosem-cache/*' -print | sort | python3 -c "$NORMALISE"
} > now.txt

if [ "$MODE" = "--update" ]; then
  { [ -f "$PINS" ] && awk -v sig="$SIG" '$0 == "# signature " sig {skip = 1; next} /^# signature / {skip = 0} !skip' "$PINS"
    echo "# signature $SIG"
    cat now.txt; } > pins.new
  mv pins.new "$PINS"
  echo "pinned_outputs: wrote $(wc -l < now.txt) pins for $SIG to $PINS"
  exit 0
fi

awk -v sig="$SIG" '$0 == "# signature " sig {on = 1; next} /^# signature / {on = 0} on' "$PINS" > pinned.txt 2>/dev/null
if [ ! -s pinned.txt ]; then
  echo "pinned_outputs: no pins for this machine's signature ($SIG): nothing compared"
  [ "${GEOSEM_PIN_REQUIRE:-0}" = 1 ] && exit 1
  exit 0
fi
if ! diff <(grep '^seq ' pinned.txt) <(grep '^seq ' now.txt) >seqdiff.txt; then
  echo "pinned_outputs: the generated sequence differs from the pinned one on this signature (synth changed?):"
  head -5 seqdiff.txt
  exit 1
fi
if diff <(grep -v '^seq ' pinned.txt) <(grep -v '^seq ' now.txt) >outdiff.txt; then
  echo "pinned_outputs: $(grep -vc '^seq ' now.txt) outputs byte-identical to the pins ($SIG)"
  exit 0
fi
echo "pinned_outputs: outputs differ from the pins ($SIG):"
grep '^[<>]' outdiff.txt | head -40
exit 1
