#!/bin/sh
# cli_edit.sh BUILD — `mola edit` (doc/editing.md) on the small oracle model
# (vectors/ref/small/): good runs with the release's control file and with
# builder specs, the outputs (shapes, control_error.json keys, control
# crosses in the filmstrip), guidance lowering the control error against
# --edit-scale 0, --edit-scale 0 equal to generate --length N, a per-step
# --repeats schedule, and the bad-input battery: wrong shape / dtype,
# all-zero controls, lengths out of the model's range, bad --repeats /
# --step-size, --text without a text encoder -> one-line error, exit 2, no
# output.  Prints "ok NAME" / "FAIL NAME".
build=${1:-build}
MOLA=${MOLA:-$build/mola}
V=vectors/ref/small
M=$V/model.safetensors
ZZ=../shared/data/mola-demo-controls/control_example_path_zigzag.npy  # the release's control (outside the repository)
T=$(mktemp -d /tmp/mola_cli_edit.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
export MOLA_MODEL=$M LC_ALL=C

. tests/lib_cli.sh
EXPECT_FAIL_EMPTY_DIR_OK=1  # mola edit makes its output folder before it validates

expect_ok() {
  name=$1
  shift 2
  "$@" >"$T/stdout" 2>"$T/stderr"
  rc=$?
  if [ "$rc" -ne 0 ]; then bad "$name" "exit $rc: $(head -c 300 "$T/stderr")"; return 1; fi
  ok "$name"
}

has_shape() {
  if head -c 128 "$2" | grep -aqF "'shape': $3"; then ok "$1"; else bad "$1" "$(head -c 128 "$2" | tr -d '\000')"; fi
}

# mknpy OUT DESCR SHAPE NBYTES SRC: a .npy (v1 header) whose data are the first
# NBYTES of the data of SRC repeated (or zeros when SRC is /dev/zero).
mknpy() {
  out=$1 descr=$2 shape=$3 nbytes=$4 src=$5
  dict="{'descr': '$descr', 'fortran_order': False, 'shape': $shape, }"
  n=$(( ${#dict} + 11 ))
  pad=$(( (64 - n % 64) % 64 ))
  hl=$(( ${#dict} + pad + 1 ))
  {
    printf '\223NUMPY\001\000'
    printf "\\$(printf '%03o' $((hl % 256)))\\$(printf '%03o' $((hl / 256)))"
    printf '%s' "$dict"
    printf "%${pad}s" ''
    printf '\n'
    if [ "$src" = /dev/zero ]; then head -c "$nbytes" /dev/zero
    else { tail -c +129 "$src"; tail -c +129 "$src"; tail -c +129 "$src"; } | head -c "$nbytes"; fi
  } >"$out"
}

# a text embedding of the small model's width (128): the oracle's, 128 floats
mknpy "$T/text.npy" '<f4' '(128,)' 512 $V/ddim_text.npy
has_shape "text embedding fixture" "$T/text.npy" "(128,)"

if [ ! -f "$ZZ" ]; then
  # without ../shared: a zigzag from the builder stands in for the release's file
  "$MOLA" edit --text-emb "$T/text.npy" --control path:zigzag --steps 2 --out "$T/zz" >/dev/null 2>&1
  ZZ=$T/zz/control.npy
fi

# ---- good runs ---------------------------------------------------------------
O=$T/e1
if expect_ok "edit zigzag (release file)" -- "$MOLA" edit --model "$M" --text-emb "$T/text.npy" --control "$ZZ" \
     --seed 3 --out "$O"; then
  has_shape "edit latent.npy" "$O/latent.npy" "(16, 26)"
  has_shape "edit features.npy" "$O/features.npy" "(100, 263)"
  has_shape "edit joints.npy" "$O/joints.npy" "(100, 22, 3)"
  has_shape "edit control.npy" "$O/control.npy" "(100, 22, 3)"
  k=0
  for key in traj_fail_20cm traj_fail_50cm kps_fail_20cm kps_fail_50cm kps_mean_err; do
    grep -q "\"$key\": [0-9]" "$O/control_error.json" && k=$((k + 1))
  done
  if [ "$k" -eq 5 ]; then ok "control_error.json keys"; else bad "control_error.json keys" "$(cat "$O/control_error.json")"; fi
  n=$(grep -c 'stroke="#9b00c8"' "$O/filmstrip.svg")
  if [ "$n" -ge 99 ]; then ok "filmstrip control crosses ($n)"; else bad "filmstrip control crosses" "$n"; fi
  cmp -s "$O/control.npy" "$ZZ" && ok "control.npy is the input control" || bad "control.npy is the input control"
fi
# the same generation without guidance: a larger control error
O0=$T/e0
if expect_ok "edit --edit-scale 0" -- "$MOLA" edit --text-emb "$T/text.npy" --control "$ZZ" --seed 3 --edit-scale 0 \
     --out "$O0"; then
  e1=$(sed -n 's/.*"kps_mean_err": \([0-9.e+-]*\).*/\1/p' "$O/control_error.json")
  e0=$(sed -n 's/.*"kps_mean_err": \([0-9.e+-]*\).*/\1/p' "$O0/control_error.json")
  if awk -v a="$e1" -v b="$e0" 'BEGIN { exit !(a < b) }'; then ok "guidance lowers kps_mean_err ($e1 < $e0)"
  else bad "guidance lowers kps_mean_err" "$e1 vs $e0"; fi
  if expect_ok "generate --length 100 --seed 3" -- "$MOLA" generate --text-emb "$T/text.npy" --length 100 --seed 3 \
       --out "$T/g0"; then
    cmp -s "$O0/latent.npy" "$T/g0/latent.npy" && ok "edit-scale 0 latent == generate latent" \
      || bad "edit-scale 0 latent == generate latent"
    cmp -s "$O0/joints.npy" "$T/g0/joints.npy" && ok "edit-scale 0 joints == generate joints" \
      || bad "edit-scale 0 joints == generate joints"
  fi
fi
# a per-step repeat schedule, a constant step size, the builders
expect_ok "edit --repeats schedule" -- "$MOLA" edit --text-emb "$T/text.npy" --control "$ZZ" --steps 4 \
  --repeats 1,2,3,1 --step-size constant --edit-scale 0.05 --out "$T/e2"
expect_ok "edit --repeats 1,1,1,1 == --repeats 1" -- "$MOLA" edit --text-emb "$T/text.npy" --control "$ZZ" --steps 4 \
  --repeats 1,1,1,1 --out "$T/e3a"
expect_ok "edit --repeats 1" -- "$MOLA" edit --text-emb "$T/text.npy" --control "$ZZ" --steps 4 --out "$T/e3b"
cmp -s "$T/e3a/latent.npy" "$T/e3b/latent.npy" && ok "repeat schedule of ones == default" \
  || bad "repeat schedule of ones == default"
expect_ok "edit --repeats 2 differs" -- "$MOLA" edit --text-emb "$T/text.npy" --control "$ZZ" --steps 4 --repeats 2 \
  --out "$T/e3c"
cmp -s "$T/e3b/latent.npy" "$T/e3c/latent.npy" && bad "time travel changes the result" \
  || ok "time travel changes the result"
for spec in path:straight path:circle inbetween "upper:$O/joints.npy" "path:$O/joints.npy" "inbetween:$O/joints.npy"; do
  if expect_ok "edit --control $spec" -- "$MOLA" edit --text-emb "$T/text.npy" --control "$spec" --length 64 \
       --steps 3 --out "$T/b"; then
    has_shape "  $spec control.npy" "$T/b/control.npy" "(64, 22, 3)"
  fi
done

# ---- bad inputs --------------------------------------------------------------
mknpy "$T/zero.npy" '<f4' '(100, 22, 3)' 26400 /dev/zero
mknpy "$T/j21.npy" '<f4' '(100, 21, 3)' 25200 "$ZZ"
mknpy "$T/flat.npy" '<f4' '(100, 66)' 26400 "$ZZ"
mknpy "$T/f64.npy" '<f8' '(100, 22, 3)' 52800 "$ZZ"
mknpy "$T/long.npy" '<f4' '(201, 22, 3)' 53064 "$ZZ"
mknpy "$T/short.npy" '<f4' '(9, 22, 3)' 2376 "$ZZ"
mknpy "$T/trunc.npy" '<f4' '(100, 22, 3)' 20000 "$ZZ"
mknpy "$T/z_bad.npy" '<f4' '(16, 25)' 1600 "$ZZ"
E="$MOLA edit --text-emb $T/text.npy"
X=$T/x
expect_fail "all-zero control" "all zeros" "$X" -- $E --control "$T/zero.npy" --out "$X"
expect_fail "control (100, 21, 3)" "j21.npy" "$X" -- $E --control "$T/j21.npy" --out "$X"
expect_fail "control (100, 66)" "flat.npy" "$X" -- $E --control "$T/flat.npy" --out "$X"
expect_fail "control float64" "float32" "$X" -- $E --control "$T/f64.npy" --out "$X"
expect_fail "control 201 frames" "range" "$X" -- $E --control "$T/long.npy" --out "$X"
expect_fail "control 9 frames" "range" "$X" -- $E --control "$T/short.npy" --out "$X"
expect_fail "control truncated" "trunc.npy" "$X" -- $E --control "$T/trunc.npy" --out "$X"
expect_fail "control missing" "nothere.npy" "$X" -- $E --control "$T/nothere.npy" --out "$X"
expect_fail "builder --length 300" "range" "$X" -- $E --control path:zigzag --length 300 --out "$X"
expect_fail "builder unknown" "--control" "$X" -- $E --control path:spiral --out "$X"
expect_fail "--length with a file" "--length" "$X" -- $E --control "$ZZ" --length 50 --out "$X"
expect_fail "--repeats 0" "--repeats" "$X" -- $E --control "$ZZ" --repeats 0 --out "$X"
expect_fail "--repeats 1,2 (50 steps)" "--repeats" "$X" -- $E --control "$ZZ" --repeats 1,2 --out "$X"
expect_fail "--repeats x" "--repeats" "$X" -- $E --control "$ZZ" --repeats x --out "$X"
expect_fail "--step-size linear" "--step-size" "$X" -- $E --control "$ZZ" --step-size linear --out "$X"
expect_fail "--init-noise wrong shape" "z_bad.npy" "$X" -- $E --control "$ZZ" --init-noise "$T/z_bad.npy" --out "$X"
expect_fail "--text without encoder" "text encoder" "$X" -- "$MOLA" edit --text "a person walks" --control "$ZZ" \
  --out "$X"
expect_fail "no --control" "--control" "$X" -- $E --out "$X"
expect_fail "both --text and --text-emb" "exactly one" "$X" -- $E --text "walk" --control "$ZZ" --out "$X"
