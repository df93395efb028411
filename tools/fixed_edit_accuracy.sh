#!/bin/sh
# fixed_edit_accuracy.sh — editing in integers against the float reference
# (the table of doc/fixed-point-measured.md "Editing in integers: measured").
#
#   tools/fixed_edit_accuracy.sh [-m MODEL] [-b BUILD] [-s STEPS] [-n "SEEDS"] [-w WORK]
#
# MODEL (default models/mola-small.safetensors) is quantised here on a
# synthetic calibration corpus (mola synth --count 64 --seed 3), so the script
# re-runs unchanged on a retrained model.  Then:
#   1. gradient agreement: BUILD/tests/test_fixed_edit_sample in report mode
#      (MOLA_EDIT_MODEL): the integer dL/dz0 against ref/infer/edit.c's for
#      z0 ~ N(0, I) (shared generator, seeds 1..4), with the 37-frame control
#      of vectors/ref/edit and the release's zigzag; cosine, relative L2,
#      the loss and the time of one call of each;
#   2. control error: `mola edit` on the release's zigzag control
#      (../shared/data/mola-demo-controls/, 100 frames) with the float model
#      and with the .q8, the same seed, the same text embedding (the float
#      model's text encoder on "a person walks in a zigzag", written by
#      mola generate, or the zero embedding without one), the same initial
#      noise (the shared generator), for no guidance and the release's
#      edit scale 0.6 (r = 1, 2) and 2; kps_mean_err (metres) of each engine,
#      their ratio (the target: int8 within 1.5x of float) and the CLI's
#      seconds per motion;
#   3. the editing arena (bytes) of the bundled sizes (L = 50, N = 196);
#   4. bit-exactness: fixed/ and arch/ rebuilt with gcc and clang at -O0, -O2
#      and -O1 + UBSan, tests/test_fixed_edit.c and test_fixed_edit_sample.c
#      linked against each: the synthetic-model vector
#      (vectors/fixed/edit/synth_grad.npy) and the checksums of the loss and
#      gradient and of three 10-step sampler runs (equal in every row).
# Prints markdown on stdout.
# SYNTH_FAMILIES: the family set of the `mola synth` corpora made here (default v1, the
# committed model's corpus; doc/data.md).
set -u
export LC_ALL=C
BUILD=build
MODEL=${MOLA_MODEL:-models/mola-small.safetensors}
STEPS=50
SEEDS="1 2 3 4"
W=
while getopts m:b:s:n:w: o; do
  case $o in
  m) MODEL=$OPTARG ;; b) BUILD=$OPTARG ;; s) STEPS=$OPTARG ;; n) SEEDS=$OPTARG ;; w) W=$OPTARG ;;
  *) echo "usage: $0 [-m MODEL] [-b BUILD] [-s STEPS] [-n SEEDS] [-w WORK]" >&2; exit 2 ;;
  esac
done
MOLA=$BUILD/mola
REPORT=$BUILD/tests/test_fixed_edit_sample
for f in "$MOLA" "$REPORT"; do
  [ -x "$f" ] || { echo "fixed_edit_accuracy: $f: no such executable (make test BUILD=$BUILD)" >&2; exit 2; }
done
[ -f "$MODEL" ] || { echo "fixed_edit_accuracy: $MODEL: no such model" >&2; exit 2; }
ZZ=../shared/data/mola-demo-controls/control_example_path_zigzag.npy  # the release's control (outside the repository)
[ -f "$ZZ" ] || { echo "fixed_edit_accuracy: $ZZ: the release's zigzag control is missing" >&2; exit 2; }
if [ -z "$W" ]; then W=$(mktemp -d /tmp/mola_fixed_edit.XXXXXX); trap 'rm -rf "$W"' EXIT INT TERM; fi
mkdir -p "$W"

"$MOLA" --quiet synth --families "${SYNTH_FAMILIES:-v1}" --out "$W/calib" --count 64 --seed 3 >/dev/null 2>&1 || { echo "fixed_edit_accuracy: synth failed" >&2; exit 2; }
"$MOLA" --quiet quantize --model "$MODEL" --calib "$W/calib" --out "$W/m.q8" 2>"$W/err" || {
  echo "fixed_edit_accuracy: quantize: $(cat "$W/err")" >&2; exit 2; }
Q8=$W/m.q8

# the text embedding both engines use
info=$("$MOLA" info "$MODEL") || exit 2
dim=$(printf '%s\n' "$info" | sed -n 's/.*denoiser: dim \([0-9]*\).*/\1/p')
if printf '%s\n' "$info" | grep -q 'text encoder: built in' &&
   "$MOLA" --quiet generate --model "$MODEL" --text "a person walks in a zigzag" --steps 1 --out "$W/g" >/dev/null 2>&1; then
  EMB=$W/g/text_emb.npy; textnote="the float model's text encoder on \"a person walks in a zigzag\""
else
  dict="{'descr': '<f4', 'fortran_order': False, 'shape': ($dim,), }"
  n=$(( ${#dict} + 11 )); pad=$(( (64 - n % 64) % 64 )); hl=$(( ${#dict} + pad + 1 ))
  { printf '\223NUMPY\001\000'; printf "\\$(printf '%03o' $((hl % 256)))\\$(printf '%03o' $((hl / 256)))"
    printf '%s' "$dict"; printf "%${pad}s" ''; printf '\n'; head -c $((dim * 4)) /dev/zero; } >"$W/text0.npy"
  EMB=$W/text0.npy; textnote="the zero text embedding (the model has no text encoder)"
fi

# 1. gradient agreement
MOLA_EDIT_MODEL=$MODEL MOLA_EDIT_Q8=$Q8 MOLA_EDIT_CONTROL=$ZZ "$REPORT" >"$W/grad" 2>"$W/err" || {
  echo "fixed_edit_accuracy: gradient report: $(cat "$W/err")" >&2; exit 2; }

# 2. control error, float vs int8
CONFIGS="none:0:quadratic:1 q0.6:0.6:quadratic:1 q0.6:0.6:quadratic:2 q2:2:quadratic:1"
: >"$W/rows"
val() { tr -d ' ",{}' <"$1" | awk -F: -v k="$2" '$1 == k { print $2 }'; }
for seed in $SEEDS; do
  for c in $CONFIGS; do
    IFS=: read -r name sc mode r <<EOF
$c
EOF
    for eng in float int8; do
      [ $eng = float ] && m=$MODEL || m=$Q8
      "$MOLA" edit --quiet --model "$m" --text-emb "$EMB" --control "$ZZ" --steps "$STEPS" --seed "$seed" \
        --edit-scale "$sc" --step-size "$mode" --repeats "$r" --out "$W/o" >/dev/null 2>"$W/err" || {
        echo "fixed_edit_accuracy: edit ($eng $name r$r seed $seed): $(cat "$W/err")" >&2; exit 2; }
      echo "$name:r$r $eng $(val "$W/o/control_error.json" kps_mean_err) $(val "$W/o/control_error.json" seconds) $(val "$W/o/control_error.json" arena_bytes)" >>"$W/rows"
    done
  done
done

echo "model: $MODEL ($(printf '%s\n' "$info" | sed -n 's/^  vae: //p' | head -1)); .q8 quantised on mola synth --count 64 --seed 3"
echo "text: $textnote; steps $STEPS; cfg: the model's; seeds: $SEEDS"
echo
echo "Gradient dL/dz0, integer vs ref/infer/edit.c, z0 ~ N(0, I) (seeds 1-4 of the shared generator):"
echo
echo "| control | N | cosine (min / mean) | rel. L2 error (mean / max) | loss int8 / float (m, mean) | ms per call int8 / float |"
echo "|---|---|---|---|---|---|"
awk '$1 == "grad" { k = $2; n[k]++; N[k] = $6; c = $8; r = $10; sc[k] += c; if (!(k in mn) || c < mn[k]) mn[k] = c
       sr[k] += r; if (r > mx[k]) mx[k] = r; li[k] += $12; lf[k] += $14; ti[k] += $16; tf[k] += $18; if (!(k in o)) ord[++m] = k; o[k] = 1 }
     END { for (q = 1; q <= m; q++) { k = ord[q]; name = k == "grad_control" ? "vectors/ref/edit grad_control" : "release zigzag"
             printf "| %s | %d | %.4f / %.4f | %.4f / %.4f | %.3f / %.3f | %.1f / %.1f |\n", name, N[k], mn[k], sc[k] / n[k],
                    sr[k] / n[k], mx[k], li[k] / n[k], lf[k] / n[k], ti[k] / n[k], tf[k] / n[k] } }' "$W/grad"
echo
echo "The release's zigzag control (100 frames), float vs int8, mean over the seeds:"
echo
echo "| guidance | r | kps_mean_err float (m) | kps_mean_err int8 (m) | int8 / float | s per motion float / int8 |"
echo "|---|---|---|---|---|---|"
awk '{ k = $1; if (!(k in seen)) { ord[++m] = k; seen[k] = 1 } n[k, $2]++; e[k, $2] += $3; s[k, $2] += $4 }
     END { for (q = 1; q <= m; q++) { k = ord[q]; split(k, a, ":"); g = a[1] == "none" ? "none (scale 0)" : "quadratic " substr(a[1], 2)
             ef = e[k, "float"] / n[k, "float"]; ei = e[k, "int8"] / n[k, "int8"]
             printf "| %s | %s | %.3f | %.3f | %.2f | %.2f / %.2f |\n", g, substr(a[2], 2), ef, ei, ei / ef,
                    s[k, "float"] / n[k, "float"], s[k, "int8"] / n[k, "int8"] } }' "$W/rows"
echo
arena=$(awk '$2 == "int8" { print $5; exit }' "$W/rows")
echo "Editing arena of the int8 run above (N = 100, L = 26): $arena bytes."
sed -n 's/^arena grad L \([0-9]*\) N \([0-9]*\): \([0-9]*\) bytes; edit (with the guided denoiser): \([0-9]*\) bytes; denoiser alone \([0-9]*\)/Longest motion (L = \1, N = \2): fxq_edit_arena_size \4 bytes (the loss\/gradient part \3, the guided denoiser \5, sharing one region; budget 524288)./p' "$W/grad"

echo
echo "Bit-exactness: the integer loss and gradient (tests/test_fixed_edit.c synth_bitexact against vectors/fixed/edit/synth_grad.npy)"
echo "and the integer sampler (tests/test_fixed_edit_sample.c, 10 guided steps q / c / r2 on a .q8 quantised in process), FNV-1a checksums:"
echo
echo "| compiler | flags | loss + gradient | sampler q / c / r2 | unit tests (edit, sample) |"
echo "|---|---|---|---|---|"
for cc in gcc clang; do
  command -v $cc >/dev/null 2>&1 || { echo "| $cc | - | not installed | - |"; continue; }
  for opt in "-O0" "-O2" "-O1 -fsanitize=undefined -fno-sanitize-recover=undefined"; do
    d=$W/bx/$cc$(printf '%s' "$opt" | tr -dc 'A-Za-z0-9'); mkdir -p "$d"; okb=1
    for f in fixed/*.c arch/*.c; do
      $cc -std=c99 $opt -Wall -Wextra -pedantic -mgeneral-regs-only -Iarch -c "$f" \
        -o "$d/$(basename "$f" .c).o" 2>>"$d/log" || okb=0
    done
    for t in test_fixed_edit test_fixed_edit_sample; do
      [ $okb -eq 1 ] && $cc -std=c11 $opt -D_DEFAULT_SOURCE -Iarch -Iref -Ifixed -Itests tests/$t.c "$d"/*.o \
        "$BUILD/libmola_quant.a" "$BUILD/libmola_ref.a" -lopenblas -lcmocka -lm -lpthread -o "$d/$t" 2>>"$d/log" || okb=0
    done
    if [ $okb -eq 1 ]; then
      out=$("$d/test_fixed_edit" 2>&1); rc=$?
      out2=$("$d/test_fixed_edit_sample" 2>&1); rc2=$?
      sum=$(printf '%s\n' "$out" | sed -n 's/.*synthetic model.*checksum \([0-9a-f]*\).*/\1/p')
      sum2=$(printf '%s\n' "$out2" | sed -n 's/.*sampler [a-z0-9]* checksum \([0-9a-f]*\).*/\1/p' | tr '\n' ' ' | sed 's/ $//; s/ / \/ /g')
      res=$(printf '%s\n%s\n' "$out" "$out2" | grep -E '^\[  (PASSED|FAILED)' | tr -s ' ' | tr '\n' ' ')
      [ $rc -eq 0 ] && [ $rc2 -eq 0 ] || res="FAILED (exit $rc, $rc2) $res"
    else
      sum="build failed"; sum2="-"; res="-"
    fi
    flags=$opt; [ "$opt" != "${opt#-O1 -fsan}" ] && flags="-O1 UBSan"
    echo "| $cc $($cc -dumpversion) | $flags | $sum | $sum2 | $res|"
  done
done
