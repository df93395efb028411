#!/bin/sh
# gallery.sh [-b MOLA] [-m MODEL] [-s SEED] [-o DOCDIR] — the caption gallery
# of the bundled model ("five different captions, five different
# motions"; the README's gallery): for each caption below, `mola generate`
# with one seed, a filmstrip doc/img/gallery_NN.svg, and `mola describe`'s
# numbers; one zigzag edit (r = 1 and 2) with its control drawn in.  Writes the table
# DOCDIR/gallery.md (included by doc/results.md and the README).
#   sh tools/gallery.sh                 (after make; about a minute)
set -eu
export LC_ALL=C
MOLA=build/mola
MODEL=models/mola-small.safetensors
SEED=1
DOC=doc
while getopts b:m:s:o: o; do
  case $o in b) MOLA=$OPTARG ;; m) MODEL=$OPTARG ;; s) SEED=$OPTARG ;; o) DOC=$OPTARG ;;
  *) sed -n 2,8p "$0" >&2; exit 2 ;; esac
done
[ -x "$MOLA" ] || { echo "gallery: $MOLA: no such executable (run make)" >&2; exit 2; }
[ -f "$MODEL" ] || { echo "gallery: $MODEL: no such model" >&2; exit 2; }
W=$(mktemp -d /tmp/mola_gallery.XXXXXX)
trap 'rm -rf "$W"' EXIT INT TERM
mkdir -p "$DOC/img"
CTRL=../shared/data/mola-demo-controls

# caption | what to look for in the numbers
cat > "$W/captions" <<'TXT'
a person walks forward then turns left|travel forward, turn > 0 (left)
a man runs forward|travel forward, speed > 2 m/s
a person walks backwards slowly|travel backwards
a person jumps up and down three times|pelvis rises, no travel
a person raises both hands over the head|hands above the head, no travel
a person does squats three times|pelvis drops, no travel
a person kicks the right leg out in front twice|a foot high, no travel
a person waves hello with the right hand|a hand above the head, no travel
TXT

tab=$W/gallery.md
{
  echo "| # | caption | what \`mola describe\` measures on the generated motion | expected |"
  echo "|---:|---|---|---|"
} > "$tab"
k=0
while IFS='|' read -r text expect; do
  k=$((k + 1))
  nn=$(printf %02d "$k")
  "$MOLA" --quiet generate --model "$MODEL" --text "$text" --seed "$SEED" --out "$W/g$nn" >/dev/null
  "$MOLA" --quiet render --joints "$W/g$nn/joints.npy" --out "$DOC/img/gallery_$nn.svg" --title "$text"
  sum=$("$MOLA" describe --joints "$W/g$nn/joints.npy" | head -1)
  echo "| $k | $text | $sum | $expect |" >> "$tab"
  echo "gallery $nn: $text -> $sum"
done < "$W/captions"

# one edit: the zigzag pelvis path of the MoLA release, r = 1 and r = 3
if ls "$CTRL"/*zigzag*.npy >/dev/null 2>&1; then
  zz=$(ls "$CTRL"/*zigzag*.npy 2>/dev/null | head -1)
  text="a person walks forward"
  for r in 1 2; do
    "$MOLA" --quiet edit --model "$MODEL" --text "$text" --control "$zz" --repeats "$r" --seed "$SEED" \
      --out "$W/e$r" >/dev/null
    "$MOLA" --quiet render --joints "$W/e$r/joints.npy" --control "$zz" --out "$DOC/img/gallery_edit_r$r.svg" \
      --title "$text + zigzag control (r = $r)"
    err=$(sed -n 's/.*"kps_mean_err": *\([0-9.e+-]*\).*/\1/p' "$W/e$r/control_error.json")
    echo "| edit r=$r | $text, zigzag pelvis path | kps_mean_err $err m | follows the path |" >> "$tab"
    echo "gallery edit r=$r: kps_mean_err $err m"
  done
fi
{
  echo "<!-- written by tools/gallery.sh (model $(basename "$MODEL"), seed $SEED, $(date -u +%Y-%m-%d)); do not edit -->"
  cat "$tab"
} > "$DOC/gallery.md.tmp" && mv "$DOC/gallery.md.tmp" "$DOC/gallery.md"
echo "gallery: $DOC/gallery.md and $DOC/img/gallery_*.svg"
