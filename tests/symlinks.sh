#!/usr/bin/env bash
# Symbolic links planted at every level of every kind of output folder (issue 24): for each
# command that writes a folder (stereo, infer, synth, fuse, run, report, experiment) the command is
# run once to learn its output layout; then, for every folder of that layout and files of each
# folder, a link is put in that place, pointing into the input sequence or into a user's folder
# outside the output ("victim"), and the command is run again into a fresh folder holding the link
# and, with --overwrite, into a finished copy whose entry was replaced by the link. Every such run
# must exit 2 naming the link, and afterwards every input byte and every victim byte is unchanged,
# and nothing outside the output folder is removed. The training cache (inside the data) gets the
# same treatment at each of its levels.
#   symlinks.sh <geosem binary>
set -uo pipefail
B=$1
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cd "$T"
export OMP_WAIT_POLICY=PASSIVE  # what geosem sets itself (it re-executes once without it: a second of start-up per case)
FAILS=0
CASES=0
fail() { echo "FAIL: $*"; FAILS=$((FAILS + 1)); }

"$B" synth --scene 3 --frames 2 --width 160 --height 120 --out data --quiet >/dev/null || { echo "synth failed"; exit 1; }
SEQ=$PWD/data/clear_0003
cp -r data victim && echo "the user's notes" > victim/notes.txt
"$B" run --sequence "$SEQ" --depth gt --labels gt --out R0 --quiet --min-weight 1 >/dev/null 2>&1 || { echo "run failed"; exit 1; }
HAVE_NET=0
"$B" model-info --help >/dev/null 2>&1 && HAVE_NET=1

sums() {
  find data victim R0 -type f -print0 | sort -z | xargs -0 sha1sum
  find data victim R0 -type l -printf '%p -> %l\n' | sort
}
BEFORE=$(sums)

# The command of each output kind; @OUT@ is the output folder.
declare -A CMD
CMD[stereo]="stereo --sequence $SEQ --out @OUT@ --quiet"
CMD[fuse]="fuse --sequence $SEQ --out @OUT@ --min-weight 1 --quiet"
CMD[run]="run --sequence $SEQ --depth gt --labels gt --min-weight 1 --save-frames 2 --out @OUT@ --quiet"
CMD[synth]="synth --scene 4 --frames 1 --width 160 --height 120 --out @OUT@ --quiet"
CMD[report]="report --run R0 --no-viewer --out @OUT@ --quiet"
KINDS="stereo fuse run synth report"
declare -A OVERWRITE
for k in stereo fuse run synth report infer; do OVERWRITE[$k]=--overwrite; done
OVERWRITE[experiment]=""
if [ $HAVE_NET = 1 ]; then
  CMD[infer]="infer --sequence $SEQ --cams 0 --out @OUT@ --quiet"
  CMD[experiment]="experiment sweep --sequence $SEQ --gradients 0.05 --radii 0 --min-weights 1 --ranges 5 --pairs 0 --frames 2 --out @OUT@ --quiet"
  KINDS="$KINDS infer experiment"
fi

# run_case NAME EXPECT_RC COMMAND...: runs it, checks the exit code and that nothing outside changed.
run_case() {
  local name=$1 want=$2
  shift 2
  CASES=$((CASES + 1))
  "$@" >out.txt 2>err.txt
  local rc=$?
  [ "$rc" -eq "$want" ] || fail "$name: exit $rc, expected $want ($(tail -1 err.txt))"
  if [ "$want" -eq 2 ]; then
    grep -qE "symbolic link|lies inside the input|lies outside the output|lies inside the finished run folder" err.txt || fail "$name: message does not name the link: $(cat err.txt)"
  fi
  [ "$(sums)" = "$BEFORE" ] || { fail "$name: an input or a file outside the output changed"; BEFORE=$(sums); }
}

for kind in $KINDS; do
  ref=ref_$kind
  # shellcheck disable=SC2086
  "$B" ${CMD[$kind]//@OUT@/$ref} >/dev/null 2>&1 || { fail "$kind: the reference run failed"; continue; }
  # Every level of the layout: at each depth, its first folder and its first file (the manifest
  # excepted); geosem starts in about a second, so every place of every level would take minutes.
  mapfile -t places < <(cd "$ref" && find . -mindepth 1 ! -name geosem-manifest.json -printf '%d %y %P\n' | sort |
                        awk '!seen[$1 " " $2]++ { print $3 }')
  for place in "${places[@]}"; do
    for target in input victim; do
      if [ -d "$ref/$place" ]; then
        dest=$([ $target = input ] && echo "$SEQ/vcam_0" || echo "$PWD/victim/clear_0003/vcam_0")
      else
        dest=$([ $target = input ] && echo "$SEQ/vcam_0/vcam_0_f00001_dmap.bin" || echo "$PWD/victim/notes.txt")
      fi
      if [ $target = input ]; then
        # A fresh folder holding only the link (and its parents).
        rm -rf o1 && mkdir -p "o1/$(dirname "$place")" && ln -s "$dest" "o1/$place"
        # shellcheck disable=SC2086
        run_case "$kind: link at $place -> $target, fresh folder" 2 "$B" ${CMD[$kind]//@OUT@/o1}
      else
        # A finished run whose entry was replaced by the link, with --overwrite where the command
        # has it (experiment resumes instead).
        rm -rf o2 && cp -a "$ref" o2 && rm -rf "o2/$place" && ln -s "$dest" "o2/$place"
        # shellcheck disable=SC2086
        run_case "$kind: link at $place -> $target, finished folder${OVERWRITE[$kind]:+, --overwrite}" 2 "$B" ${CMD[$kind]//@OUT@/o2} ${OVERWRITE[$kind]}
        [ -L "o2/$place" ] || fail "$kind: the link at $place was removed instead of refusing"
      fi
    done
  done
  # --out itself a link into the input (an existing folder, and a folder that does not exist yet).
  rm -f olink && ln -s "$SEQ/vcam_0" olink
  # shellcheck disable=SC2086
  run_case "$kind: --out is a link to a folder of the input" 2 "$B" ${CMD[$kind]//@OUT@/olink}
  rm -f olink && ln -s "$SEQ/new_$kind" olink
  # shellcheck disable=SC2086
  run_case "$kind: --out is a dangling link into the input" 2 "$B" ${CMD[$kind]//@OUT@/olink}
  [ ! -e "$SEQ/new_$kind" ] || fail "$kind: a folder was created inside the input through a dangling --out link"
done

# The training cache lives inside the data: links at each of its levels must not carry a write
# into the data or out of it.
if [ $HAVE_NET = 1 ]; then
  cp -r data tdata && rm tdata/clear_0003/geosem-manifest.json
  TS=tdata/clear_0003
  TRAIN="train --data $TS --epochs 1 --max-images 2 --work-size 64x48 --crop 32x24 --width 0.0625 --quiet"
  # shellcheck disable=SC2086
  "$B" $TRAIN --out t0.pt >/dev/null 2>&1 || fail "training cache: the reference run failed"
  key=$(basename "$(ls -d $TS/.geosem-cache/raw-sgbm-*)")
  cached=$(basename "$(ls $TS/.geosem-cache/$key/*_dmap.bin | head -1)")
  tsums() { find "$TS" -path '*/.geosem-cache' -prune -o -type f -print0 | sort -z | xargs -0 sha1sum; }
  TBEFORE=$(tsums)
  for place in ".geosem-cache" ".geosem-cache/$key" ".geosem-cache/$key/$cached" ".geosem-cache/$key/manifest.json"; do
    for dest in "$PWD/$TS/vcam_0" "$PWD/victim/clear_0003/vcam_0"; do
      [ "${place##*.}" = bin ] || [ "${place##*.}" = json ] && dest=$dest/vcam_0_f00001_dmap.bin
      rm -rf "$TS/.geosem-cache" && mkdir -p "$TS/$(dirname "$place")" && ln -s "$dest" "$TS/$place"
      CASES=$((CASES + 1))
      # shellcheck disable=SC2086
      "$B" $TRAIN --out t1.pt >out.txt 2>err.txt
      rc=$?
      # A link at folder level is refused; one in place of a file is replaced by the atomic
      # rename (never written through), so the run may go on: either way nothing outside changes.
      if [ "${place##*.}" = bin ] || [ "${place##*.}" = json ]; then
        [ $rc -eq 0 ] || [ $rc -eq 2 ] || fail "training cache: link at $place -> $dest: exit $rc ($(tail -1 err.txt))"
      else
        [ $rc -eq 2 ] || fail "training cache: link at $place -> $dest: exit $rc ($(tail -1 err.txt))"
      fi
      [ "$(tsums)" = "$TBEFORE" ] || { fail "training cache: link at $place: the data changed"; TBEFORE=$(tsums); }
      [ "$(sums)" = "$BEFORE" ] || { fail "training cache: link at $place: a file outside changed"; BEFORE=$(sums); }
    done
  done
  rm -rf "$TS/.geosem-cache"
fi

echo "symlinks: $CASES cases, $FAILS failures"
[ "$FAILS" -eq 0 ]
