#!/bin/sh
# make_fixed_dit_vectors.sh BUILD — the bit-exact vectors of the integer
# denoiser and sampler (vectors/fixed/dit/), made by the integer engine itself
# (tests/test_fixed_dit.c and tests/cli_fixed.sh check that every build gives
# exactly these integers; the accuracy against PyTorch is tested separately
# on vectors/ref/small).
#   small.q8          the small model of vectors/ref/small quantised on a
#                     24-clip synthetic corpus (mola synth --seed 7)
#   eps_t999.npy      int32 Q16 denoise(den_zt, t 999, den_text), no guidance
#   eps_cfg_t57.npy   int32 Q16 the guided eps at t 57, cfg 11
#   gen_latent.npy    int32 Q16 (16, 10): 10 guided steps (cfg 11) from ddimlen_init, ddim_text
#   gen_motion.npy    int16 (40, 264): its integer decode
set -e
# one OpenBLAS thread: the float calibration sums in one order (as make_vectors.sh)
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
build=${1:-build}
MOLA=${MOLA:-$build/mola}
V=vectors/ref/small
O=vectors/fixed/dit
T=$(mktemp -d /tmp/mola_dit_vec.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
mkdir -p $O
"$MOLA" --quiet synth --out "$T/calib" --count 24 --seed 7 --families v1 >/dev/null  # v1: the vectors' bytes
"$MOLA" --quiet quantize --model $V/model.safetensors --calib "$T/calib" --out $O/small.q8 --dit-clips 8 --dit-steps 20
"$MOLA" --quiet denoise --model $O/small.q8 --latent $V/den_zt.npy --timestep 999 --text-emb $V/den_text.npy \
  --out "$T/e.npy" --raw-out $O/eps_t999.npy
"$MOLA" --quiet denoise --model $O/small.q8 --latent $V/den_zt.npy --timestep 57 --text-emb $V/den_text.npy \
  --cfg 11 --out "$T/e.npy" --raw-out $O/eps_cfg_t57.npy
"$MOLA" --quiet generate --model $O/small.q8 --text-emb $V/ddim_text.npy --init-noise $V/ddimlen_init.npy \
  --length 37 --steps 10 --cfg 11 --out "$T/g" --raw-out
cp "$T/g/latent_q16.npy" $O/gen_latent.npy
cp "$T/g/motion_s16.npy" $O/gen_motion.npy
ls -l $O
