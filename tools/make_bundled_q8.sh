#!/bin/sh
# make_bundled_q8.sh OUT.q8 [EMIT_DIR] [MOLA] [MODEL] — the integer model of the bundled
# float model: `mola quantize --model MODEL --calib DIR --out OUT.q8 [--emit-c EMIT_DIR]`
# with the calibration corpus `mola synth --count 200 --seed 1 --families v1` (the family set
# the committed model was trained on; doc/data.md) and quantize's defaults
# (200 clips for the VAE, 16 clips x 50 guided DDIM steps for the denoiser).
# MODEL defaults to models/mola-small.safetensors, MOLA to build/mola.
# Deterministic (one OpenBLAS thread: the float calibration sums in one order), so
# `tools/make_bundled_q8.sh models/mola-small.q8` regenerates the committed .q8 byte for
# byte from whatever models/mola-small.safetensors is there.
# SYNTH_FAMILIES: the calibration corpus's family set (default v1; a model trained on a v2
# corpus is calibrated with SYNTH_FAMILIES=v2, and the committed .q8 then follows it).
# Q8_FLAGS: extra mola quantize flags, e.g. Q8_FLAGS=--no-encoder for the deployable
# generation + editing image (the encoder left out; cortexm/gen_data.sh links that one).
set -eu
out=$1
emit=${2:-}
mola=${3:-build/mola}
model=${4:-models/mola-small.safetensors}
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
tmp=$(mktemp -d /tmp/mola_q8.XXXXXX)
trap 'rm -rf "$tmp"' EXIT INT TERM
"$mola" --quiet synth --out "$tmp/calib" --count 200 --seed 1 --families "${SYNTH_FAMILIES:-v1}" >/dev/null
if [ -n "$emit" ]; then
  "$mola" --quiet quantize --model "$model" --calib "$tmp/calib" --out "$out" --emit-c "$emit" ${Q8_FLAGS:-}
else
  "$mola" --quiet quantize --model "$model" --calib "$tmp/calib" --out "$out" ${Q8_FLAGS:-}
fi
