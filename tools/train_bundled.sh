#!/bin/sh
# train_bundled.sh [WORKDIR] — train the bundled default model from nothing.
#
#   sh tools/train_bundled.sh build/bundled      (then: make demo)
#
# Stages (each skipped when its output exists, each resumable after a kill:
# re-running the script continues from the checkpoints):
#   1. mola synth            the procedural corpus (5 000 clips, seed 1, the family set v1)
#   2. mola train-vae        stage 1: VAE + SAN discriminator (models/configs/bundled.json)
#   2b. mola train-vae --gan-weight 0   the ablation without the SAN term (doc/results.md)
#   3. mola train-text       the built-in text encoder (contrastive, against a motion encoder)
#   4. mola train-diffusion  stage 2: the latent diffusion transformer on the text embeddings
#   4b. mola train-diffusion --init   a second cosine cycle from stage 4's weights (a warm
#                            restart: the one run of 10 000 iterations had R-Precision top-3
#                            0.645, 4 000 more at a fresh lr already 0.719; doc/training.md)
#   5. mola train-evaluator  the T2M-style evaluator used by mola eval (trained separately,
#                            so it never grades its own conditioning)
#   6. copy to models/mola-small.safetensors (the second cycle's model when stage 4b ran)
#      and quantise to models/mola-small.q8 (tools/make_bundled_q8.sh)
# The loss curves land in WORKDIR/*.tsv; doc/training.md records a run.
# Environment: BUILD (default build), ITERS1/ITERS2/ITERS2FT/ITERS_TEXT/ITERS_EVAL override
# the iteration counts (the defaults are the committed model's), STAGES="1 2 ..."
# runs a subset.
#
# The long stage 1 on the v2 corpus (doc/training.md "The long stage-1 run"), not part of the
# default list; a run spans sessions, so its checkpoint is committed under models/training/:
#   STAGES="1L 2L" sh tools/train_bundled.sh build/long      (then STAGES=keep ... to save it)
#   1L   mola synth --count 10000 --seed 1 (family set v2) into WORKDIR/corpus-v2
#   2L   mola train-vae to LONG_ITERS iterations (default 100 000; batch 32, lr 2e-4, the rate
#        drop x0.1 at LONG_MILESTONE, default 80 000: a milestone not reached yet may be moved
#        on a later resume), validated every 1 000 iterations on the 500 val clips
#        (WORKDIR/NAME.val.tsv: val_feat, MPJPE, root-relative MPJPE), under nice -n ${NICE:-19}
#        on one thread.  When WORKDIR has no checkpoint it starts from the committed one,
#        models/training/stage1/ (checkpoint, validation log, the loss log's every 10th row).
#   2Lb  the same without the SAN term (--gan-weight 0; models/training/stage1-nosan/)
#   keep copy the long runs' checkpoints and logs into models/training/ (to be committed)
set -e
cd "$(dirname "$0")/.."
W=${1:-build/bundled}
B=${BUILD:-build}
M=$B/mola
ITERS1=${ITERS1:-4000}
ITERS2=${ITERS2:-10000}
ITERS2FT=${ITERS2FT:-22000}
ITERS_TEXT=${ITERS_TEXT:-3000}
ITERS_EVAL=${ITERS_EVAL:-600}
STAGES=${STAGES:-"1 2 2b 3 4 4b 5 6"}
mkdir -p "$W"
[ -x "$M" ] || make BUILD="$B"

has() { case " $STAGES " in *" $1 "*) return 0 ;; esac; return 1; }
resume_flag() { [ -f "$1.ckpt" ] && echo --resume || true; }
stamp() { echo "[$(date -u +%H:%M:%S)] $*" >&2; }

if has 1 && [ ! -f "$W/corpus/all.txt" ]; then
  stamp "synth: 5000 clips"
  rm -rf "$W/corpus"
  "$M" synth --out "$W/corpus" --count 5000 --seed 1 --families v1
fi

# ---- the long stage 1 (resumable across sessions from models/training/) ----
LONG_ITERS=${LONG_ITERS:-100000}
LONG_MILESTONE=${LONG_MILESTONE:-80000}
# long_vae NAME EXTRA_FLAGS: WORKDIR/NAME.safetensors from the committed models/training/NAME/
long_vae() {
  name=$1; shift
  saved=models/training/$name
  # the corpus must be the one the checkpoint was trained on (the v2 motions are frozen: doc/data.md)
  root=$(pwd)
  if [ -f "$saved/corpus.sha256" ] && ! (cd "$W/corpus-v2" && sha256sum -c --quiet "$root/$saved/corpus.sha256"); then
    echo "train_bundled: $W/corpus-v2 is not the corpus of $saved (Mean.npy / Std.npy / train.txt differ)" >&2; exit 2
  fi
  if [ ! -f "$W/$name.safetensors.ckpt" ] && [ -f "$saved/$name.safetensors.ckpt" ]; then
    stamp "$name: continuing from the committed checkpoint $saved"
    cp "$saved/$name.safetensors.ckpt" "$W/"
    cp "$saved/$name.val.tsv" "$W/$name.val.tsv"
    cp "$saved/$name.every10.tsv" "$W/$name.tsv"
  fi
  stamp "train-vae ($name): to $LONG_ITERS iterations"
  nice -n "${NICE:-19}" "$M" --quiet train-vae --data "$W/corpus-v2" --config models/configs/bundled.json \
    --out "$W/$name.safetensors" --iters "$LONG_ITERS" --batch 32 --lr 2e-4 --warmup 10 --milestone "$LONG_MILESTONE" \
    --seed 1 --checkpoint-every 500 --threads 1 --log "$W/$name.tsv" --val-every 1000 --val-log "$W/$name.val.tsv" \
    "$@" $(resume_flag "$W/$name.safetensors")
}
if has 1L && [ ! -f "$W/corpus-v2/all.txt" ]; then
  stamp "synth: 10000 clips, family set v2"
  rm -rf "$W/corpus-v2"
  # mola synth keeps the corpus's feature convention (double precision, the yaw sign
  # fixed; doc/data.md "mola features"), not `mola features`' default, so these are
  # the bytes that corpus.sha256 pins
  "$M" synth --out "$W/corpus-v2" --count 10000 --seed 1 --families v2
fi
if has 2L; then long_vae stage1; fi
if has 2Lb; then long_vae stage1-nosan --gan-weight 0; fi
if has keep; then
  for name in stage1 stage1-nosan; do
    [ -f "$W/$name.safetensors.ckpt" ] || continue
    mkdir -p "models/training/$name"
    cp "$W/$name.safetensors.ckpt" "models/training/$name/"
    cp "$W/$name.val.tsv" "models/training/$name/"
    (cd "$W/corpus-v2" && sha256sum Mean.npy Std.npy train.txt val.txt) >"models/training/$name/corpus.sha256"
    # the loss log thinned to every 10th iteration (a full one grows by 110 bytes an iteration)
    awk -F'\t' 'NR == 1 || ($1 + 1) % 10 == 0' "$W/$name.tsv" >"models/training/$name/$name.every10.tsv"
    it=$(head -c 65536 "$W/$name.safetensors.ckpt" | grep -a -o '"iteration":"[0-9]*"' | tr -dc 0-9)
    stamp "keep: models/training/$name: the checkpoint of iteration $it; last validation: $(tail -1 "$W/$name.val.tsv")"
  done
fi

if has 2 && [ ! -f "$W/stage1.safetensors" ]; then
  stamp "train-vae: $ITERS1 iterations"
  "$M" train-vae --data "$W/corpus" --config models/configs/bundled.json --out "$W/stage1.safetensors" \
    --iters "$ITERS1" --batch 32 --lr 2e-4 --warmup 10 --milestone $((ITERS1 * 4 / 5)) --seed 1 \
    --checkpoint-every 200 --threads 1 --log "$W/stage1.tsv" --quiet $(resume_flag "$W/stage1.safetensors")
fi

if has 2b && [ ! -f "$W/stage1-nosan.safetensors" ]; then
  stamp "train-vae --gan-weight 0 (ablation): $ITERS1 iterations"
  "$M" train-vae --data "$W/corpus" --config models/configs/bundled.json --out "$W/stage1-nosan.safetensors" \
    --iters "$ITERS1" --batch 32 --lr 2e-4 --warmup 10 --milestone $((ITERS1 * 4 / 5)) --seed 1 \
    --gan-weight 0 --checkpoint-every 200 --threads 1 --log "$W/stage1-nosan.tsv" --quiet \
    $(resume_flag "$W/stage1-nosan.safetensors")
fi

if has 3 && [ ! -f "$W/stage1-text.safetensors" ]; then
  stamp "train-text: $ITERS_TEXT iterations"
  "$M" train-text --data "$W/corpus" --model "$W/stage1.safetensors" --out "$W/stage1-text.safetensors" \
    --iters "$ITERS_TEXT" --seed 2 --checkpoint-every 200 --threads 1 --log "$W/text.tsv" --quiet \
    $(resume_flag "$W/stage1-text.safetensors")
fi

if has 4 && [ ! -f "$W/model.safetensors" ]; then
  stamp "train-diffusion: $ITERS2 iterations"
  "$M" train-diffusion --data "$W/corpus" --vae "$W/stage1-text.safetensors" --out "$W/model.safetensors" \
    --config models/configs/bundled.json --iters "$ITERS2" --batch 64 --lr 4e-4 --seed 3 \
    --checkpoint-every 200 --threads 1 --log "$W/stage2.tsv" --quiet $(resume_flag "$W/model.safetensors")
fi

if has 4b && [ "$ITERS2FT" -gt 0 ] && [ ! -f "$W/model-ft.safetensors" ]; then
  stamp "train-diffusion --init (second cycle): $ITERS2FT iterations"
  "$M" train-diffusion --data "$W/corpus" --vae "$W/stage1-text.safetensors" --init "$W/model.safetensors" \
    --out "$W/model-ft.safetensors" --config models/configs/bundled.json --iters "$ITERS2FT" --batch 64 --lr 3e-4 \
    --warmup 200 --seed 5 --checkpoint-every 500 --threads 1 --log "$W/stage2ft.tsv" --quiet \
    $(resume_flag "$W/model-ft.safetensors")
fi

if has 5 && [ ! -f "$W/evaluator.safetensors" ]; then
  stamp "train-evaluator: $ITERS_EVAL iterations"
  "$M" train-evaluator --data "$W/corpus" --out "$W/evaluator.safetensors" --small --iters "$ITERS_EVAL" \
    --seed 4 --checkpoint-every 200 --log "$W/evaluator.tsv" --quiet $(resume_flag "$W/evaluator.safetensors")
fi

if has 6 && [ -f "$W/model.safetensors" ]; then
  stamp "install into models/"
  final=$W/model.safetensors
  [ -f "$W/model-ft.safetensors" ] && final=$W/model-ft.safetensors
  cp "$final" models/mola-small.safetensors.tmp && mv models/mola-small.safetensors.tmp models/mola-small.safetensors
  [ -f "$W/evaluator.safetensors" ] && cp "$W/evaluator.safetensors" models/evaluator.safetensors
  # the committed .q8 is exactly this script's output (tests/cli_bundled_q8.sh checks it)
  sh tools/make_bundled_q8.sh models/mola-small.q8 "" "$M" || \
    echo "train_bundled: quantisation failed (the float model is installed)" >&2
  "$M" info models/mola-small.safetensors
fi
stamp "done"
