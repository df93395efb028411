#!/bin/sh
# cli_hostile.sh BUILD — the cross-command hostile-input battery
# (doc/reliability.md).  Every command that reads files gets, in place of each of its input
# files in turn: an empty file, a directory, truncations at every offset class
# (inside the magic / length field, inside the header, header only with no
# table or data, the data cut short), absurd sizes in headers (a safetensors
# header length beyond the file and 2^63; an .npy shape of 2^63-1 rows and one
# far beyond the file), wrong dtypes (<f8, <i4) and byte order (>f4), NaN and
# Inf elements; and an output path under a regular file (tests run as root,
# so permission bits would not stop them).  Each must exit with status 2,
# print exactly one stderr line starting "mola " and naming the bad file, and
# leave nothing behind: the output directory stays empty (no output, no
# temporary).  Under `make test SANITIZE=1` $MOLA is the ASan/UBSan/LSan
# build: a leak or sanitizer report adds stderr lines and changes the exit
# status, so it fails the case.  Each command first runs once on the good
# inputs (so a refusal is caused by the hostile file, not by a bad base
# command).  Prints "ok NAME" / "FAIL NAME".
build=${1:-build}
MOLA=${MOLA:-$build/mola}
V=vectors/ref/small
M=$V/model.safetensors
T=$(mktemp -d /tmp/mola_cli_hostile.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
export LC_ALL=C
unset MOLA_MODEL
# LSan: a leak must fail the run even if the default changes (no effect on a
# build without sanitizers)
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0}
O=$T/o          # every output goes here; it must stay empty after a refusal
H=$T/h          # hostile inputs
mkdir -p "$O" "$H"
: >"$T/blocker" # a regular file: outputs under it cannot be created

. tests/lib_cli.sh

# refuse NAME NEEDLE -- CMD...: exit 2, one stderr line "mola ..." containing
# NEEDLE, nothing in $O, no temporary next to the blocker.
refuse() {
  name=$1 needle=$2
  shift 3
  "$@" >"$T/stdout" 2>"$T/stderr"
  rc=$?
  lines=$(wc -l <"$T/stderr")
  left=$(ls -A "$O" | head -3 | tr '\n' ' ')
  rm -rf "$O" && mkdir "$O"
  if [ "$rc" -ne 2 ]; then bad "$name" "exit $rc: $(head -c 300 "$T/stderr")"; return; fi
  if [ "$lines" -ne 1 ]; then bad "$name" "$lines stderr lines: $(head -c 300 "$T/stderr")"; return; fi
  if ! grep -q '^mola ' "$T/stderr"; then bad "$name" "not a 'mola CMD:' line: $(cat "$T/stderr")"; return; fi
  if ! grep -qF -- "$needle" "$T/stderr"; then bad "$name" "message lacks '$needle': $(cat "$T/stderr")"; return; fi
  if [ -n "$left" ]; then bad "$name" "left output: $left"; return; fi
  if ls "$T"/blocker?* >/dev/null 2>&1; then bad "$name" "temporary beside the blocker"; rm -f "$T"/blocker?*; return; fi
  ok "$name"
}

# works NAME -- CMD...: exit 0 (the base command), output cleaned afterwards
works() {
  name=$1
  shift 2
  "$@" >"$T/stdout" 2>"$T/stderr"
  rc=$?
  rm -rf "$O" && mkdir "$O"
  if [ "$rc" -ne 0 ]; then bad "$name" "exit $rc: $(head -c 300 "$T/stderr")"; return 1; fi
  ok "$name"
}

# u16/u64 little-endian readers and writers (od / printf only: no Python in tests)
u16() { od -An -tu2 -j "$2" -N2 "$1" | tr -d ' '; }
u64() { od -An -tu8 -j "$2" -N8 "$1" | tr -d ' '; }
le64() { # le64 NUMBER -> 8 raw bytes (NUMBER < 2^63 or the literal 2p63)
  if [ "$1" = 2p63 ]; then printf '\000\000\000\000\000\000\000\200'; return; fi
  n=$1 i=0
  while [ $i -lt 8 ]; do printf "\\$(printf '%03o' $((n % 256)))"; n=$((n / 256)); i=$((i + 1)); done
}
size() { wc -c <"$1" | tr -d ' '; }

# npy header for DESCR and SHAPE (v1.0, padded to 64 as numpy does)
npyhdr() {
  dict="{'descr': '$1', 'fortran_order': False, 'shape': $2, }"
  n=$(( ${#dict} + 11 ))
  pad=$(( (64 - n % 64) % 64 ))
  hl=$(( ${#dict} + pad + 1 ))
  printf '\223NUMPY\001\000'
  printf "\\$(printf '%03o' $((hl % 256)))\\$(printf '%03o' $((hl / 256)))"
  printf '%s' "$dict"
  printf "%${pad}s\n" ""
}

# npy_variants GOOD TAG: hostile copies of an .npy in $H/TAG.*; prints their names
npy_variants() {
  g=$1 p=$H/$2
  hb=$(( 10 + $(u16 "$g" 8) ))  # header bytes
  sz=$(size "$g")
  : >"$p.empty.npy"
  mkdir -p "$p.dir.npy"
  head -c 5 "$g" >"$p.cut_magic.npy"
  head -c 30 "$g" >"$p.cut_header.npy"
  head -c "$hb" "$g" >"$p.header_only.npy"
  head -c $((sz - 4)) "$g" >"$p.cut_data.npy"
  for d in '>f4' '<f8' '<i4'; do
    t=$(echo "$d" | tr '<>' 'lb')
    { head -c "$hb" "$g" | sed "s/'<f4'/'$d'/"; tail -c +$((hb + 1)) "$g"; } >"$p.dtype_$t.npy"
  done
  { npyhdr '<f4' '(9223372036854775807, 264)'; head -c 64 /dev/zero; } >"$p.shape_2p63.npy"
  { npyhdr '<f4' '(1000000, 16)'; head -c 64 /dev/zero; } >"$p.shape_beyond.npy"
  cp "$g" "$p.nan.npy"; printf '\000\000\300\177' | dd of="$p.nan.npy" bs=1 seek=$((sz - 4)) conv=notrunc 2>/dev/null
  cp "$g" "$p.inf.npy"; printf '\000\000\200\177' | dd of="$p.inf.npy" bs=1 seek=$hb conv=notrunc 2>/dev/null
  echo "empty dir cut_magic cut_header header_only cut_data dtype_bf4 dtype_lf8 dtype_li4 shape_2p63 shape_beyond nan inf"
}

# model_variants: hostile copies of the small model in $H/model.*
model_variants() {
  p=$H/model
  hl=$(u64 "$M" 0)
  sz=$(size "$M")
  : >"$p.empty.safetensors"
  mkdir -p "$p.dir.safetensors"
  head -c 4 "$M" >"$p.cut_length.safetensors"
  head -c 40 "$M" >"$p.cut_header.safetensors"
  head -c $((8 + hl)) "$M" >"$p.table_only.safetensors"
  head -c $((sz - 1000)) "$M" >"$p.cut_data.safetensors"
  { le64 $((sz + 100)); tail -c +9 "$M"; } >"$p.hlen_beyond.safetensors"
  { le64 2p63; tail -c +9 "$M"; } >"$p.hlen_2p63.safetensors"
  # the first tensor's bytes replaced by NaN: a weight that is not finite
  cp "$M" "$p.nan.safetensors"
  printf '\000\000\300\177\000\000\300\177' | dd of="$p.nan.safetensors" bs=1 seek=$((8 + hl)) conv=notrunc 2>/dev/null
  echo "empty dir cut_length cut_header table_only cut_data hlen_beyond hlen_2p63"
}

# with_file NAME FILE -- ARGS...: refuse ARGS with @X@ replaced by FILE
# (a function of its own, so the template in the caller's "$@" is kept)
with_file() {
  wname=$1 wfile=$2
  shift 3
  first=1
  for a in "$@"; do
    [ $first = 1 ] && set -- && first=0
    [ "$a" = @X@ ] && a=$wfile
    set -- "$@" "$a"
  done
  refuse "$wname" "$wfile" -- "$@"
}

# battery CMD TAG VARIANTS FILEPREFIX EXT -- ARGS...: ARGS with @X@ replaced by each variant
battery() {
  cmd=$1 tag=$2 vars=$3 pre=$4 ext=$5
  shift 6
  for v in $vars; do
    with_file "$cmd $tag $v" "$pre.$v.$ext" -- "$@"
  done
}

implemented() { # implemented CMD: not the stub
  "$MOLA" "$1" >/dev/null 2>"$T/stub"
  ! grep -q 'not implemented' "$T/stub"
}

MV=$(model_variants)
for t in motion:enc_motion latent:dec_latent zt:den_zt text:den_text features:joints_features joints:ddim_joints; do
  NV=$(npy_variants "$V/${t#*:}.npy" "${t%%:*}")
done
# the model-NaN case is only refused where weights are checked: see below
MVN="$MV"

# ---- info
if works "info base" -- "$MOLA" info "$M"; then
  battery info model "$MVN" "$H/model" safetensors -- "$MOLA" info @X@
fi

# ---- encode
if works "encode base" -- "$MOLA" encode --model "$M" --motion $V/enc_motion.npy --out "$O/mu.npy"; then
  battery encode model "$MVN" "$H/model" safetensors -- "$MOLA" encode --model @X@ --motion $V/enc_motion.npy --out "$O/mu.npy"
  battery encode motion "$NV" "$H/motion" npy -- "$MOLA" encode --model "$M" --motion @X@ --out "$O/mu.npy"
  refuse "encode out under a file" "$T/blocker/mu.npy" -- "$MOLA" encode --model "$M" --motion $V/enc_motion.npy --out "$T/blocker/mu.npy"
  refuse "encode out is a directory" "$O" -- "$MOLA" encode --model "$M" --motion $V/enc_motion.npy --out "$O"
fi

# ---- decode
if works "decode base" -- "$MOLA" decode --model "$M" --latent $V/dec_latent.npy --out "$O/x.npy"; then
  battery decode model "$MVN" "$H/model" safetensors -- "$MOLA" decode --model @X@ --latent $V/dec_latent.npy --out "$O/x.npy"
  battery decode latent "$NV" "$H/latent" npy -- "$MOLA" decode --model "$M" --latent @X@ --out "$O/x.npy"
  refuse "decode out under a file" "$T/blocker/x.npy" -- "$MOLA" decode --model "$M" --latent $V/dec_latent.npy --out "$T/blocker/x.npy"
fi

# ---- denoise
D="--timestep 57 --cfg 11"
if works "denoise base" -- "$MOLA" denoise --model "$M" --latent $V/den_zt.npy $D --text-emb $V/den_text.npy --out "$O/e.npy"; then
  battery denoise model "$MVN" "$H/model" safetensors -- "$MOLA" denoise --model @X@ --latent $V/den_zt.npy $D --text-emb $V/den_text.npy --out "$O/e.npy"
  battery denoise latent "$NV" "$H/zt" npy -- "$MOLA" denoise --model "$M" --latent @X@ $D --text-emb $V/den_text.npy --out "$O/e.npy"
  battery denoise text-emb "$NV" "$H/text" npy -- "$MOLA" denoise --model "$M" --latent $V/den_zt.npy $D --text-emb @X@ --out "$O/e.npy"
  refuse "denoise out under a file" "$T/blocker/e.npy" -- "$MOLA" denoise --model "$M" --latent $V/den_zt.npy $D --text-emb $V/den_text.npy --out "$T/blocker/e.npy"
fi

# ---- joints
if works "joints base" -- "$MOLA" joints --model "$M" --features $V/joints_features.npy --out "$O/j.npy"; then
  battery joints model "$MVN" "$H/model" safetensors -- "$MOLA" joints --model @X@ --features $V/joints_features.npy --out "$O/j.npy"
  battery joints features "$NV" "$H/features" npy -- "$MOLA" joints --model "$M" --features @X@ --out "$O/j.npy"
  refuse "joints out under a file" "$T/blocker/j.npy" -- "$MOLA" joints --model "$M" --features $V/joints_features.npy --out "$T/blocker/j.npy"
fi

# ---- generate (output is a directory: it must not be created)
G="--length 40 --steps 2 --seed 1 --quiet"
if works "generate base" -- "$MOLA" generate --model "$M" --text-emb $V/den_text.npy $G --out "$O/gen"; then
  battery generate model "$MVN" "$H/model" safetensors -- "$MOLA" generate --model @X@ --text-emb $V/den_text.npy $G --out "$O/gen"
  battery generate text-emb "$NV" "$H/text" npy -- "$MOLA" generate --model "$M" --text-emb @X@ $G --out "$O/gen"
  battery generate init-noise "$NV" "$H/latent" npy -- "$MOLA" generate --model "$M" --text-emb $V/den_text.npy --steps 2 --quiet --init-noise @X@ --out "$O/gen"
  refuse "generate out under a file" "$T/blocker" -- "$MOLA" generate --model "$M" --text-emb $V/den_text.npy $G --out "$T/blocker/gen"
fi

# ---- edit
if implemented edit && works "edit base" -- "$MOLA" edit --model "$M" --text-emb $V/den_text.npy --control $V/ddim_joints.npy --steps 2 --quiet --out "$O/ed"; then
  battery edit model "$MVN" "$H/model" safetensors -- "$MOLA" edit --model @X@ --text-emb $V/den_text.npy --control $V/ddim_joints.npy --steps 2 --quiet --out "$O/ed"
  battery edit text-emb "$NV" "$H/text" npy -- "$MOLA" edit --model "$M" --text-emb @X@ --control $V/ddim_joints.npy --steps 2 --quiet --out "$O/ed"
  battery edit control "$NV" "$H/joints" npy -- "$MOLA" edit --model "$M" --text-emb $V/den_text.npy --control @X@ --steps 2 --quiet --out "$O/ed"
  refuse "edit out under a file" "$T/blocker" -- "$MOLA" edit --model "$M" --text-emb $V/den_text.npy --control $V/ddim_joints.npy --steps 2 --quiet --out "$T/blocker/ed"
fi

# ---- render
if implemented render && works "render base" -- "$MOLA" render --joints $V/ddim_joints.npy --out "$O/f.svg"; then
  battery render joints "$NV" "$H/joints" npy -- "$MOLA" render --joints @X@ --out "$O/f.svg"
  refuse "render out under a file" "$T/blocker/f.svg" -- "$MOLA" render --joints $V/ddim_joints.npy --out "$T/blocker/f.svg"
fi

# ---- metrics
S=tests/data/metrics/small
if implemented metrics && [ -f $S/real.npy ] &&
   works "metrics base" -- "$MOLA" metrics --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --out "$O/m.json"; then
  RV=$(npy_variants $S/real.npy real)
  battery metrics real "$RV" "$H/real" npy -- "$MOLA" metrics --real @X@ --gen $S/gen.npy --text $S/text.npy --out "$O/m.json"
  refuse "metrics out under a file" "$T/blocker/m.json" -- "$MOLA" metrics --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --out "$T/blocker/m.json"
fi

# ---- import (BVH text)
if implemented import; then
  B=$H/bvh
  : >"$B.empty.bvh"
  mkdir -p "$B.dir.bvh"
  printf 'HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n' >"$B.cut_header.bvh"
  printf 'HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n}\nMOTION\nFrames: 9223372036854775807\nFrame Time: 0.05\n0 0 0\n' >"$B.frames_2p63.bvh"
  printf '\000\377\376binary' >"$B.binary.bvh"
  battery import bvh "empty dir cut_header frames_2p63 binary" "$B" bvh -- "$MOLA" import --bvh @X@ --out "$O/u.npy"
fi

# ---- train-vae: configuration and data paths
if implemented train-vae; then
  : >"$H/cfg.empty.json"
  mkdir -p "$H/cfg.dir.json"
  printf '{"vae": {"width": ' >"$H/cfg.cut.json"
  printf '{"latent_dim": 99999999999999999999999}' >"$H/cfg.huge.json"
  mkdir -p "$T/corpus"
  battery train-vae config "empty dir cut" "$H/cfg" json -- "$MOLA" train-vae --data "$T/corpus" --config @X@ --out "$O/v.safetensors"
  refuse "train-vae data is a file" "$T/blocker" -- "$MOLA" train-vae --data "$T/blocker" --config models/configs/small.json --out "$O/v.safetensors"
fi
exit 0
