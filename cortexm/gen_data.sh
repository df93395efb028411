#!/bin/sh
# gen_data.sh OUT [MOLA] [MODEL] — the inputs of the whole-generation test program
# (cortexm/gen_main.c), regenerated from whatever float model is there:
#   OUT/mola-small.q8, OUT/mola_q8.{h,c}  tools/make_bundled_q8.sh (mola quantize --emit-c
#                                          --no-encoder: the deployable image, the VAE decoder
#                                          and the denoiser; generation never runs the encoder)
#   OUT/text_emb.npy                       the float model's text embedding of the caption
#   OUT/host/                              mola generate --model OUT/mola-small.q8 --raw-out
#   OUT/gen_input.c                        tools/gen_input_to_c.py: the Q16 embedding, sizes
#                                          and the host's checksum of latent + motion
#   OUT/host.txt                           "host checksum latent H motion H all H"
# The generation: caption "a person walks forward then turns left", seed 7, 196 frames
# (L = 50), GEN_STEPS (default 10) DDIM steps, the model's guidance scale.
set -eu
out=$1
mola=${2:-build/mola}
model=${3:-models/mola-small.safetensors}
steps=${GEN_STEPS:-10}
seed=7
length=196
caption="a person walks forward then turns left"
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
mkdir -p "$out"
Q8_FLAGS=--no-encoder sh tools/make_bundled_q8.sh "$out/mola-small.q8" "$out" "$mola" "$model"
rm -rf "$out/float" "$out/host"
"$mola" --quiet generate --model "$model" --text "$caption" --seed $seed --length $length --steps 1 \
  --out "$out/float" >/dev/null
cp "$out/float/text_emb.npy" "$out/text_emb.npy"
g=$("$mola" info "$model" | sed -n 's/.*guidance \([0-9.]*\).*/\1/p' | head -1)
cfg=$(echo "$g" | awk '{printf "%d", $1 * 65536 + 0.5}')
"$mola" --quiet generate --model "$out/mola-small.q8" --text-emb "$out/text_emb.npy" --seed $seed --length $length \
  --steps "$steps" --cfg "$g" --out "$out/host" --raw-out >/dev/null
L=$(/usr/bin/python3 -c "import numpy as np,sys; print(np.load(sys.argv[1]).shape[1])" "$out/host/latent_q16.npy")
/usr/bin/python3 tools/gen_input_to_c.py "$out/text_emb.npy" "$out/host" "$out/gen_input.c" "$caption" "$L" \
  "$steps" "$cfg" "$seed" >"$out/host.txt"
cat "$out/host.txt"
