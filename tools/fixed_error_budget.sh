#!/bin/sh
# tools/fixed_error_budget.sh BUILD [MODEL] [CORPUS] — where the joint error of the
# integer generation comes from (the table of doc/fixed-point-measured.md "Error
# budget of the generation").
#
# The same 50 captions, seeds, lengths and .q8 as `tools/fixed_accuracy.sh --dit`
# (MODEL default models/mola-small.safetensors, quantised on `mola synth --count
# 200` with the mola quantize defaults plus $FEB_QFLAGS; captions: the first
# caption of the first 50 clips of CORPUS/test.txt, default /tmp/mola/b3/corpus,
# else a `mola synth --count 400 --seed 11` corpus; text embeddings from the float
# model's encoder; `mola generate --seed i --length 196`, 50 guided DDIM steps,
# the model's guidance).  Every row is one way of running the generation, each
# compared with the float reference F (float denoiser, float decoder): mean joint
# error over frames, joints and the 50 captions in cm (median / worst caption)
# and the final latent's SQNR where the denoiser differs.
#   Fw8  float engine, denoiser weights fake-quantised to the .q8's int8 values
#        (tools/fake_quant.py dit: round(w/s)*s per output channel, project_in /
#        project_out folded with the 1x1 convs as the quantiser folds them)
#   Fw16 the same with 16-bit weights: how much any small perturbation of the
#        denoiser costs once 50 guided steps have amplified it
#   Dw8  float denoiser, float decoder with fake-quantised int8 weights
#   Dq   float denoiser, the integer decoder of the .q8 (on F's latents); Dq0 of the Q0 image
#   Qf   the integer denoiser (.q8), the float decoder on its latents
#   Q    the integer engine throughout (what fixed_accuracy.sh --dit measures)
#   Q0f-Fw8  Q0f against Fw8 (both float-decoded): the integer kernels and
#        activation formats alone, the int8 weights being the same on both sides
#   Q0, Q0f the same with `mola quantize --no-bias-correction --no-gptq`: the integer
#        engine with weights rounded to nearest and the float biases (the quantiser
#        before bias correction and GPTQ, doc/fixed-point.md "Bias correction and GPTQ")
# $FEB_EXTRA_Q8="name:path.q8 ..." adds rows for other .q8 images of the same model
# (e.g. quantised with other flags).  Prints the markdown table.
# SYNTH_FAMILIES: the family set of the `mola synth` corpora made here (default v1, the
# committed model's corpus; doc/data.md).
set -eu
BUILD=${1:-build}
M=${2:-models/mola-small.safetensors}
CORPUS=${3:-/tmp/mola/b3/corpus}
MOLA=$BUILD/mola
PY=/usr/bin/python3
[ -x "$MOLA" ] || { echo "build $MOLA first (make BUILD=$BUILD)" >&2; exit 2; }
TMP=$(mktemp -d /tmp/mola_feb.XXXXXX)
trap 'rm -rf "$TMP"' EXIT
"$MOLA" --quiet synth --families "${SYNTH_FAMILIES:-v1}" --out "$TMP/calib" --count 200 >/dev/null
if [ ! -f "$CORPUS/test.txt" ]; then
    CORPUS=$TMP/corpus
    "$MOLA" --quiet synth --families "${SYNTH_FAMILIES:-v1}" --out "$CORPUS" --count 400 --seed 11 >/dev/null
fi
# shellcheck disable=SC2086
"$MOLA" --quiet quantize --model "$M" --calib "$TMP/calib" --out "$TMP/m.q8" ${FEB_QFLAGS:-} 2>/dev/null
# shellcheck disable=SC2086
"$MOLA" --quiet quantize --model "$M" --calib "$TMP/calib" --out "$TMP/m0.q8" --no-bias-correction --no-gptq ${FEB_QFLAGS:-} 2>/dev/null
"$PY" tools/fake_quant.py "$M" "$TMP/fw8.safetensors" dit 8
"$PY" tools/fake_quant.py "$M" "$TMP/fw16.safetensors" dit 16
"$PY" tools/fake_quant.py "$M" "$TMP/dw8.safetensors" dec 8
Q8S="Q0:$TMP/m0.q8 Q:$TMP/m.q8 ${FEB_EXTRA_Q8:-}"
head -50 "$CORPUS/test.txt" >"$TMP/names"
# gen MODEL SEED OUT TEXT_EMB: one generation (L = 196 frames)
gen() { "$MOLA" --quiet generate --model "$1" --text-emb "$4" --seed "$2" --length 196 --out "$3"; }
# fjoints MODEL LATENT OUT: the float or integer decoder on a latent, then the float joints (196 frames kept)
dj() {
    "$MOLA" --quiet decode --model "$1" --latent "$2" --out "$3.feat.npy"
    "$MOLA" --quiet joints --model "$M" --features "$3.feat.npy" --out "$3"
}
i=0
while read -r n; do
    cap=$(head -1 "$CORPUS/texts/$n.txt" | cut -d'#' -f1)
    "$MOLA" --quiet generate --model "$M" --text "$cap" --seed $i --length 196 --out "$TMP/F$i" 2>/dev/null
    e=$TMP/F$i/text_emb.npy
    gen "$TMP/fw8.safetensors" $i "$TMP/Fw8_$i" "$e"
    gen "$TMP/fw16.safetensors" $i "$TMP/Fw16_$i" "$e"
    dj "$TMP/dw8.safetensors" "$TMP/F$i/latent.npy" "$TMP/Dw8_$i.npy"
    dj "$TMP/m.q8" "$TMP/F$i/latent.npy" "$TMP/Dq_$i.npy"
    dj "$TMP/m0.q8" "$TMP/F$i/latent.npy" "$TMP/Dq0_$i.npy"
    for qq in $Q8S; do
        name=${qq%%:*} q8=${qq#*:}
        gen "$q8" $i "$TMP/${name}_$i" "$e"
        dj "$M" "$TMP/${name}_$i/latent.npy" "$TMP/${name}f_$i.npy"
    done
    i=$((i + 1))
done <"$TMP/names"
names=""
for qq in $Q8S; do names="$names ${qq%%:*}"; done
"$PY" - "$TMP" "$i" "$M" $names <<'PYEOF'
import sys, numpy as np
tmp, n, model, qnames = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:]
ld = lambda p: np.load(f"{tmp}/{p}")
J = lambda p: ld(p)[:196]
def cm(a, b):
    e = [100 * np.linalg.norm(J(a(i)) - J(b(i)), axis=-1).mean() for i in range(n)]
    return f"{np.mean(e):.2f} cm ({np.median(e):.2f} / {np.max(e):.2f})"
def sq(a, b):
    s = e = 0.0
    for i in range(n):
        x, y = ld(a(i)).astype(np.float64), ld(b(i)).astype(np.float64)
        s += (x ** 2).sum(); e += ((x - y) ** 2).sum()
    return f"{10 * np.log10(s / e):.1f} dB"
F = lambda i: f"F{i}/joints.npy"
FL = lambda i: f"F{i}/latent.npy"
print(f"Model {model}, {n} captions; joint error: mean (median / worst caption)")
print()
print("| run (against float F) | denoiser | decoder | joint error | final latent SQNR |")
print("|---|---|---|---|---|")
print(f"| Fw16 | float, 16-bit weights | float | {cm(F, lambda i: f'Fw16_{i}/joints.npy')} | {sq(FL, lambda i: f'Fw16_{i}/latent.npy')} |")
print(f"| Fw8 | float, int8 weights | float | {cm(F, lambda i: f'Fw8_{i}/joints.npy')} | {sq(FL, lambda i: f'Fw8_{i}/latent.npy')} |")
print(f"| Dw8 | float | float, int8 weights | {cm(F, lambda i: f'Dw8_{i}.npy')} | — |")
print(f"| Dq0 | float | integer (Q0) | {cm(F, lambda i: f'Dq0_{i}.npy')} | — |")
print(f"| Dq | float | integer (Q) | {cm(F, lambda i: f'Dq_{i}.npy')} | — |")
for q in qnames:
    print(f"| {q}f | integer ({q}) | float | {cm(F, lambda i: f'{q}f_{i}.npy')} | {sq(FL, lambda i: f'{q}_{i}/latent.npy')} |")
    print(f"| {q} | integer ({q}) | integer | {cm(F, lambda i: f'{q}_{i}/joints.npy')} | — |")
    if q == "Q0":  # the plain-rounded image holds exactly Fw8's weights
        print(f"| {q}f − Fw8 (kernels and activations alone) | integer ({q}) vs float int8 weights | float | {cm(lambda i: f'Fw8_{i}/joints.npy', lambda i: f'{q}f_{i}.npy')} | {sq(lambda i: f'Fw8_{i}/latent.npy', lambda i: f'{q}_{i}/latent.npy')} |")
PYEOF
