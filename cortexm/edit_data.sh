#!/bin/sh
# edit_data.sh GEN [MOLA] [MODEL] — the inputs of the editing program (cortexm/edit_main.c), next
# to the generation's (cortexm/gen_data.sh must have made GEN: GEN/mola-small.q8, the deployable
# image, and GEN/text_emb.npy, the float model's embedding of its caption):
#   GEN/edit/NAME/        mola edit --model GEN/mola-small.q8 --control SPEC --raw-out GEN/edit/NAME/raw
#                         for the release's zigzag path (zigzag = path:zigzag, ref/data/controls.h) and
#                         one in-betweening control (inbetween: the rest pose at the origin and the
#                         same 2 m ahead, 4 frames each end), 100 frames each (L = 26)
#   GEN/edit_input.c      tools/edit_input_to_c.py: the Q16 embedding and controls, the sizes and
#                         the host's checksum of latent + motion + joints of each run
#   GEN/edit_host.txt     "host NAME checksum latent H motion H joints H all H", one line a run
# Seed 7, EDIT_STEPS (default 10) DDIM steps, edit scale 0.6 (the release's), quadratic rho_t,
# one repeat a step, the model's guidance scale.
set -eu
gen=$1
mola=${2:-build/mola}
model=${3:-models/mola-small.safetensors}
steps=${EDIT_STEPS:-10}
seed=7
scale=0.6
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
[ -f "$gen/mola-small.q8" ] && [ -f "$gen/text_emb.npy" ] || { echo "edit_data.sh: run cortexm/gen_data.sh $gen first" >&2; exit 2; }
g=$("$mola" info "$model" | sed -n 's/.*guidance \([0-9.]*\).*/\1/p' | head -1)
cfg=$(echo "$g" | awk '{printf "%d", $1 * 65536 + 0.5}')
rm -rf "$gen/edit"
runs=""
for run in zigzag=path:zigzag inbetween=inbetween; do
  name=${run%%=*} spec=${run#*=}
  "$mola" --quiet edit --model "$gen/mola-small.q8" --text-emb "$gen/text_emb.npy" --control "$spec" --steps "$steps" \
    --seed $seed --cfg "$g" --edit-scale $scale --out "$gen/edit/$name" --raw-out "$gen/edit/$name/raw" >/dev/null
  runs="$runs $name=$gen/edit/$name"
done
/usr/bin/python3 tools/edit_input_to_c.py "$gen/text_emb.npy" "$gen/edit_input.c" "$steps" "$cfg" $seed $scale $runs \
  >"$gen/edit_host.txt"
cat "$gen/edit_host.txt"
