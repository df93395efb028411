#!/bin/sh
# demo.sh [BUILD] — the main job: generate "a person walks forward then turns
# left" with the bundled model and draw it (called by `make demo`, which has
# already installed what was missing and built BUILD/mola).
#   demo/joints.npy      (T, 22, 3) joint positions in metres
#   demo/filmstrip.svg   every k-th frame as a stick figure, and the path seen from above
#   demo/animation.svg   the motion playing in a loop (open it in a browser)
# DEMO_TEXT, DEMO_SEED and DEMO_OUT override the caption, the seed and the folder.
set -e
cd "$(dirname "$0")/.."
B=${1:-build}
M=$B/mola
TEXT=${DEMO_TEXT:-"a person walks forward then turns left"}
SEED=${DEMO_SEED:-1}
OUT=${DEMO_OUT:-demo}
MODEL=models/mola-small.safetensors
if [ ! -f "$MODEL" ]; then
  echo "demo: $MODEL: the bundled model is missing (train it with: sh tools/train_bundled.sh)" >&2
  exit 2
fi
"$M" generate --model "$MODEL" --text "$TEXT" --seed "$SEED" --out "$OUT"
"$M" render --joints "$OUT/joints.npy" --out "$OUT/filmstrip.svg" --title "$TEXT"
"$M" render --joints "$OUT/joints.npy" --out "$OUT/animation.svg" --animate --title "$TEXT"
echo "demo: \"$TEXT\" -> $OUT/animation.svg and $OUT/filmstrip.svg (open them in a browser)"
