#!/bin/sh
# cli_train_text.sh BUILD — `mola train-text` and `mola train-evaluator` from
# the command line: a short run on a small
# procedural corpus, the model file gains a text encoder that `mola generate
# --text` uses (unknown words: a warning naming them), the evaluator file
# loads, --resume after a stop equals an uninterrupted run, bad arguments.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
T=$(mktemp -d /tmp/mola_cli_ttext.XXXXXX)
trap 'rm -rf "$T"' EXIT
. tests/lib_cli.sh
BASE=vectors/ref/small/model.safetensors

if ! "$MOLA" --quiet synth --out "$T/corpus" --count 60 --seed 4 >/dev/null 2>&1; then
  failt train_text_corpus "cannot make the corpus"; exit 1
fi
COMMON="--data $T/corpus --model $BASE --iters 12 --batch 8 --seed 3 --threads 1"

# ---- errors: status 2, no output file
"$MOLA" train-text --data "$T/corpus" --model $BASE --out $BASE >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q -- "--out must differ" "$T/e"; then
  pass train_text_out_is_model; else failt train_text_out_is_model "rc $rc: $(cat "$T/e")"; fi
"$MOLA" train-text --data "$T/nope" --model $BASE --out "$T/x.safetensors" >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q "$T/nope" "$T/e" && [ ! -e "$T/x.safetensors" ]; then
  pass train_text_missing_data; else failt train_text_missing_data "rc $rc: $(cat "$T/e")"; fi
"$MOLA" train-text $COMMON --out "$T/x.safetensors" --resume >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q "x.safetensors.ckpt" "$T/e" && [ ! -e "$T/x.safetensors" ]; then
  pass train_text_resume_without_checkpoint; else failt train_text_resume_without_checkpoint "rc $rc: $(cat "$T/e")"; fi

# ---- a run: the model gains a text encoder, generate --text works
if "$MOLA" train-text $COMMON --out "$T/m2.safetensors" >"$T/o" 2>"$T/e" && grep -q "train-text 12/12" "$T/e" &&
   "$MOLA" info "$T/m2.safetensors" >"$T/info" && grep -q "text encoder: built in" "$T/info"; then
  pass train_text_run; else failt train_text_run "$(tail -c 300 "$T/e")"; fi
if "$MOLA" generate --model "$T/m2.safetensors" --text "a person walks forward then turns left" --steps 4 \
     --out "$T/gen" >"$T/o" 2>"$T/e" && [ -s "$T/gen/features.npy" ] && ! grep -q "warning" "$T/e"; then
  pass generate_text; else failt generate_text "$(cat "$T/e")"; fi
if "$MOLA" --quiet edit --model "$T/m2.safetensors" --text "a person walks forward" --control path:zigzag --length 40 \
     --steps 4 --out "$T/edit" >"$T/o" 2>"$T/e" && [ -s "$T/edit/control_error.json" ] && [ -s "$T/edit/joints.npy" ]; then
  pass edit_text; else failt edit_text "$(cat "$T/e")"; fi
if "$MOLA" generate --model "$T/m2.safetensors" --text "a person zorbles forward" --steps 4 \
     --out "$T/gen2" >"$T/o" 2>"$T/e" && [ -s "$T/gen2/features.npy" ] && grep -q "zorbles" "$T/e"; then
  pass generate_text_unknown_word; else failt generate_text_unknown_word "$(cat "$T/e")"; fi
"$MOLA" generate --model $BASE --text "a person walks" --steps 4 --out "$T/gen3" >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q "train-text" "$T/e"; then
  pass generate_text_without_encoder; else failt generate_text_without_encoder "rc $rc: $(cat "$T/e")"; fi

# ---- resume after a stop equals the uninterrupted run (byte for byte)
if "$MOLA" --quiet train-text $COMMON --out "$T/r.safetensors" --stop-after 5 --log "$T/r.tsv" &&
   [ ! -e "$T/r.safetensors" ] && [ -e "$T/r.safetensors.ckpt" ] &&
   "$MOLA" --quiet train-text $COMMON --out "$T/r.safetensors" --resume --log "$T/r.tsv" &&
   cmp -s "$T/r.safetensors" "$T/m2.safetensors" && [ "$(wc -l <"$T/r.tsv")" -eq 13 ]; then
  pass train_text_resume_equal; else failt train_text_resume_equal; fi

# ---- kill -9 at random moments, then --resume: the same numbers as an uninterrupted run
. tests/lib_kill.sh
KT="--data $T/corpus --model $BASE --batch 8 --seed 3 --threads 1 --checkpoint-every 3 --quiet"
mkdir -p "$T/kt"
if "$MOLA" --quiet train-text $KT --iters 40 --out "$T/kt/ref.safetensors" --log "$T/kt/ref.tsv"; then
  kill_resume_test train_text "$T/kt" "$T/kt/ref.safetensors" "$T/kt/ref.tsv" "$MOLA" --quiet train-text $KT --iters 40
else failt train_text_kill_reference_run; fi

# ---- train-evaluator --small: a file ranked on the test split
if "$MOLA" train-evaluator --data "$T/corpus" --out "$T/eval.safetensors" --small --iters 6 --batch 8 --threads 1 \
     --eval-split train >"$T/o" 2>"$T/e" && grep -q '"r_precision"' "$T/o" && [ -s "$T/eval.safetensors" ]; then
  pass train_evaluator_run; else failt train_evaluator_run "$(tail -c 300 "$T/e")"; fi
"$MOLA" train-evaluator --data "$T/corpus" --out "$T/eval2.safetensors" --small --iters 2 --batch 1 >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && [ ! -e "$T/eval2.safetensors" ]; then
  pass train_evaluator_bad_batch; else failt train_evaluator_bad_batch "rc $rc"; fi

# ---- train-evaluator: kill -9 at random moments, then --resume
KE="--data $T/corpus --small --batch 8 --seed 3 --threads 1 --checkpoint-every 3 --no-eval"
mkdir -p "$T/ke"
if "$MOLA" --quiet train-evaluator $KE --iters 40 --out "$T/ke/ref.safetensors" --log "$T/ke/ref.tsv" >/dev/null; then
  kill_resume_test train_evaluator "$T/ke" "$T/ke/ref.safetensors" "$T/ke/ref.tsv" "$MOLA" --quiet train-evaluator $KE --iters 40
else failt train_evaluator_kill_reference_run; fi
