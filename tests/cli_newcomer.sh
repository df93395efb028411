#!/bin/sh
# cli_newcomer.sh BUILD — the path a new user walks (README "Command line"):
#   - help: every command `mola --help` lists answers --help and -h with exit 0 and a usage
#     line naming the command, printed from the option table that parses (every flag the
#     command accepts appears, with its range and default); `mola --version`;
#   - what the model knows: `mola info --vocab`; an unknown word is warned about under --quiet;
#   - messages: blank captions refused (exit 2, no folder), the real word count of a long
#     caption, --length checked against the model's range, train-evaluator on a corpus too
#     small for its R-Precision refused before training (no file), a failed generate on a
#     full disk leaves no folder;
#   - formats chain: generate's features.npy is read by encode; import --normalise -> encode
#     -> decode -> joints -> render -> describe.
# Prints "ok NAME" / "FAIL NAME" lines.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
T=$(mktemp -d "${TMPDIR:-/tmp}/mola-newcomer.XXXXXX")
cleanup() { umount "$T/mnt" 2>/dev/null; rm -rf "$T"; }
trap cleanup EXIT INT TERM
. tests/lib_cli.sh
npy_shape() { head -c 128 "$1" | grep -ao "'shape': ([0-9, ]*)" | sed "s/'shape': //"; }

# ---- help ----
cmds=$("$MOLA" --help | awk '/^commands:/ {on = 1; next} on && /^  [a-z]/ {print $1} /^$/ && on {on = 0}')
n=0; nbad=0
for c in $cmds; do
  for h in --help -h; do
    "$MOLA" $c $h >"$T/h" 2>"$T/he"; rc=$?
    n=$((n + 1))
    if [ $rc -ne 0 ] || ! head -n 1 "$T/h" | grep -q "^usage: mola $c" || [ -s "$T/he" ] ||
       ! grep -q "^example:" "$T/h" || ! grep -q "^  mola $c" "$T/h"; then
      nbad=$((nbad + 1)); bad "help $c $h" "exit $rc: $(head -c 200 "$T/h") $(head -c 200 "$T/he")"
    fi
  done
done
[ $nbad -eq 0 ] && [ $n -ge 40 ] && ok "help-every-command ($n runs: --help and -h of $((n / 2)) commands)"
# the help is the parser's table: every option it lists is accepted (not "unknown option"), and
# an option the help does not list is refused
nbad=0; nopt=0
for c in $cmds; do
  "$MOLA" $c --help | sed -n 's/^  \(--[a-z0-9-]*\) .*/\1/p' | grep -v -e '^--help' -e '^--quiet' >"$T/opts"
  while read -r o; do
    nopt=$((nopt + 1))
    "$MOLA" $c "$o" 2>"$T/oe" >/dev/null
    if grep -q "unknown option $o" "$T/oe"; then nbad=$((nbad + 1)); bad "help-lists-real-option $c $o"; fi
  done <"$T/opts"
done
[ $nbad -eq 0 ] && [ $nopt -gt 150 ] && ok "help-lists-the-parsed-options ($nopt options of every command, each accepted)"
"$MOLA" generate --help >"$T/h"
if grep -q -- "--length N .*integer in \[0, 16384\], default -1" "$T/h" && grep -q -- "--steps N .*default 50" "$T/h" &&
   grep -q -- "--out V .*required" "$T/h"; then ok help-defaults-and-ranges; else bad help-defaults-and-ranges "$(cat "$T/h")"; fi
"$MOLA" --version >"$T/v"; rc=$?
[ $rc -eq 0 ] && grep -q "^mola [0-9]" "$T/v" && grep -q "model format: mola-v2.*\.q8 version [0-9]" "$T/v" &&
  grep -q "vector format: mola-vectors 1" "$T/v" && ok version || bad version "$(cat "$T/v")"

# ---- what the model knows ----
"$MOLA" info --vocab >"$T/voc"; rc=$?
if [ $rc -eq 0 ] && grep -q "^vocabulary: [0-9]* words" "$T/voc" && grep -q " walk " "$T/voc" &&
   grep -q "^   0 walk  *covered" "$T/voc" && grep -q "^  24 dance_step  *partly.*unknown words: dance" "$T/voc"; then
  ok "info-vocab ($(grep -c 'covered' "$T/voc") families covered)"
else bad info-vocab "$(head -c 300 "$T/voc")"; fi
"$MOLA" --quiet generate --text "a person sits and dances" --steps 2 --out "$T/q" >/dev/null 2>"$T/qe"
grep -q "warning: 2 words not in the text encoder's vocabulary (read as unk): sit, dance" "$T/qe" &&
  ok quiet-keeps-warnings || bad quiet-keeps-warnings "$(cat "$T/qe")"

# ---- messages ----
for cap in "" "   "; do
  expect_fail "blank-caption '$cap'" "the caption is blank" "$T/blank" -- "$MOLA" generate --text "$cap" --out "$T/blank"
done
expect_fail "blank-caption edit" "the caption is blank" "$T/blank" -- "$MOLA" edit --text " " --control path:circle --out "$T/blank"
long=$(awk 'BEGIN {for (i = 0; i < 1200; i++) printf "walk "}')
"$MOLA" generate --text "$long" --steps 2 --out "$T/long" >/dev/null 2>"$T/le"
grep -q "the caption has 1200 words; the text encoder reads the first 20" "$T/le" && ok long-caption-real-count ||
  bad long-caption-real-count "$(cat "$T/le")"
for l in 0 9 201; do
  expect_fail "length $l" "--length: $l out of the model's range [10, 200]" "$T/len" -- \
    "$MOLA" generate --text "a person walks" --length $l --out "$T/len"
done
"$MOLA" synth --out "$T/c24" --count 24 --families v1 --quiet >/dev/null 2>&1
expect_fail "train-evaluator small corpus" "the R-Precision after training needs at least 32" "$T/ev.safetensors" -- \
  "$MOLA" train-evaluator --data "$T/c24" --small --iters 5 --out "$T/ev.safetensors"
ls "$T"/ev.safetensors* >/dev/null 2>&1 && bad "train-evaluator leaves nothing" "$(ls "$T"/ev*)" ||
  ok "train-evaluator leaves nothing"
# a full disk: a 64 KiB tmpfs when this user may mount one, else a file-size limit (SIGXFSZ ignored)
mkdir -p "$T/mnt"
if mount -t tmpfs -o size=64k tmpfs "$T/mnt" 2>/dev/null; then
  how=tmpfs
  expect_fail "full-disk generate ($how)" "write failed" "$T/mnt/out" -- \
    "$MOLA" generate --text "a person walks forward" --steps 2 --out "$T/mnt/out/deep"
  umount "$T/mnt"
else
  how=ulimit
  expect_fail "full-disk generate ($how)" "write failed" "$T/fs/out" -- \
    sh -c "trap '' XFSZ; ulimit -f 20; exec \"\$0\" generate --text 'a person walks forward' --steps 2 --out \"\$1\"" \
    "$MOLA" "$T/fs/out/deep"
fi

# ---- formats chain ----
"$MOLA" generate --text "a person walks forward" --steps 2 --out "$T/g" --quiet >/dev/null 2>"$T/ge"
fs=$(npy_shape "$T/g/features.npy")
if "$MOLA" encode --motion "$T/g/features.npy" --out "$T/gz.npy" 2>"$T/ee" &&
   "$MOLA" encode --model models/mola-small.q8 --motion "$T/g/features.npy" --out "$T/gzq.npy" 2>>"$T/ee"; then
  ok "generate-then-encode (features $fs -> latent $(npy_shape "$T/gz.npy"), float and .q8)"
else bad generate-then-encode "$(cat "$T/ge" "$T/ee")"; fi
# the flag column encode adds is 1: the same latent as the (T, 264) file with a column of ones
/usr/bin/python3 - "$T/g/features.npy" "$T/f264.npy" <<'EOF'
import sys, numpy as np
f = np.load(sys.argv[1]); np.save(sys.argv[2], np.concatenate([f, np.ones((len(f), 1), np.float32)], 1))
EOF
"$MOLA" encode --motion "$T/f264.npy" --out "$T/gz264.npy" && cmp -s "$T/gz.npy" "$T/gz264.npy" &&
  ok "encode-263-is-264-with-flag-1" || bad "encode-263-is-264-with-flag-1"
expect_fail "encode refuses 262 columns" "(T, 264) or (T, 263)" "$T/bad.npy" -- \
  "$MOLA" encode --motion "$T/gz.npy" --out "$T/bad.npy"
# import --normalise (a CMU clip when the data is here, else a hand-written BVH walk) -> encode -> decode -> joints -> render -> describe
CMU=${CMU:-../shared/data/cmu-mocap}
if [ -f "$CMU/02/02.asf" ]; then
  src="CMU 02_01"; set -- --asf "$CMU/02/02.asf" --amc "$CMU/02/02_01.amc"
else
  src="BVH"
  sed -n "/^cat >\"\$tmp\/t.bvh\" <<'BVH'$/,/^BVH$/p" tests/cli_data.sh | sed '1d;$d' | sed 's/^Frames: 12$/Frames: 60/' >"$T/w.bvh"
  for t in $(seq 0 59); do
    printf '0 94 %d 0 0 0' $((t * 6)) >>"$T/w.bvh"
    for k in $(seq 21); do printf ' 0 0 0' >>"$T/w.bvh"; done
    echo >>"$T/w.bvh"
  done
  set -- --bvh "$T/w.bvh"
fi
if "$MOLA" import "$@" --normalise --out "$T/x.npy" --quiet 2>"$T/ie" &&
   "$MOLA" encode --motion "$T/x.npy" --out "$T/xz.npy" 2>>"$T/ie" &&
   "$MOLA" decode --latent "$T/xz.npy" --out "$T/xd.npy" 2>>"$T/ie" &&
   "$MOLA" joints --features "$T/xd.npy" --out "$T/xj.npy" 2>>"$T/ie" &&
   "$MOLA" render --joints "$T/xj.npy" --out "$T/x.svg" 2>>"$T/ie" &&
   "$MOLA" describe --joints "$T/xj.npy" >"$T/xdesc" 2>>"$T/ie" && grep -q "^frames " "$T/xdesc"; then
  ok "chain import --normalise ($src) -> encode -> decode -> joints -> render -> describe"
else bad "chain ($src)" "$(cat "$T/ie")"; fi
# --normalise is the model's statistics: (raw - mean) / std of the raw import
"$MOLA" import "$@" --out "$T/raw.npy" --quiet 2>/dev/null
/usr/bin/python3 - "$T/raw.npy" "$T/x.npy" models/mola-small.safetensors <<'EOF' && ok import-normalise-is-model-stats || bad import-normalise-is-model-stats
import sys, json, struct, numpy as np
raw, x = np.load(sys.argv[1]), np.load(sys.argv[2])
f = open(sys.argv[3], "rb"); n = struct.unpack("<Q", f.read(8))[0]; meta = json.loads(f.read(n))["__metadata__"]
mean, std = np.array(json.loads(meta["mean"]), np.float32), np.array(json.loads(meta["std"]), np.float32)
err = np.abs(x - (raw - mean) / std).max()
assert err < 1e-4, err
EOF

# ---- mola features --evaluator: anyone's motions -> what metrics reads ----
# against the PyTorch oracle of vectors/ref/evaluator (a small evaluator, dim_pose 12): its
# motions padded to 263 columns, raw (--raw) with a zero mean and unit std (--data), so the
# evaluator reads the oracle's inputs unchanged; the rows whose length is a multiple of the
# evaluator's unit (4) are the oracle's case exactly (other lengths are rounded down, as
# the official evaluation loader does)
EV=vectors/ref/evaluator
mkdir -p "$T/unit"
/usr/bin/python3 - $EV "$T" <<'EOF'
import sys, numpy as np
d, t = sys.argv[1], sys.argv[2]
m = np.load(d + "/motion.npy"); x = np.zeros(m.shape[:2] + (263,), np.float32); x[..., :m.shape[2]] = m
np.save(t + "/evm.npy", x); np.save(t + "/unit/Mean.npy", np.zeros(263, np.float32)); np.save(t + "/unit/Std.npy", np.ones(263, np.float32))
EOF
if "$MOLA" features --evaluator $EV/evaluator.safetensors --motion "$T/evm.npy" --raw --data "$T/unit" \
     --lengths $EV/motion_lens.npy --out "$T/evf.npy" 2>"$T/fe" &&
   /usr/bin/python3 - $EV "$T/evf.npy" <<'EOF'
import sys, numpy as np
want, got, lens = np.load(sys.argv[1] + "/motion_emb.npy"), np.load(sys.argv[2]), np.load(sys.argv[1] + "/motion_lens.npy")
assert got.shape == want.shape, got.shape
rows = [i for i in range(len(lens)) if lens[i] % 4 == 0]
err = np.abs(got[rows] - want[rows]).max() / np.abs(want).max()
assert len(rows) >= 3 and err < 1e-5, (rows, err)
print("ok features-evaluator-oracle (rows %s of vectors/ref/evaluator within %.1e of PyTorch)" % (rows, err))
EOF
then :; else bad features-evaluator-oracle "$(cat "$T/fe")"; fi
# generate's features (model-normalised) and the same motion raw (--raw, denormalised here) give the same features
E=models/evaluator.safetensors
/usr/bin/python3 - "$T/g/features.npy" models/mola-small.safetensors "$T/graw.npy" <<'EOF'
import sys, json, struct, numpy as np
x = np.load(sys.argv[1])
f = open(sys.argv[2], "rb"); n = struct.unpack("<Q", f.read(8))[0]; meta = json.loads(f.read(n))["__metadata__"]
mean, std = np.array(json.loads(meta["mean"]), np.float32), np.array(json.loads(meta["std"]), np.float32)
np.save(sys.argv[3], (x * std + mean).astype(np.float32))
EOF
if "$MOLA" features --evaluator $E --motion "$T/g/features.npy" --out "$T/gf.npy" 2>"$T/fe" &&
   "$MOLA" features --evaluator $E --motion "$T/graw.npy" --raw --out "$T/gfr.npy" 2>>"$T/fe" &&
   /usr/bin/python3 -c "
import sys, numpy as np
a, b = np.load('$T/gf.npy'), np.load('$T/gfr.npy')
assert a.shape == (1, 128) and np.abs(a - b).max() < 1e-4 * np.abs(a).max(), np.abs(a - b).max()"; then
  ok "features-normalised-equals-raw (generate's features.npy)"
else bad features-normalised-equals-raw "$(cat "$T/fe")"; fi
expect_fail "features refuses a bad --lengths" "length 999 of motion 0" "$T/bad.npy" -- sh -c \
  "/usr/bin/python3 -c \"import numpy as np; np.save('$T/l99.npy', np.array([999], np.int32))\" &&
   exec \"$MOLA\" features --evaluator $E --motion '$T/g/features.npy' --lengths '$T/l99.npy' --out '$T/bad.npy'"
