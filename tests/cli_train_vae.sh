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
