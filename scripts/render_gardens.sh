# Sourced by the make_*_data.sh scripts: the one render loop of their training-style gardens.
#   render_pairs NAME OUT SHIFT SCENE...
# renders each scene (4 rig positions, all cameras, no GT cloud) into OUT twice: in lighting
# ENVS[i % 5] at 4.1 m steps and in ENVS[(i + SHIFT) % 5] at 4.7 m steps, i = the scene's index,
# so that all five lightings are used equally. A finished sequence (its manifest,
# io/run_folder.h) is kept; an unfinished one is replaced. Needs $B (the geosem binary).
ENVS=(clear cloudy overcast sunset twilight)
render_one() {  # render_one OUT SCENE ENV STEP
  [ -f "$1/${3}_$2/geosem-manifest.json" ] ||
    $B synth --scene "$2" --env "$3" --frames 4 --step "$4" --no-gt --quiet --out "$1"
}
render_pairs() {
  local name=$1 out=$2 shift_by=$3 i=0
  shift 3
  mkdir -p "$out"
  for s in "$@"; do
    local e1=${ENVS[$(( i % 5 ))]} e2=${ENVS[$(( (i + shift_by) % 5 ))]}
    render_one "$out" "$s" "$e1" 4.1
    render_one "$out" "$s" "$e2" 4.7
    i=$(( i + 1 ))
    echo "$name: scene $s ($e1, $e2) done ($i/$#)"
  done
}
