#!/bin/sh
# text_q8.sh [MOLA [MODEL [N_EMB [N_GEN [N_EDIT [STEPS]]]]]] — the integer text encoder of the .q8
# against the float model's (doc/fixed-point.md "The integer text encoder"), as a markdown table:
#  1. MODEL quantised as tools/make_bundled_q8.sh does (with its text part);
#  2. captions: the first caption of each clip of `mola synth --count N_EMB --seed 2` (not the
#     calibration corpus, seed 1), N_EMB (200) of them; build/bench_text_q8 embeds each with the
#     float encoder and with the integer one: SQNR over all, the worst caption's, max |diff|;
#  3. end to end, the first N_GEN (50): `mola generate` on the .q8 (STEPS guided DDIM steps, seed 7,
#     196 frames) from the integer embeddings and from the float ones (the same noise row by row):
#     the mean over captions and frames of the per-joint distance, in cm;
#  4. editing, the first N_EDIT (16) clips of that corpus: `mola edit` on the .q8 with the
#     clip's pelvis path as control (STEPS steps, seed 100 + i), --text (the integer encoder)
#     against --text-emb of the float embedding, and the float model with --text: the
#     control error kps_mean_err (control_error.json), mean over clips, and the ratio.
# Deterministic (one OpenBLAS thread).  Needs /usr/bin/python3 with numpy.
set -eu
mola=${1:-build/mola}
model=${2:-models/mola-small.safetensors}
ne=${3:-200} ng=${4:-50} nx=${5:-16} steps=${6:-10}
bench=$(dirname "$mola")/bench_text_q8
[ -x "$bench" ] || { echo "no $bench: make $bench" >&2; exit 2; }
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 LC_ALL=C
T=$(mktemp -d /tmp/mola_text_q8.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
sh tools/make_bundled_q8.sh "$T/m.q8" "" "$mola" "$model"
"$mola" --quiet synth --out "$T/c" --count "$ne" --seed 2 --families "${SYNTH_FAMILIES:-v1}" >/dev/null
for id in $(cat "$T/c/all.txt"); do head -n 1 "$T/c/texts/$id.txt" | cut -d'#' -f1; done | head -n "$ne" >"$T/captions.txt"
"$bench" "$model" "$T/m.q8" "$T/captions.txt" "$T" >"$T/emb.txt"
v() { sed -n "s/^$1 //p" "$T/emb.txt"; }
/usr/bin/python3 - "$T" "$ng" <<'PY'
import sys, numpy as np
t, n = sys.argv[1], int(sys.argv[2])
for k in ("float", "int"):
    np.save(f"{t}/{k}{n}.npy", np.load(f"{t}/{k}_emb.npy")[:n])
PY
for k in float int; do
  "$mola" --quiet generate --model "$T/m.q8" --text-emb "$T/$k$ng.npy" --seed 7 --length 196 --steps "$steps" \
    --out "$T/g_$k" >/dev/null
done
cm=$(/usr/bin/python3 - "$T" <<'PY'
import sys, numpy as np
t = sys.argv[1]
a, b = np.load(f"{t}/g_float/joints.npy"), np.load(f"{t}/g_int/joints.npy")
print("%.3f %.3f" % (100 * np.linalg.norm(a - b, axis=-1).mean(), 100 * np.linalg.norm(a - b, axis=-1).max()))
PY
)
# editing: control = the clip's pelvis path
i=0 ; : >"$T/edit.txt"
kps() { tr -d ' ",{}' <"$1/control_error.json" | awk -F: '$1 == "kps_mean_err" { print $2 }'; }
for id in $(cat "$T/c/all.txt"); do
  [ "$i" -ge "$nx" ] && break
  jf=$T/c/new_joints/$id.npy
  N=$(head -c 128 "$jf" | tr -d '\000' | sed -n "s/.*'shape': (\([0-9]*\),.*/\1/p")
  [ "$N" -gt 196 ] && N=196
  [ "$N" -lt 40 ] && continue
  cap=$(sed -n "$((i + 1))p" "$T/captions.txt")
  /usr/bin/python3 -c "import sys, numpy as np; np.save(sys.argv[2], np.load(sys.argv[1])[$i])" "$T/float_emb.npy" "$T/fe.npy"
  s=$((100 + i))
  "$mola" --quiet edit --model "$T/m.q8" --text "$cap" --control "path:$jf" --length "$N" --steps "$steps" --seed $s --out "$T/ei" >/dev/null
  "$mola" --quiet edit --model "$T/m.q8" --text-emb "$T/fe.npy" --control "path:$jf" --length "$N" --steps "$steps" --seed $s --out "$T/ef" >/dev/null
  "$mola" --quiet edit --model "$model" --text "$cap" --control "path:$jf" --length "$N" --steps "$steps" --seed $s --out "$T/eF" >/dev/null
  echo "$(kps "$T/ei") $(kps "$T/ef") $(kps "$T/eF")" >>"$T/edit.txt"
  i=$((i + 1))
done
ed=$(awk '{ a += $1; b += $2; c += $3; n++ } END { printf "%d %.4f %.4f %.4f %.3f %.3f", n, a / n, b / n, c / n, a / b, a / c }' "$T/edit.txt")
set -- $cm $ed
echo "Model: $model; .q8 text part: $("$mola" info "$T/m.q8" | sed -n 's/^text encoder: //p')"
echo
echo "| measure | value | acceptance |"
echo "|---|---:|---|"
echo "| captions embedded (synth seed 2) | $(v captions) | 200 |"
echo "| SQNR integer vs float embedding, all captions | $(v sqnr_db) dB | >= 35 dB |"
echo "| SQNR, worst caption | $(v worst_caption_sqnr_db) dB | |"
echo "| max abs difference of an embedding value | $(v max_abs_diff) | |"
echo "| generation from the integer vs the float embedding ($ng captions, .q8, $steps steps, seed 7): joints mean | $1 cm | <= 3 cm |"
echo "| — largest joint distance | $2 cm | |"
echo "| editing ($3 clips, pelvis path, $steps steps): control error kps_mean_err, .q8 + integer text | $4 m | |"
echo "| — .q8 + float text embedding | $5 m | |"
echo "| — float model, float text | $6 m | |"
echo "| — ratio integer text / float text on the .q8 | $7 | <= 1.2 |"
echo "| — ratio .q8 + integer text / float model | $8 | <= 1.2 |"
