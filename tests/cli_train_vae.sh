#!/bin/sh
# cli_train_vae.sh BUILD — `mola train-vae` from the command line:
# flags and errors, Ctrl-C saves a checkpoint and
# exits 0, and crash safety: a run killed with SIGKILL at several random
# moments always leaves a complete, loadable checkpoint, and resuming from it
# gives exactly the loss curve and model file of an uninterrupted run.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
T=$(mktemp -d /tmp/mola_cli_tvae.XXXXXX)
trap 'rm -rf "$T"' EXIT
. tests/lib_cli.sh

# the random-walk corpus of tests/test_train_vae.c (no Python, no synth needed)
if ! "$build/tests/test_train_vae" --make-corpus "$T/corpus" >/dev/null 2>&1; then
  failt train_vae_corpus "cannot make the corpus"; exit 1
fi
COMMON="--data $T/corpus --config models/configs/small.json --batch 8 --lr 1e-3 --seed 5 --threads 2"
ITERS=60

# ---- errors: one line, status 2, no output
"$MOLA" train-vae --data "$T/corpus" --out "$T/x.safetensors" >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && [ "$(wc -l <"$T/e")" -eq 1 ] && grep -q -- "--config" "$T/e" && [ ! -e "$T/x.safetensors" ]; then
  pass train_vae_missing_config; else failt train_vae_missing_config "rc $rc: $(cat "$T/e")"; fi
"$MOLA" train-vae --data "$T/nope" --config models/configs/small.json --out "$T/x.safetensors" >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q "$T/nope" "$T/e" && [ ! -e "$T/x.safetensors" ]; then
  pass train_vae_missing_data; else failt train_vae_missing_data "rc $rc: $(cat "$T/e")"; fi
"$MOLA" train-vae $COMMON --out "$T/x.safetensors" --resume >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q "x.safetensors.ckpt" "$T/e"; then
  pass train_vae_resume_without_checkpoint; else failt train_vae_resume_without_checkpoint "rc $rc: $(cat "$T/e")"; fi

# ---- the uninterrupted reference run
if "$MOLA" --quiet train-vae $COMMON --iters $ITERS --checkpoint-every 3 --out "$T/ref.safetensors" --log "$T/ref.tsv" \
   && "$MOLA" info "$T/ref.safetensors" >"$T/info" && grep -q "discriminator" "$T/info" \
   && [ "$(wc -l <"$T/ref.tsv")" -eq $((ITERS + 1)) ]; then
  pass train_vae_run; else failt train_vae_run; fi
# the progress line on stderr
"$MOLA" train-vae $COMMON --iters 3 --out "$T/p.safetensors" 2>"$T/e" >/dev/null
if grep -q "it/s" "$T/e" && grep -q "ETA" "$T/e" && grep -q "recon" "$T/e"; then
  pass train_vae_progress; else failt train_vae_progress "$(head -c 300 "$T/e")"; fi

# ---- kill -9 at random moments, check the checkpoint, resume (tests/lib_kill.sh)
. tests/lib_kill.sh
mkdir -p "$T/kill"
kill_resume_test train_vae "$T/kill" "$T/ref.safetensors" "$T/ref.tsv" \
  "$MOLA" --quiet train-vae $COMMON --checkpoint-every 3 --iters $ITERS

# ---- Ctrl-C (SIGINT): checkpoint, exit 0, resume to the same numbers
out="$T/c.safetensors"
"$MOLA" --quiet train-vae $COMMON --iters $ITERS --out "$out" --log "$T/c.tsv" &
pid=$!
sleep 0.8
kill -INT $pid 2>/dev/null
wait $pid
rc=$?
if [ $rc -eq 0 ] && [ -f "$out.ckpt" ]; then
  "$MOLA" --quiet train-vae $COMMON --iters $ITERS --out "$out" --log "$T/c.tsv" --resume
  if cmp -s "$T/ref.tsv" "$T/c.tsv" && cmp -s "$T/ref.safetensors" "$out"; then
    pass train_vae_sigint_resume; else failt train_vae_sigint_resume "logs differ"; fi
else
  failt train_vae_sigint_resume "rc $rc, checkpoint $(ls "$out.ckpt" 2>&1)"
fi

# ---- validation (--val-every): logged, and it changes nothing of the training
V="--val-every 10 --val-split train --val-clips 6"
if "$MOLA" --quiet train-vae $COMMON --iters $ITERS --checkpoint-every 3 --out "$T/v.safetensors" --log "$T/v.tsv" \
     $V --val-log "$T/val.tsv" 2>"$T/e" &&
   cmp -s "$T/ref.tsv" "$T/v.tsv" && cmp -s "$T/ref.safetensors" "$T/v.safetensors" &&
   [ "$(head -1 "$T/val.tsv")" = "$(printf 'iter\tval_feat\tval_mpjpe_mm\tval_mpjpe_rel_mm')" ] &&
   [ "$(wc -l <"$T/val.tsv")" -eq 7 ] && [ "$(cut -f1 "$T/val.tsv" | tail -1)" = 59 ] &&
   awk -F'\t' 'NR > 1 && !($2 > 0 && $3 > 0 && $4 > 0 && $4 <= $3 * 2) { bad = 1 } END { exit bad }' "$T/val.tsv"; then
  pass train_vae_validation; else failt train_vae_validation "$(cat "$T/e") $(cat "$T/val.tsv" 2>&1 | head -3)"; fi
# stopped at 30 and resumed: the same validation rows (and the first run's rows past the stop are dropped)
"$MOLA" --quiet train-vae $COMMON --iters $ITERS --out "$T/w.safetensors" $V --val-log "$T/wval.tsv" --stop-after 35 2>/dev/null
printf '59\t1\t1\t1\n' >>"$T/wval.tsv" # a row from beyond the checkpoint (a killed run may leave one)
if "$MOLA" --quiet train-vae $COMMON --iters $ITERS --out "$T/w.safetensors" $V --val-log "$T/wval.tsv" --resume 2>"$T/e" &&
   cmp -s "$T/val.tsv" "$T/wval.tsv" && cmp -s "$T/ref.safetensors" "$T/w.safetensors"; then
  pass train_vae_validation_resume; else failt train_vae_validation_resume "$(cat "$T/e"; diff "$T/val.tsv" "$T/wval.tsv")"; fi
expect_fail train_vae_validation_needs_log "--val-log" "$T/nv.safetensors" -- \
  "$MOLA" train-vae $COMMON --iters 3 --out "$T/nv.safetensors" --val-every 2

# ---- a milestone not reached yet may be moved on --resume (the run so far is the same)
"$MOLA" --quiet train-vae $COMMON --iters $ITERS --milestone 40 --out "$T/m40.safetensors" --log "$T/m40.tsv"
"$MOLA" --quiet train-vae $COMMON --iters $ITERS --milestone 1000 --out "$T/mv.safetensors" --log "$T/mv.tsv" --stop-after 25
if "$MOLA" --quiet train-vae $COMMON --iters $ITERS --milestone 40 --out "$T/mv.safetensors" --log "$T/mv.tsv" --resume &&
   cmp -s "$T/m40.tsv" "$T/mv.tsv" && cmp -s "$T/m40.safetensors" "$T/mv.safetensors" && ! cmp -s "$T/ref.tsv" "$T/mv.tsv"; then
  pass train_vae_move_milestone; else failt train_vae_move_milestone; fi
"$MOLA" --quiet train-vae $COMMON --iters $ITERS --milestone 1000 --out "$T/mp.safetensors" --stop-after 25
"$MOLA" train-vae $COMMON --iters $ITERS --milestone 20 --out "$T/mp.safetensors" --resume >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q "other training options" "$T/e" && [ ! -e "$T/mp.safetensors" ]; then
  pass train_vae_passed_milestone_refused; else failt train_vae_passed_milestone_refused "rc $rc: $(cat "$T/e")"; fi
