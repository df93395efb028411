#!/bin/sh
# run_results.sh — the paper's evaluation protocol on the corpus:
# writes doc/results.md (and the guidance-sweep plot
# doc/img/guidance_sweep.svg) from `mola eval` runs.
#
#   tools/run_results.sh [-b MOLA] [-m MODEL] [-a ABLATION] [-q Q8] [-e EVALUATOR]
#       [-d DATA] [-r REPS] [-n MAX_SAMPLES] [-s STEPS] [-k MM_TEXTS] [-g SWEEP]
#       [-G SWEEP_REPS] [-i EVAL_ITERS] [-w WORK] [-o OUT.md] [-p SVG] [-F FIXED_REPS]
#
# Rows: the real data (inside every run), the float model MODEL (default
# models/mola-small.safetensors) with stage-1 reconstruction, the
# fixed-point model Q8 (default models/mola-small.q8, if present), the
# ablation without the SAN term ABLATION (default
# models/ablation-nosan.safetensors, if present: a full model is evaluated
# like MODEL, a stage-1 file — stage 2b of tools/train_bundled.sh — by its
# reconstruction alone, `mola eval --recon-only`), and the guidance sweep
# SWEEP (default 1,3,5,7,9,11,13; appendix E.2, Figure 6).
# DATA: a HumanML3D-format folder (default: `mola synth --count 5000 --seed 1`,
# made in WORK, of the family set SYNTH_FAMILIES, default v1: the committed
# model's; doc/data.md); its test split is evaluated.  EVALUATOR: a trained T2M-style
# evaluator (default models/evaluator.safetensors; if missing, one is
# trained here with `mola train-evaluator` on DATA's train split for
# EVAL_ITERS iterations, default 2000).
# When MODEL does not exist, the results file says so and a pipeline check
# runs instead on the small random model of vectors/ref/small given a text
# encoder by a short `mola train-text` — labelled as such (its figures say
# nothing about MoLA, only that the protocol runs end to end).
set -u
export LC_ALL=C
MOLA=build/mola
MODEL=models/mola-small.safetensors
ABL=models/ablation-nosan.safetensors
ABL_ARG=
Q8=models/mola-small.q8
EV=models/evaluator.safetensors
DATA=
REPS=20
NMAX=0
STEPS=50
MM=10
SWEEP=1,3,5,7,9,11,13
SWEEP_REPS=3
EVIT=2000
W=
OUT=doc/results.md
SVG=doc/img/guidance_sweep.svg
FREPS=
while getopts b:m:a:q:e:d:r:n:s:k:g:G:i:w:o:p:F: o; do
  case $o in
  b) MOLA=$OPTARG ;; m) MODEL=$OPTARG ;; a) ABL=$OPTARG; ABL_ARG=$OPTARG ;; q) Q8=$OPTARG ;; e) EV=$OPTARG ;;
  d) DATA=$OPTARG ;; r) REPS=$OPTARG ;; n) NMAX=$OPTARG ;; s) STEPS=$OPTARG ;; k) MM=$OPTARG ;;
  g) SWEEP=$OPTARG ;; G) SWEEP_REPS=$OPTARG ;; i) EVIT=$OPTARG ;; w) W=$OPTARG ;; o) OUT=$OPTARG ;; p) SVG=$OPTARG ;;
  F) FREPS=$OPTARG ;;
  *) sed -n '4,7p' "$0" >&2; exit 2 ;;
  esac
done
die() { echo "run_results: $*" >&2; exit 2; }
[ -x "$MOLA" ] || die "$MOLA: no such executable (run make)"
if [ -z "$W" ]; then W=$(mktemp -d /tmp/mola_results.XXXXXX); trap 'rm -rf "$W"' EXIT INT TERM; fi
mkdir -p "$W" "$(dirname "$OUT")" "$(dirname "$SVG")"

if [ -z "$DATA" ]; then
  DATA=$W/corpus
  "$MOLA" --quiet synth --families "${SYNTH_FAMILIES:-v1}" --out "$DATA" --count 5000 --seed 1 >/dev/null || die "synth failed"
  DATA_DESC="\`mola synth --count 5000 --seed 1\`"
else
  DATA_DESC="\`$DATA\`"
fi
if [ ! -f "$EV" ]; then
  echo "run_results: $EV missing: training an evaluator ($EVIT iterations)" >&2
  "$MOLA" --quiet train-evaluator --data "$DATA" --out "$W/evaluator.safetensors" --iters "$EVIT" --seed 5 \
    --eval-split test >"$W/train_ev.log" 2>&1 || die "train-evaluator failed: $(tail -c 300 "$W/train_ev.log")"
  EV_DESC="trained here: \`mola train-evaluator --data DATA --iters $EVIT --seed 5\`"
  EV=$W/evaluator.safetensors
else
  EV_DESC="\`$EV\`"
fi

PENDING=0
if [ ! -f "$MODEL" ]; then
  PENDING=1
  MISSING=$MODEL
  MODEL=$W/pipeline-check.safetensors
  [ -f "$MODEL" ] || "$MOLA" --quiet train-text --data "$DATA" --model vectors/ref/small/model.safetensors --out "$MODEL" \
    --iters 50 --seed 3 >"$W/train_text.log" 2>&1 || die "train-text failed: $(tail -c 300 "$W/train_text.log")"
fi

FREPS=${FREPS:-$REPS}
COMMON="--evaluator $EV --data $DATA --split test --steps $STEPS --max-samples $NMAX --seed 0"
run() { # name, model, extra args...
  name=$1; m=$2; shift 2
  echo "run_results: $name" >&2
  "$MOLA" --quiet eval --model "$m" $COMMON "$@" --out-json "$W/$name.json" --out-md "$W/$name.md" \
    2>"$W/$name.err" || { echo "(failed: $(cat "$W/$name.err"))" >"$W/$name.md"; return 1; }
}
# "mean" of the top-3 R-Precision of a row ("real" or "generated") of a JSON
top3() { tr -d '\n ' <"$1" | sed -n "s/.*\"$2\":{\"r_precision\":{\"mean\":\[[^,]*,[^,]*,\([^]]*\)\].*/\1/p"; }

# the integer engine's run (single-threaded) beside the float one: two cores, half the wall time
FIXED_PID=
if [ -f "$Q8" ]; then run fixed "$Q8" --reps "$FREPS" --text-model "$MODEL" & FIXED_PID=$!; fi # MModality: float only (time)
run float "$MODEL" --reps "$REPS" --mm-texts "$MM" --recon --sweep "$SWEEP" --sweep-reps "$SWEEP_REPS" --sweep-svg "$SVG"
FLOAT_OK=$?
[ -n "$FIXED_PID" ] && wait "$FIXED_PID"
ABL_FULL=0
if [ -f "$ABL" ]; then
  if "$MOLA" info "$ABL" 2>/dev/null | grep -q 'denoiser:.*not in this file'; then
    run nosan "$ABL" --recon-only --reps "$REPS"
  else
    ABL_FULL=1
    run nosan "$ABL" --reps "$REPS" --mm-texts "$MM" --recon
  fi
fi

rev=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
{
  echo "# Results: the evaluation protocol on the corpus"
  echo
  echo "Made by \`tools/run_results.sh\` (commit $rev, $(date -u +%Y-%m-%dT%H:%MZ)); every number below is"
  echo "copied from \`mola eval\` output by the script.  Protocol (ref/eval/eval.h): one generated motion per"
  echo "test clip, a caption drawn per clip, the real window cut as the text-to-motion loader cuts it,"
  echo "R-Precision over batches of 32 in a shuffled order, $REPS repetitions, mean ± 1.96σ/√$REPS."
  echo "Each motion is generated as the official evaluation generates it (no target length: the"
  echo "decoded flag ends it; \`mola eval --gen-length flag\`, eval_mola.py evaluation_stage2)."
  echo "The real row's FID is real windows against a second independent draw of windows of the same clips."
  echo
  echo "- Data: $DATA_DESC, test split (max samples: $NMAX, 0 = all)"
  echo "- Evaluator: $EV_DESC (learned word vectors: GloVe is not available here)"
  echo "- Sampler: DDIM, $STEPS steps, the model's guidance scale unless stated"
  echo
  if [ $PENDING = 1 ]; then
    echo "## PENDING: the bundled model"
    echo
    echo "\`$MISSING\` did not exist when this file was made, so the float / fixed / ablation rows of"
    echo "the bundled model are **pending**.  The tables below are a **pipeline check** only: the small"
    echo "*random-weight* model of \`vectors/ref/small\` given a text encoder by a 50-iteration"
    echo "\`mola train-text\`.  Its generated rows measure an untrained denoiser and say nothing about"
    echo "MoLA; the real-data row does measure the evaluator on this corpus."
    echo
  fi
  echo "## Float model"
  echo
  cat "$W/float.md"
  echo
  if [ $FLOAT_OK = 0 ]; then
    r3=$(top3 "$W/float.json" real); g3=$(top3 "$W/float.json" generated)
    echo "Acceptance: real top-3 R-Precision $r3 (needs > 0.8); generated / real top-3 ="
    awk -v g="$g3" -v r="$r3" 'BEGIN { printf "%.3f (needs >= 0.8).\n", (r > 0 ? g / r : 0) }'
    echo
    [ -n "${SVG:-}" ] && [ -f "$SVG" ] && echo "![guidance sweep]($(echo "$SVG" | sed 's|^doc/||'))" && echo
  fi
  echo "## Fixed-point model (.q8)"
  echo
  if [ -f "$Q8" ]; then cat "$W/fixed.md"; else echo "\`$Q8\` not present: not run."; fi
  echo
  echo "## Without the SAN term (ablation)"
  echo
  if [ -f "$ABL" ]; then
    if [ $ABL_FULL = 0 ]; then
      echo "\`$ABL\` is a stage-1 file (the VAE trained with \`--gan-weight 0\`, stage 2b of"
      echo "\`tools/train_bundled.sh\`, otherwise the same run): its reconstruction against the SAN-trained VAE of"
      echo "the float model above, on the same clips:"
      echo
      sed -n 's/^Reconstruction/- without the SAN term: reconstruction/p; s/^In motion-VAE terms/  In motion-VAE terms/p' "$W/nosan.md"
      sed -n 's/^Reconstruction/- with the SAN term (the float model): reconstruction/p; s/^In motion-VAE terms/  In motion-VAE terms/p' "$W/float.md"
      echo
      echo "The protocol on each VAE's reconstructions of the same real windows ($REPS repetitions):"
      echo
      echo "| | R-Precision top 1 | top 2 | top 3 | FID | MMDist | Diversity | MModality |"
      echo "|---|---|---|---|---|---|---|---|"
      grep -m1 '^| Real data |' "$W/nosan.md"
      grep '^| VAE reconstruction |' "$W/float.md" | sed 's/^| VAE reconstruction |/| with the SAN term |/'
      grep '^| VAE reconstruction |' "$W/nosan.md" | sed 's/^| VAE reconstruction |/| without the SAN term |/'
    else
      cat "$W/nosan.md"
    fi
  else echo "\`$ABL\` not present: not run."; fi
  echo
  echo "## Command"
  echo
  echo "    tools/run_results.sh -r $REPS -F $FREPS -n $NMAX -s $STEPS -k $MM -g $SWEEP -G $SWEEP_REPS${ABL_ARG:+ -a $ABL_ARG} -d DATA"
} >"$OUT.tmp" && mv "$OUT.tmp" "$OUT"
echo "run_results: wrote $OUT" >&2
