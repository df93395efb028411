#!/bin/sh
# cli_float.sh BUILD — the float-reference commands (info, encode,
# decode, denoise, joints, generate): good runs on the small oracle model
# (vectors/ref/small/) and the bad-input battery of the acceptance: missing
# and truncated model files, an unknown config, wrong shape or dtype in any
# .npy, NaN / Inf inputs, lengths out of range -> a one-line error naming
# the file, exit status 2, and no output file.  Prints "ok NAME" / "FAIL NAME".
build=${1:-build}
MOLA=${MOLA:-$build/mola}
V=vectors/ref/small
M=$V/model.safetensors
T=$(mktemp -d /tmp/mola_cli_float.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
export MOLA_MODEL=$M LC_ALL=C

. tests/lib_cli.sh

# expect_fail NAME NEEDLE OUT -- CMD...: exit 2, one stderr line containing
# NEEDLE (the file or flag), and OUT (a path) not created.

# expect_ok NAME -- CMD...: exit 0
expect_ok() {
  name=$1
  shift 2
  "$@" >"$T/stdout" 2>"$T/stderr"
  rc=$?
  if [ "$rc" -ne 0 ]; then bad "$name" "exit $rc: $(head -c 300 "$T/stderr")"; return 1; fi
  ok "$name"
}

# has_shape NAME FILE SHAPE: the .npy header says 'shape': SHAPE
has_shape() {
  if head -c 128 "$2" | grep -aqF "'shape': $3"; then ok "$1"; else bad "$1" "$(head -c 128 "$2" | tr -d '\000')"; fi
}

# mkhdr OUT SHAPE: write a float32 .npy v1 header for SHAPE to OUT.
mkhdr() {
  dict="{'descr': '<f4', 'fortran_order': False, 'shape': $2, }"
  n=$(( ${#dict} + 11 ))
  pad=$(( (64 - n % 64) % 64 ))
  hl=$(( ${#dict} + pad + 1 ))
  {
    printf '\223NUMPY\001\000'
    printf "\\$(printf '%03o' $((hl % 256)))\\$(printf '%03o' $((hl / 256)))"
    printf '%s' "$dict"
    printf "%${pad}s" ''
    printf '\n'
  } >"$1"
}

# mknpy OUT SHAPE DATAFILE...: a float32 .npy of SHAPE whose data are the data
# sections of the given float32 .npy files (numpy's 128-byte v1 headers).
mknpy() {
  out=$1 shape=$2
  shift 2
  dict="{'descr': '<f4', 'fortran_order': False, 'shape': $shape, }"
  n=$(( ${#dict} + 11 ))
  pad=$(( (64 - n % 64) % 64 ))
  hl=$(( ${#dict} + pad + 1 ))
  {
    printf '\223NUMPY\001\000'
    printf "\\$(printf '%03o' $((hl % 256)))\\$(printf '%03o' $((hl / 256)))"
    printf '%s' "$dict"
    printf "%${pad}s" ''
    printf '\n'
    for f in "$@"; do tail -c +129 "$f"; done
  } >"$out"
}

# poison SRC OUT BYTES: a copy of SRC with the first float replaced (NaN or Inf)
poison() {
  cp "$1" "$2"
  printf "$3" | dd of="$2" bs=1 seek=128 conv=notrunc 2>/dev/null
}

if [ ! -x "$MOLA" ] || [ ! -f "$M" ]; then bad cli_float_setup "no $MOLA or $M"; exit 1; fi

# ---- good runs ------------------------------------------------------------------
expect_ok info_runs -- "$MOLA" info "$M" && {
  if grep -q "denoiser" "$T/stdout" && grep -q "weights" "$T/stdout"; then ok info_lists_parts; else bad info_lists_parts; fi
}
expect_ok info_default_model -- "$MOLA" info
expect_ok encode_runs -- "$MOLA" encode --model "$M" --motion $V/enc_motion.npy --out "$T/mu.npy" &&
  has_shape encode_shape "$T/mu.npy" "(16, 16)"
expect_ok encode_sample -- "$MOLA" encode --motion $V/enc_motion.npy --sample --seed 3 --out "$T/z1.npy"
expect_ok encode_sample_again -- "$MOLA" encode --motion $V/enc_motion.npy --sample --seed 3 --out "$T/z2.npy"
if cmp -s "$T/z1.npy" "$T/z2.npy" && ! cmp -s "$T/z1.npy" "$T/mu.npy"; then ok encode_sample_seeded; else bad encode_sample_seeded; fi
expect_ok encode_noise -- "$MOLA" encode --motion $V/enc_motion.npy --sample --noise $V/enc_noise.npy --out "$T/zn.npy"
expect_ok decode_runs -- "$MOLA" decode --latent $V/dec_latent.npy --out "$T/x.npy" &&
  has_shape decode_shape "$T/x.npy" "(48, 264)"
expect_ok decode_raw -- "$MOLA" decode --latent $V/dec_latent.npy --raw --out "$T/xr.npy"
if ! cmp -s "$T/x.npy" "$T/xr.npy"; then ok decode_raw_differs; else bad decode_raw_differs; fi
expect_ok denoise_runs -- "$MOLA" denoise --latent $V/den_zt.npy --timestep 57 --text-emb $V/den_text.npy --out "$T/e.npy" &&
  has_shape denoise_shape "$T/e.npy" "(16, 12)"
expect_ok denoise_cfg -- "$MOLA" denoise --latent $V/den_zt.npy --timestep 57 --text-emb $V/den_text.npy --cfg 11 --out "$T/ec.npy"
expect_ok denoise_cfg1 -- "$MOLA" denoise --latent $V/den_zt.npy --timestep 57 --text-emb $V/den_text.npy --cfg 1 --out "$T/e1.npy"
if cmp -s "$T/e.npy" "$T/e1.npy" && ! cmp -s "$T/e.npy" "$T/ec.npy"; then ok denoise_cfg1_is_conditional; else bad denoise_cfg1_is_conditional; fi
expect_ok joints_runs -- "$MOLA" joints --features $V/joints_features.npy --out "$T/j.npy" &&
  has_shape joints_shape "$T/j.npy" "(40, 22, 3)"
expect_ok generate_runs -- "$MOLA" generate --text-emb $V/ddim_text.npy --init-noise $V/ddim_init.npy --steps 10 --out "$T/gen" &&
  has_shape generate_latent_shape "$T/gen/latent.npy" "(16, 50)" &&
  has_shape generate_features_shape "$T/gen/features.npy" "(90, 263)" &&
  has_shape generate_joints_shape "$T/gen/joints.npy" "(90, 22, 3)"
expect_ok generate_length -- "$MOLA" generate --text-emb $V/ddim_text.npy --length 37 --steps 3 --seed 1 --quiet --out "$T/gen37" &&
  has_shape generate_length_latent "$T/gen37/latent.npy" "(16, 10)" &&
  has_shape generate_length_features "$T/gen37/features.npy" "(37, 263)"

# ---- batch axis: optional everywhere and kept -----------------------------------------
mknpy "$T/lat2.npy" "(2, 16, 12)" $V/dec_latent.npy $V/dec_latent.npy
expect_ok decode_batch -- "$MOLA" decode --latent "$T/lat2.npy" --out "$T/x2.npy" && has_shape decode_batch_shape "$T/x2.npy" "(2, 48, 264)"
# each batch element equals the unbatched run, byte for byte
mknpy "$T/x2ref.npy" "(2, 48, 264)" "$T/x.npy" "$T/x.npy"
if cmp -s "$T/x2.npy" "$T/x2ref.npy"; then ok decode_batch_equals_single; else bad decode_batch_equals_single; fi
mknpy "$T/m2.npy" "(2, 64, 264)" $V/enc_motion.npy $V/enc_motion.npy
expect_ok encode_batch -- "$MOLA" encode --motion "$T/m2.npy" --out "$T/mu2.npy" && has_shape encode_batch_shape "$T/mu2.npy" "(2, 16, 16)"
mknpy "$T/zt2.npy" "(2, 16, 12)" $V/den_zt.npy $V/den_zt.npy
mknpy "$T/txt2.npy" "(2, 128)" $V/den_text.npy $V/den_text.npy
expect_ok denoise_batch -- "$MOLA" denoise --latent "$T/zt2.npy" --timestep 57 --text-emb "$T/txt2.npy" --cfg 11 --out "$T/e2.npy" &&
  has_shape denoise_batch_shape "$T/e2.npy" "(2, 16, 12)"
mknpy "$T/f2.npy" "(2, 40, 263)" $V/joints_features.npy $V/joints_features.npy
expect_ok joints_batch -- "$MOLA" joints --features "$T/f2.npy" --out "$T/j2.npy" && has_shape joints_batch_shape "$T/j2.npy" "(2, 40, 22, 3)"
mknpy "$T/gt2.npy" "(2, 128)" $V/ddim_text.npy $V/ddim_text.npy
expect_ok generate_batch -- "$MOLA" generate --text-emb "$T/gt2.npy" --length 20 --steps 2 --out "$T/genb" &&
  has_shape generate_batch_latent "$T/genb/latent.npy" "(2, 16, 6)" &&
  has_shape generate_batch_features "$T/genb/features.npy" "(2, 20, 263)" &&
  has_shape generate_batch_joints "$T/genb/joints.npy" "(2, 20, 22, 3)"

# ---- bad model files ------------------------------------------------------------------
head -c 1000 "$M" >"$T/trunc.safetensors"
head -c $(( $(wc -c <"$M") - 7 )) "$M" >"$T/trunc2.safetensors"
: >"$T/empty.safetensors"
# an unknown config key (same length, so the header stays valid JSON)
sed 's/min_frames/min_framez/' "$M" >"$T/unknown.safetensors"
# a config value out of range
sed 's/"down_t\\":2/"down_t\\":9/' "$M" >"$T/range.safetensors"
# a misnamed tensor (same length): a missing one and an unexpected one
sed 's/vae.decoder.model.0.bias/vae.decoder.model.0.bjas/' "$M" >"$T/misnamed.safetensors"
for f in missing trunc trunc2 empty unknown range misnamed; do
  p="$T/$f.safetensors"
  expect_fail "info_model_$f" "$p" "$T/none" -- "$MOLA" info "$p"
  expect_fail "encode_model_$f" "$p" "$T/o.npy" -- "$MOLA" encode --model "$p" --motion $V/enc_motion.npy --out "$T/o.npy"
  expect_fail "decode_model_$f" "$p" "$T/o.npy" -- "$MOLA" decode --model "$p" --latent $V/dec_latent.npy --out "$T/o.npy"
  expect_fail "denoise_model_$f" "$p" "$T/o.npy" -- "$MOLA" denoise --model "$p" --latent $V/den_zt.npy --timestep 1 --text-emb $V/den_text.npy --out "$T/o.npy"
  expect_fail "joints_model_$f" "$p" "$T/o.npy" -- "$MOLA" joints --model "$p" --features $V/joints_features.npy --out "$T/o.npy"
  expect_fail "generate_model_$f" "$p" "$T/od" -- "$MOLA" generate --model "$p" --text-emb $V/ddim_text.npy --steps 2 --out "$T/od"
done
expect_fail unknown_config_names_key "min_framez" "$T/none" -- "$MOLA" info "$T/unknown.safetensors"
expect_fail range_config_names_field "down_t" "$T/none" -- "$MOLA" info "$T/range.safetensors"
expect_fail misnamed_tensor_named "vae.decoder.model.0.b" "$T/none" -- "$MOLA" info "$T/misnamed.safetensors"

# ---- bad tensors: shape, dtype, NaN, Inf -------------------------------------------------
poison $V/enc_motion.npy "$T/nan_motion.npy" '\000\000\300\177'
poison $V/enc_motion.npy "$T/inf_motion.npy" '\000\000\200\177'
poison $V/dec_latent.npy "$T/nan_latent.npy" '\000\000\300\177'
poison $V/den_zt.npy "$T/inf_zt.npy" '\000\000\200\377'
poison $V/den_text.npy "$T/nan_text.npy" '\000\000\300\177'
poison $V/joints_features.npy "$T/nan_feats.npy" '\000\000\300\177'
poison $V/ddim_init.npy "$T/nan_init.npy" '\000\000\300\177'
I32=$V/ddim_timesteps.npy
head -c 200 $V/enc_motion.npy >"$T/trunc.npy"
for x in "$T/nan_motion.npy:NaN" "$T/inf_motion.npy:Inf" "$V/den_zt.npy:shape" "$I32:dtype" "$T/trunc.npy:trunc" "$T/absent.npy:absent"; do
  f=${x%%:*} k=${x##*:}
  expect_fail "encode_motion_$k" "$f" "$T/o.npy" -- "$MOLA" encode --motion "$f" --out "$T/o.npy"
done
for x in "$T/nan_latent.npy:NaN" "$V/enc_motion.npy:shape" "$I32:dtype" "$V/den_text.npy:rank"; do
  f=${x%%:*} k=${x##*:}
  expect_fail "decode_latent_$k" "$f" "$T/o.npy" -- "$MOLA" decode --latent "$f" --out "$T/o.npy"
done
expect_fail encode_noise_shape "$V/dec_latent.npy" "$T/o.npy" -- "$MOLA" encode --motion $V/enc_motion.npy --sample --noise $V/dec_latent.npy --out "$T/o.npy"
for x in "$T/inf_zt.npy:Inf" "$V/enc_motion.npy:shape" "$I32:dtype"; do
  f=${x%%:*} k=${x##*:}
  expect_fail "denoise_latent_$k" "$f" "$T/o.npy" -- "$MOLA" denoise --latent "$f" --timestep 5 --text-emb $V/den_text.npy --out "$T/o.npy"
done
for x in "$T/nan_text.npy:NaN" "$V/kit_den_text.npy:shape" "$I32:dtype"; do
  f=${x%%:*} k=${x##*:}
  expect_fail "denoise_text_$k" "$f" "$T/o.npy" -- "$MOLA" denoise --latent $V/den_zt.npy --timestep 5 --text-emb "$f" --out "$T/o.npy"
  expect_fail "generate_text_$k" "$f" "$T/od" -- "$MOLA" generate --text-emb "$f" --steps 2 --out "$T/od"
done
mknpy "$T/txt3.npy" "(3, 128)" $V/den_text.npy $V/den_text.npy $V/den_text.npy
expect_fail denoise_batch_mismatch "$T/txt3.npy" "$T/o.npy" -- "$MOLA" denoise --latent "$T/zt2.npy" --timestep 5 --text-emb "$T/txt3.npy" --out "$T/o.npy"
for x in "$T/nan_feats.npy:NaN" "$V/den_zt.npy:shape" "$I32:dtype"; do
  f=${x%%:*} k=${x##*:}
  expect_fail "joints_features_$k" "$f" "$T/o.npy" -- "$MOLA" joints --features "$f" --out "$T/o.npy"
done
for x in "$T/nan_init.npy:NaN" "$V/den_zt.npy:shape" "$I32:dtype"; do
  f=${x%%:*} k=${x##*:}
  expect_fail "generate_init_$k" "$f" "$T/od" -- "$MOLA" generate --text-emb $V/ddim_text.npy --init-noise "$f" --steps 2 --out "$T/od"
done
# the initial latent must match the latent length of --length: (16, 10) for 37
expect_fail generate_init_length_mismatch "$V/ddim_init.npy" "$T/od" -- "$MOLA" generate --text-emb $V/ddim_text.npy --init-noise $V/ddim_init.npy --length 37 --steps 2 --out "$T/od"

# ---- out-of-range lengths and numbers ----------------------------------------------------
expect_fail generate_length_short "--length" "$T/od" -- "$MOLA" generate --text-emb $V/ddim_text.npy --length 5 --out "$T/od"
expect_fail generate_length_long "--length" "$T/od" -- "$MOLA" generate --text-emb $V/ddim_text.npy --length 201 --out "$T/od"
expect_fail generate_length_zero "--length" "$T/od" -- "$MOLA" generate --text-emb $V/ddim_text.npy --length 0 --out "$T/od"
expect_fail generate_steps_zero "--steps" "$T/od" -- "$MOLA" generate --text-emb $V/ddim_text.npy --steps 0 --out "$T/od"
expect_fail generate_steps_big "--steps" "$T/od" -- "$MOLA" generate --text-emb $V/ddim_text.npy --steps 1001 --out "$T/od"
expect_fail generate_cfg_nan "--cfg" "$T/od" -- "$MOLA" generate --text-emb $V/ddim_text.npy --cfg nan --out "$T/od"
expect_fail denoise_timestep_big "--timestep" "$T/o.npy" -- "$MOLA" denoise --latent $V/den_zt.npy --timestep 1000 --text-emb $V/den_text.npy --out "$T/o.npy"
expect_fail denoise_timestep_neg "--timestep" "$T/o.npy" -- "$MOLA" denoise --latent $V/den_zt.npy --timestep -1 --text-emb $V/den_text.npy --out "$T/o.npy"
expect_fail encode_seed_bad "--seed" "$T/o.npy" -- "$MOLA" encode --motion $V/enc_motion.npy --sample --seed x --out "$T/o.npy"
# a 4-frame latent is fine for the VAE; a motion shorter than the latent factor is not
mkhdr "$T/short.npy" "(3, 264)"
tail -c +129 $V/enc_motion.npy | head -c $((3 * 264 * 4)) >>"$T/short.npy"
expect_fail encode_too_short "$T/short.npy" "$T/o.npy" -- "$MOLA" encode --motion "$T/short.npy" --out "$T/o.npy"

# ---- text and usage --------------------------------------------------------------------------
expect_fail generate_text_no_encoder "text encoder" "$T/od" -- "$MOLA" generate --text "a person walks" --out "$T/od"
expect_fail generate_text_and_emb "--text" "$T/od" -- "$MOLA" generate --text "a person walks" --text-emb $V/ddim_text.npy --out "$T/od"
expect_fail generate_no_text "--text" "$T/od" -- "$MOLA" generate --out "$T/od"
expect_fail encode_unknown_flag "--bogus" "$T/o.npy" -- "$MOLA" encode --motion $V/enc_motion.npy --bogus --out "$T/o.npy"
expect_fail decode_missing_out "--out" "$T/o.npy" -- "$MOLA" decode --latent $V/dec_latent.npy
expect_fail decode_out_is_dir "$T" "$T/o.npy" -- "$MOLA" decode --latent $V/dec_latent.npy --out "$T"
exit 0
