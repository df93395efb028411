#!/bin/sh
# cli_fixed_edit.sh BUILD — `mola edit --model M.q8` runs the integer engine
# (doc/fixed-point.md "Editing in integers"): the small oracle model (vectors/ref/small/)
# quantised on a synthetic corpus, the release's zigzag control; the output
# files of the float command (shapes, control_error.json with engine "int8"
# and its arena), --raw-out with the integer tensors (int32 latent equal to
# the float latent * 65536, int16 motion, int32 joints), guidance lowering the
# control error against --edit-scale 0, the same seed giving the same bytes,
# --repeats 2 changing the result; and the bad inputs: control of the wrong
# shape, all-zero control, a length beyond the model's range, --text with a
# .q8, an edit scale beyond Q16, --raw-out with a float model -> one-line
# error, exit 2, no output.
# Prints "ok NAME" / "FAIL NAME".
build=${1:-build}
MOLA=${MOLA:-$build/mola}
PY=/usr/bin/python3
V=vectors/ref/small
M=$V/model.safetensors
ZZ=../shared/data/mola-demo-controls/control_example_path_zigzag.npy  # the release's control (outside the repository)
T=$(mktemp -d /tmp/mola_cli_fixed_edit.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
export LC_ALL=C

. tests/lib_cli.sh
EXPECT_FAIL_EMPTY_DIR_OK=1  # mola edit makes its output folder before it validates

# mknpy OUT DESCR SHAPE NBYTES SRC (as tests/cli_edit.sh)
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

"$MOLA" --quiet synth --out "$T/calib" --count 24 >/dev/null 2>&1 || bad synth
"$MOLA" --quiet quantize --model $M --calib "$T/calib" --out "$T/m.q8" 2>"$T/err" || bad quantize "$(cat "$T/err")"
mknpy "$T/text.npy" '<f4' '(128,)' 512 $V/ddim_text.npy
if [ ! -f "$ZZ" ]; then
  "$MOLA" edit --model $M --text-emb "$T/text.npy" --control path:zigzag --steps 2 --out "$T/zz" >/dev/null 2>&1
  ZZ=$T/zz/control.npy
fi
E="$MOLA --quiet edit --model $T/m.q8 --text-emb $T/text.npy"

# ---- good runs ---------------------------------------------------------------
if $E --control "$ZZ" --steps 10 --edit-scale 2 --seed 3 --out "$T/e1" --raw-out "$T/e1/raw" 2>"$T/err"; then
  ok edit_q8
else
  bad edit_q8 "$(cat "$T/err")"
fi
$E --control "$ZZ" --steps 10 --edit-scale 0 --seed 3 --out "$T/e0" 2>"$T/err" || bad edit_q8_scale0 "$(cat "$T/err")"
$E --control "$ZZ" --steps 10 --edit-scale 2 --seed 3 --out "$T/e2" 2>"$T/err" || bad edit_q8_again "$(cat "$T/err")"
$E --control "$ZZ" --steps 10 --edit-scale 2 --seed 3 --repeats 2 --out "$T/e3" 2>"$T/err" || bad edit_q8_r2 "$(cat "$T/err")"
for f in latent.npy features.npy joints.npy control.npy control_error.json filmstrip.svg; do
  [ -s "$T/e1/$f" ] || bad "edit_q8 writes $f"
done
cmp -s "$T/e1/latent.npy" "$T/e2/latent.npy" && ok "edit_q8 same seed, same bytes" || bad "edit_q8 same seed, same bytes"
cmp -s "$T/e1/latent.npy" "$T/e3/latent.npy" && bad "edit_q8 time travel changes the result" \
  || ok "edit_q8 time travel changes the result"
grep -q '"engine": "int8"' "$T/e1/control_error.json" && grep -q '"arena_bytes": [1-9]' "$T/e1/control_error.json" \
  && ok "edit_q8 json engine and arena" || bad "edit_q8 json engine and arena" "$(cat "$T/e1/control_error.json")"
"$PY" - "$T" <<'PYEOF'
import sys, json, numpy as np
t = sys.argv[1]
lat, raw = np.load(f"{t}/e1/latent.npy"), np.load(f"{t}/e1/raw/latent_q16.npy")
m, j, jr = np.load(f"{t}/e1/raw/motion_s16.npy"), np.load(f"{t}/e1/joints.npy"), np.load(f"{t}/e1/raw/joints_q16.npy")
f = np.load(f"{t}/e1/features.npy")
ok = raw.dtype == np.int32 and np.array_equal(raw / 65536.0, lat.astype(np.float64)) and lat.shape == (16, 26)
print("ok edit_q8 raw latent" if ok else "FAIL edit_q8 raw latent")
ok = m.dtype == np.int16 and m.shape == (104, 264) and jr.dtype == np.int32 and np.array_equal(jr / 65536.0, j.astype(np.float64))
print("ok edit_q8 raw motion and joints" if ok else "FAIL edit_q8 raw motion and joints")
print("ok edit_q8 shapes" if f.shape == (100, 263) and j.shape == (100, 22, 3) else f"FAIL edit_q8 shapes {f.shape} {j.shape}")
e1, e0 = json.load(open(f"{t}/e1/control_error.json")), json.load(open(f"{t}/e0/control_error.json"))
g, n = e1["kps_mean_err"], e0["kps_mean_err"]
print(f"ok edit_q8 guidance lowers the error ({g:.3f} < {n:.3f} m)" if g < n else f"FAIL edit_q8 guidance {g} vs {n}")
PYEOF

# ---- bad inputs --------------------------------------------------------------
mknpy "$T/zero.npy" '<f4' '(100, 22, 3)' 26400 /dev/zero
mknpy "$T/j21.npy" '<f4' '(100, 21, 3)' 25200 "$ZZ"
mknpy "$T/long.npy" '<f4' '(201, 22, 3)' 53064 "$ZZ"
X=$T/x
expect_fail "q8 all-zero control" "all zeros" "$X" -- $E --control "$T/zero.npy" --out "$X"
expect_fail "q8 control (100, 21, 3)" "j21.npy" "$X" -- $E --control "$T/j21.npy" --out "$X"
expect_fail "q8 control 201 frames" "range" "$X" -- $E --control "$T/long.npy" --out "$X"
expect_fail "q8 builder --length 300" "range" "$X" -- $E --control path:zigzag --length 300 --out "$X"
expect_fail "q8 --text" "text encoder" "$X" -- "$MOLA" edit --model "$T/m.q8" --text "a person walks" --control "$ZZ" --out "$X"
expect_fail "q8 --repeats 0" "--repeats" "$X" -- $E --control "$ZZ" --repeats 0 --out "$X"
expect_fail "q8 --edit-scale 1e5 (beyond Q16)" "Q16" "$X" -- $E --control "$ZZ" --edit-scale 100000 --out "$X"
expect_fail "--raw-out with a float model" "raw-out" "$X" -- "$MOLA" edit --model $M --text-emb "$T/text.npy" \
  --control "$ZZ" --raw-out "$T/r" --out "$X"
head -c 1000 "$T/m.q8" >"$T/trunc.q8"
expect_fail "q8 truncated model" "trunc.q8" "$X" -- "$MOLA" edit --model "$T/trunc.q8" --text-emb "$T/text.npy" \
  --control "$ZZ" --out "$X"
exit 0
