#!/bin/sh
# make_q8_seeds.sh [BUILD] — the seed corpus of tests/fuzz/fuzz_q8.c:
# real .q8 images made by `mola quantize` (calibrated on a 24-clip `mola synth`
# corpus) from
#   tiny-relu.q8    a 1-iteration train-vae model: width 2, depth 1, down_t 1, relu, root_pos_rot
#   tiny-leaky.q8   width 3, depth 2, growth 3, down_t 2, leakyrelu, encoder input "all"
#   small.q8        vectors/ref/small/model.safetensors (the conformance model; with its
#                   denoiser when the quantiser writes .q8 version 2)
# into tests/fuzz/corpus/q8/ (each < 200 KB).  Deterministic: fixed seeds.
set -eu
build=${1:-build}
MOLA=${MOLA:-$build/mola}
out=tests/fuzz/corpus/q8
T=$(mktemp -d /tmp/mola_q8_seeds.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
"$MOLA" --quiet synth --out "$T/calib" --count 24 --seed 3 >/dev/null
cfg() { # name act encoder_input latent width down_t depth growth max_frames
  cat >"$T/$1.json" <<JSON
{"dataset": "t2m", "encoder_input": "$3", "vae_act": "$2", "n_joints": 22, "n_feats": 263,
 "latent_dim": $4, "width": $5, "down_t": $6, "depth": $7, "dilation_growth": $8,
 "dit_dim": 32, "dit_depth": 1, "dit_heads": 1, "ff_hidden": 8, "n_fourier": 4,
 "max_frames": $9, "min_frames": 4, "guidance": 11}
JSON
  "$MOLA" --quiet train-vae --data "$T/calib" --config "$T/$1.json" --out "$T/$1.safetensors" \
    --iters 1 --batch 2 --window 16 --seed 1 --threads 1 >/dev/null
}
cfg tiny-relu relu root_pos_rot 2 2 1 1 1 40
cfg tiny-leaky leakyrelu all 3 3 2 2 3 48
mkdir -p "$out"
for m in tiny-relu tiny-leaky; do
  "$MOLA" --quiet quantize --model "$T/$m.safetensors" --calib "$T/calib" --out "$out/$m.q8"
done
"$MOLA" --quiet quantize --model vectors/ref/small/model.safetensors --calib "$T/calib" --out "$out/small.q8"
ls -l "$out"
