#!/bin/sh
# cli_guards.sh BUILD — numerical guards (doc/reliability.md,
# "Numerical guards"), on the small oracle model (vectors/ref/small/):
#  - guidance: --cfg 0 disables guidance as the release's sampler does
#    (scale 0 -> the conditional prediction alone, i.e. the same as --cfg 1;
#    the text still matters); --cfg 1000 (the largest accepted) gives finite outputs; above
#    1000, negative, NaN, Inf: a one-line error, exit 2, no output;
#  - --steps 1 and 1000 (the training schedule's length) give finite
#    outputs; 0 and 1001 are refused;
#  - --length at the model's minimum and maximum (10, 200 frames) gives
#    exactly that many frames; 9 and 201 are refused;
#  - all-zero and constant inputs (text embedding, latent, motion, features)
#    give finite outputs;
#  - mola edit: --cfg 0 = --cfg 1, --cfg 1000 and --steps 1 finite, --length
#    10 and 200 exact, 9 / 201 / steps 0 / 1001 / cfg 1000.5 refused,
#    --edit-scale 1000 finite, 1e6 refused at the end (positions beyond 10 km),
#    above 1e6 refused as an option.
# "Finite" is checked by feeding the output to a command that refuses NaN/Inf
# in its inputs (decode for latents, joints for features, render for joints).
# Prints "ok NAME" / "FAIL NAME".
build=${1:-build}
MOLA=${MOLA:-$build/mola}
V=vectors/ref/small
M=$V/model.safetensors
T=$(mktemp -d /tmp/mola_cli_guards.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
export LC_ALL=C
unset MOLA_MODEL

. tests/lib_cli.sh

run() { # run NAME -- CMD...: exit 0
  name=$1
  shift 2
  if "$@" >"$T/stdout" 2>"$T/stderr"; then return 0; fi
  bad "$name" "exit $?: $(head -c 300 "$T/stderr")"
  return 1
}

refuse() { # refuse NAME NEEDLE OUT -- CMD...: exit 2, one line naming NEEDLE, no OUT
  name=$1 needle=$2 out=$3
  shift 4
  "$@" >"$T/stdout" 2>"$T/stderr"
  rc=$?
  if [ "$rc" -eq 2 ] && [ "$(wc -l <"$T/stderr")" -eq 1 ] && grep -qF -- "$needle" "$T/stderr" && [ ! -e "$out" ]; then
    ok "$name"
  else
    bad "$name" "rc $rc: $(head -c 300 "$T/stderr")"
  fi
}

# finite_gen NAME DIR: latent, features and joints of a generate run are finite
finite_gen() {
  if run "$1" -- "$MOLA" decode --model "$M" --latent "$2/latent.npy" --out "$T/chk_x.npy" &&
     run "$1" -- "$MOLA" joints --model "$M" --features "$2/features.npy" --out "$T/chk_j.npy" &&
     run "$1" -- "$MOLA" render --joints "$2/joints.npy" --out "$T/chk.svg"; then
    ok "$1"
  fi
}

has_shape() {
  if head -c 128 "$2" | grep -aqF "'shape': $3"; then ok "$1"; else bad "$1" "$(head -c 128 "$2" | tr -d '\000')"; fi
}

# npy FILE SHAPE BYTE COUNT: float32 .npy of COUNT elements whose four bytes are all BYTE
# (octal: 000 -> 0.0, 077 -> 0.7470588 everywhere)
npy() {
  dict="{'descr': '<f4', 'fortran_order': False, 'shape': $2, }"
  n=$(( ${#dict} + 11 ))
  pad=$(( (64 - n % 64) % 64 ))
  hl=$(( ${#dict} + pad + 1 ))
  {
    printf '\223NUMPY\001\000'
    printf "\\$(printf '%03o' $((hl % 256)))\\$(printf '%03o' $((hl / 256)))"
    printf '%s' "$dict"
    printf "%${pad}s\n" ""
    head -c $(($4 * 4)) /dev/zero | tr '\000' "\\$3"
  } >"$1"
}

G="--model $M --length 40 --seed 7 --quiet"
E1=$V/den_text.npy E2=$V/ddim_text.npy
if cmp -s "$E1" "$E2"; then bad "fixture: two different text embeddings"; fi

# ---- guidance scale
run cfg0_a -- "$MOLA" generate $G --steps 4 --cfg 0 --text-emb "$E1" --out "$T/c0a" &&
run cfg1_a -- "$MOLA" generate $G --steps 4 --cfg 1 --text-emb "$E1" --out "$T/c1a" &&
if cmp -s "$T/c0a/latent.npy" "$T/c1a/latent.npy"; then ok "cfg 0 = no guidance = cfg 1 (the release)"
else bad "cfg 0 = no guidance = cfg 1 (the release)"; fi
run cfg0_b -- "$MOLA" generate $G --steps 4 --cfg 0 --text-emb "$E2" --out "$T/c0b" &&
if cmp -s "$T/c0a/latent.npy" "$T/c0b/latent.npy"; then bad "cfg 0 still follows the text"; else ok "cfg 0 still follows the text"; fi
run cfg11 -- "$MOLA" generate $G --steps 4 --cfg 11 --text-emb "$E1" --out "$T/c11" &&
if cmp -s "$T/c0a/latent.npy" "$T/c11/latent.npy"; then bad "cfg 11 differs from cfg 0"; else ok "cfg 11 differs from cfg 0"; fi
run cfg1000 -- "$MOLA" generate $G --steps 4 --cfg 1000 --text-emb "$E1" --out "$T/c1000" && finite_gen "cfg 1000 finite" "$T/c1000"
for s in 1000.5 1e30 -1 nan inf; do
  refuse "cfg $s refused" "--cfg" "$T/cbad" -- "$MOLA" generate $G --steps 2 --cfg "$s" --text-emb "$E1" --out "$T/cbad"
done

# ---- steps
run steps1 -- "$MOLA" generate $G --steps 1 --text-emb "$E1" --out "$T/s1" && finite_gen "steps 1 finite" "$T/s1"
run steps1000 -- "$MOLA" generate $G --steps 1000 --text-emb "$E1" --out "$T/s1000" && finite_gen "steps 1000 finite" "$T/s1000"
for s in 0 1001 -3; do
  refuse "steps $s refused" "--steps" "$T/sbad" -- "$MOLA" generate $G --steps "$s" --text-emb "$E1" --out "$T/sbad"
done

# ---- length (the small model: frames 10..200)
for l in 10 200; do
  run "length $l" -- "$MOLA" generate --model "$M" --length $l --steps 2 --quiet --text-emb "$E1" --out "$T/l$l" &&
  has_shape "length $l gives $l frames" "$T/l$l/features.npy" "($l, 263)" && finite_gen "length $l finite" "$T/l$l"
done
for l in 9 201 0x10; do
  refuse "length $l refused" "--length" "$T/lbad" -- "$MOLA" generate --model "$M" --length $l --steps 2 --text-emb "$E1" --out "$T/lbad"
done

# ---- all-zero and constant inputs
npy "$T/text0.npy" '(128,)' 000 128
npy "$T/textc.npy" '(128,)' 077 128
npy "$T/lat0.npy" '(16, 12)' 000 192
npy "$T/latc.npy" '(16, 12)' 077 192
npy "$T/mot0.npy" '(64, 264)' 000 16896
npy "$T/motc.npy" '(64, 264)' 077 16896
npy "$T/feat0.npy" '(40, 263)' 000 10520
for k in 0 c; do
  run "generate text$k" -- "$MOLA" generate $G --steps 3 --text-emb "$T/text$k.npy" --out "$T/g$k" && finite_gen "generate text$k finite" "$T/g$k"
  run "decode lat$k" -- "$MOLA" decode --model "$M" --latent "$T/lat$k.npy" --out "$T/d$k.npy" &&
    run "decode lat$k" -- "$MOLA" joints --model "$M" --features "$T/d$k.npy" --out "$T/dj$k.npy" && ok "decode lat$k finite"
  run "encode mot$k" -- "$MOLA" encode --model "$M" --motion "$T/mot$k.npy" --out "$T/e$k.npy" &&
    run "encode mot$k" -- "$MOLA" decode --model "$M" --latent "$T/e$k.npy" --out "$T/ed$k.npy" && ok "encode mot$k finite"
done
run "joints feat0" -- "$MOLA" joints --model "$M" --features "$T/feat0.npy" --out "$T/j0.npy" &&
  run "joints feat0" -- "$MOLA" render --joints "$T/j0.npy" --out "$T/j0.svg" && ok "joints feat0 finite"
run "denoise zeros" -- "$MOLA" denoise --model "$M" --latent "$T/lat0.npy" --timestep 999 --cfg 1000 --text-emb "$T/text0.npy" --out "$T/eps0.npy" &&
  run "denoise zeros" -- "$MOLA" decode --model "$M" --latent "$T/eps0.npy" --out "$T/eps0d.npy" && ok "denoise zeros cfg 1000 finite"

# ---- editing (mola edit: the same sampler with the control gradient)
X="--model $M --text-emb $E1 --control path:zigzag --seed 7 --quiet"
run edit_cfg0 -- "$MOLA" edit $X --length 40 --steps 3 --cfg 0 --out "$T/ec0" &&
run edit_cfg1 -- "$MOLA" edit $X --length 40 --steps 3 --cfg 1 --out "$T/ec1" &&
if cmp -s "$T/ec0/latent.npy" "$T/ec1/latent.npy"; then ok "edit cfg 0 = no guidance = cfg 1"
else bad "edit cfg 0 = no guidance = cfg 1"; fi
run edit_cfg1000 -- "$MOLA" edit $X --length 40 --steps 3 --cfg 1000 --out "$T/ec1000" && finite_gen "edit cfg 1000 finite" "$T/ec1000"
run edit_steps1 -- "$MOLA" edit $X --length 40 --steps 1 --out "$T/es1" && finite_gen "edit steps 1 finite" "$T/es1"
for l in 10 200; do
  run "edit length $l" -- "$MOLA" edit $X --length $l --steps 2 --out "$T/el$l" &&
  has_shape "edit length $l gives $l frames" "$T/el$l/features.npy" "($l, 263)" && finite_gen "edit length $l finite" "$T/el$l"
done
for l in 9 201; do
  refuse "edit length $l refused" "out of the model's range [10, 200]" "$T/elbad/latent.npy" -- "$MOLA" edit $X --length $l --steps 2 --out "$T/elbad"
done
for s in 0 1001; do
  refuse "edit steps $s refused" "--steps" "$T/esbad/latent.npy" -- "$MOLA" edit $X --length 40 --steps $s --out "$T/esbad"
done
refuse "edit cfg 1000.5 refused" "--cfg" "$T/ecbad/latent.npy" -- "$MOLA" edit $X --length 40 --steps 2 --cfg 1000.5 --out "$T/ecbad"
# --edit-scale: accepted up to 1e6; 1e3 stays finite; at 1e6 the gradient steps
# throw the joints beyond 10 km and edit refuses its own result (exit 2, one
# line, no output file: the render check of positions, ref/draw/render.c)
run edit_scale1000 -- "$MOLA" edit $X --length 40 --steps 2 --edit-scale 1000 --out "$T/ex1000" && finite_gen "edit scale 1000 finite" "$T/ex1000"
refuse "edit scale 1e6 refused at the end" "not a plausible position" "$T/exbig/latent.npy" -- "$MOLA" edit $X --length 40 --steps 2 --edit-scale 1000000 --out "$T/exbig"
if [ -d "$T/exbig" ] && [ -n "$(ls -A "$T/exbig")" ]; then bad "edit scale 1e6 leaves no file" "$(ls "$T/exbig")"; else ok "edit scale 1e6 leaves no file"; fi
refuse "edit scale above 1e6 refused" "--edit-scale" "$T/exbad/latent.npy" -- "$MOLA" edit $X --length 40 --steps 2 --edit-scale 2e6 --out "$T/exbad"
exit 0
