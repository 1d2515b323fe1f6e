#!/usr/bin/env bash
# Settings declared once (core/options.h): the fusion flags that geosem run and geosem fuse share
# read the same in both --help texts, the network's in run, infer and experiment (the one intended difference: --min-weight's default, 4 for
# the network pipeline and 2 for files, FileFusionDefaults), and the Python Mapper's docstring
# lists fuse's defaults from the same declaration.
#   tests/options_once.sh BUILD/geosem [BUILD/python]
set -uo pipefail
B=$1
PY=${2:-$(dirname "$B")/python}
fails=0
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }
flag_line() { "$B" "$1" --help | grep -E "^ +$2 " | sed 's/  */ /g'; }
for f in --voxel --trunc --max-weight --weight-ref-depth --alloc-stride --max-jump --threads --weighting --bayes; do
  r=$(flag_line run "$f"); u=$(flag_line fuse "$f")
  [ -n "$r" ] || fail "run --help has no $f"
  [ "$r" = "$u" ] || fail "$f differs: run '$r', fuse '$u'"
done
# The network's settings read the same in run, infer and experiment.
for f in --model --device --flip-average --full-res-raw; do
  r=$(flag_line run "$f")
  for c in infer "experiment table4"; do
    u=$("$B" $c --help | grep -E "^ +$f " | sed 's/  */ /g')
    [ "$r" = "$u" ] || fail "$f differs: run '$r', $c '$u'"
  done
done
r=$(flag_line run --min-weight); u=$(flag_line fuse --min-weight)
[ "${r/FLOAT=4/FLOAT=2}" = "$u" ] || fail "--min-weight: run '$r', fuse '$u' (only the default may differ)"
if [ -d "$PY/geosem" ] && /usr/bin/python3 -c "import numpy" 2>/dev/null; then
  doc=$(PYTHONPATH=$PY /usr/bin/python3 -c "import geosem; print(geosem.Mapper.__doc__)")
  for f in --voxel --trunc --min-weight --max-weight --alloc-stride --threads; do
    default=$(flag_line fuse "$f" | sed -E 's/^ *[^ ]+ [A-Z]+=([^ ]+) .*/\1/')
    name=${f#--}; name=${name//-/_}
    echo "$doc" | grep -qE "^ +$name=$default " || fail "geosem.Mapper's docstring does not list $name=$default (fuse --help)"
  done
fi
echo "options_once: $fails failures"
[ "$fails" -eq 0 ]
