#!/bin/sh
# cli_train_vae.sh BUILD — `mola train-vae` from the command line (issue 4
# item 6, issue 10 item 4): flags and errors, Ctrl-C saves a checkpoint and
# exits 0, and crash safety: a run killed with SIGKILL at several random
# moments always leaves a complete, loadable checkpoint, and resuming from it
# gives exactly the loss curve and model file of an uninterrupted run.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
T=$(mktemp -d /tmp/mola_cli_tvae.XXXXXX)
trap 'rm -rf "$T"' EXIT
pass() { echo "ok $1"; }
failt() { echo "FAIL $1${2:+: $2}"; }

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

# ---- kill -9 at random moments, check the checkpoint, resume
out="$T/k.safetensors"
# A random number of iterations (3..12) to let pass before the kill, and a
# kill that waits for them in the loss log, so every round kills a run in
# the middle however fast the machine is (a fixed sleep could miss the run).
rnd() { awk -v s="$1" 'BEGIN { srand(s); printf "%d", 3 + int(10 * rand()) }'; }
lines() { if [ -f "$1" ]; then wc -l < "$1"; else echo 0; fi; }
kill_mid_run() { # PID LOG BASE MORE
  i=0
  while kill -0 "$1" 2>/dev/null && [ "$(lines "$2")" -lt $(($3 + $4)) ] && [ $i -lt 6000 ]; do
    sleep 0.01; i=$((i + 1))
  done
  kill -9 "$1" 2>/dev/null
}
kills=0; bad=""
for round in 1 2 3 4; do
  if [ -f "$out.ckpt" ]; then res="--resume"; else res=""; fi
  base=$(lines "$T/k.tsv")
  "$MOLA" --quiet train-vae $COMMON --iters $ITERS --checkpoint-every 3 --out "$out" --log "$T/k.tsv" $res &
  pid=$!
  if kill_mid_run $pid "$T/k.tsv" "$base" "$(rnd $$$round)"; then kills=$((kills + 1)); fi
  wait $pid 2>/dev/null
  if [ -f "$out.ckpt" ]; then
    # the checkpoint on disk must be complete and loadable: resume it for zero more iterations
    cp "$out.ckpt" "$T/probe.safetensors.ckpt"
    cp "$T/k.tsv" "$T/probe.tsv" 2>/dev/null
    if ! "$MOLA" --quiet train-vae $COMMON --iters 0 --resume --out "$T/probe.safetensors" --log "$T/probe.tsv" 2>"$T/e" \
       || ! "$MOLA" info "$T/probe.safetensors" >/dev/null 2>&1; then
      bad="$bad round $round: $(cat "$T/e")"
    fi
    rm -f "$T/probe.safetensors" "$T/probe.safetensors.ckpt" "$T/probe.tsv"
  fi
done
if [ -f "$out.ckpt" ]; then res="--resume"; else res=""; fi
"$MOLA" --quiet train-vae $COMMON --iters $ITERS --checkpoint-every 3 --out "$out" --log "$T/k.tsv" $res
if [ -z "$bad" ] && [ $kills -ge 2 ]; then pass "train_vae_kill_checkpoint_loadable ($kills kills)"; else failt train_vae_kill_checkpoint_loadable "$kills kills; $bad"; fi
if cmp -s "$T/ref.tsv" "$T/k.tsv" && cmp -s "$T/ref.safetensors" "$out"; then
  pass train_vae_kill_resume_identical; else failt train_vae_kill_resume_identical "($kills kills) $(diff "$T/ref.tsv" "$T/k.tsv" | head -3)"; fi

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
