#!/bin/sh
# cli_train_diffusion.sh BUILD — `mola train-diffusion` from the command line
# (doc/training.md): flags and errors, the progress line, the output
# loads in `mola info` and `mola generate`, Ctrl-C saves a checkpoint and
# exits 0, and crash safety: a run killed with SIGKILL at several random
# moments always leaves a complete, loadable checkpoint, and resuming from it
# gives exactly the loss curve and model file of an uninterrupted run.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
T=$(mktemp -d /tmp/mola_cli_tdiff.XXXXXX)
trap 'rm -rf "$T"' EXIT
. tests/lib_cli.sh

# corpus, text embeddings and a VAE model file of tests/test_train_diffusion.c
if ! "$build/tests/test_train_diffusion" --make-corpus "$T" >/dev/null 2>&1; then
  failt train_diffusion_corpus "cannot make the corpus"; exit 1
fi
COMMON="--data $T/corpus --vae $T/vae.safetensors --text-emb-dir $T/corpus/emb --batch 16 --lr 1e-3 --seed 5 --threads 2"
ITERS=80

# ---- errors: one line, status 2, no output
"$MOLA" train-diffusion --data "$T/corpus" --out "$T/x.safetensors" >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && [ "$(wc -l <"$T/e")" -eq 1 ] && grep -q -- "--vae" "$T/e" && [ ! -e "$T/x.safetensors" ]; then
  pass train_diffusion_missing_vae; else failt train_diffusion_missing_vae "rc $rc: $(cat "$T/e")"; fi
"$MOLA" train-diffusion --data "$T/corpus" --vae "$T/vae.safetensors" --out "$T/x.safetensors" >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && [ "$(wc -l <"$T/e")" -eq 1 ] && grep -q -- "--text-emb-dir" "$T/e" && [ ! -e "$T/x.safetensors" ]; then
  pass train_diffusion_no_text_encoder; else failt train_diffusion_no_text_encoder "rc $rc: $(cat "$T/e")"; fi
"$MOLA" train-diffusion --data "$T/corpus" --vae "$T/nope.safetensors" --text-emb-dir "$T/corpus/emb" --out "$T/x.safetensors" >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q "$T/nope.safetensors" "$T/e" && [ ! -e "$T/x.safetensors" ]; then
  pass train_diffusion_missing_model; else failt train_diffusion_missing_model "rc $rc: $(cat "$T/e")"; fi
"$MOLA" train-diffusion $COMMON --out "$T/x.safetensors" --resume >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q "x.safetensors.ckpt" "$T/e"; then
  pass train_diffusion_resume_without_checkpoint; else failt train_diffusion_resume_without_checkpoint "rc $rc: $(cat "$T/e")"; fi
"$MOLA" train-diffusion $COMMON --out "$T/x.safetensors" --cond-drop 2 >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && grep -q -- "--cond-drop" "$T/e"; then
  pass train_diffusion_bad_flag; else failt train_diffusion_bad_flag "rc $rc: $(cat "$T/e")"; fi

# ---- the uninterrupted reference run; its output generates
if "$MOLA" --quiet train-diffusion $COMMON --iters $ITERS --checkpoint-every 3 --out "$T/ref.safetensors" --log "$T/ref.tsv" \
   && "$MOLA" info "$T/ref.safetensors" >"$T/info" && grep -q "denoiser" "$T/info" \
   && [ "$(wc -l <"$T/ref.tsv")" -eq $((ITERS + 1)) ]; then
  pass train_diffusion_run; else failt train_diffusion_run "$(cat "$T/info" 2>/dev/null | head -3)"; fi
if "$MOLA" --quiet generate --model "$T/ref.safetensors" --text-emb "$T/corpus/emb/c000.npy" --steps 5 --out "$T/gen" >/dev/null 2>"$T/e" \
   && [ -n "$(ls "$T/gen" 2>/dev/null)" ]; then
  pass train_diffusion_generate; else failt train_diffusion_generate "$(head -c 300 "$T/e")"; fi
# --init: the denoiser starts from another run's (fine-tuning). After 0
# iterations the weights are the init's, so the output generates exactly what
# the init does;
# the first loss starts from the trained level, not the random one's; a model
# without a denoiser is refused by name.
INIT_COMMON="--data $T/corpus --vae $T/vae.safetensors --text-emb-dir $T/corpus/emb --batch 16 --seed 5 --threads 2"
if "$MOLA" --quiet train-diffusion $INIT_COMMON --iters 0 --init "$T/ref.safetensors" --out "$T/init0.safetensors" \
   && "$MOLA" --quiet generate --model "$T/init0.safetensors" --text-emb "$T/corpus/emb/c000.npy" --steps 5 --out "$T/gen0" >/dev/null 2>"$T/e" \
   && [ -n "$(ls "$T/gen0" 2>/dev/null)" ] && diff -r "$T/gen" "$T/gen0" >/dev/null; then
  pass train_diffusion_init_keeps_weights; else failt train_diffusion_init_keeps_weights "$(head -c 300 "$T/e")"; fi
"$MOLA" --quiet train-diffusion $COMMON --iters 2 --init "$T/ref.safetensors" --out "$T/init2.safetensors" --log "$T/init0.tsv"
l_rand=$(awk 'NR == 2 { print $3 }' "$T/ref.tsv"); l_init=$(awk 'NR == 2 { print $3 }' "$T/init0.tsv")
if [ -n "$l_init" ] && awk -v a="$l_init" -v b="$l_rand" 'BEGIN { exit !(a < 0.8 * b) }'; then
  pass train_diffusion_init_starts_trained; else failt train_diffusion_init_starts_trained "first loss $l_init vs random start $l_rand"; fi
"$MOLA" train-diffusion $COMMON --iters 2 --init "$T/vae.safetensors" --out "$T/init1.safetensors" >"$T/o" 2>"$T/e"
rc=$?
if [ $rc -eq 2 ] && [ "$(wc -l <"$T/e")" -eq 1 ] && grep -q "vae.safetensors: has no denoiser" "$T/e" && [ ! -e "$T/init1.safetensors" ]; then
  pass train_diffusion_init_without_denoiser; else failt train_diffusion_init_without_denoiser "rc $rc: $(cat "$T/e")"; fi
# the progress line on stderr
"$MOLA" train-diffusion $COMMON --iters 3 --out "$T/p.safetensors" 2>"$T/e" >/dev/null
if grep -q "it/s" "$T/e" && grep -q "ETA" "$T/e" && grep -q "loss" "$T/e" && grep -q "samples/s" "$T/e"; then
  pass train_diffusion_progress; else failt train_diffusion_progress "$(head -c 300 "$T/e")"; fi

# ---- kill -9 at random moments, check the checkpoint, resume (tests/lib_kill.sh)
. tests/lib_kill.sh
mkdir -p "$T/kill"
kill_resume_test train_diffusion "$T/kill" "$T/ref.safetensors" "$T/ref.tsv" \
  "$MOLA" --quiet train-diffusion $COMMON --checkpoint-every 3 --iters $ITERS

# ---- Ctrl-C (SIGINT): checkpoint, exit 0, resume to the same numbers
out="$T/c.safetensors"
"$MOLA" --quiet train-diffusion $COMMON --iters $ITERS --checkpoint-every 3 --out "$out" --log "$T/c.tsv" &
pid=$!
sleep 0.8
kill -INT $pid 2>/dev/null
wait $pid
rc=$?
if [ $rc -eq 0 ] && [ -f "$out.ckpt" ]; then
  "$MOLA" --quiet train-diffusion $COMMON --iters $ITERS --checkpoint-every 3 --out "$out" --log "$T/c.tsv" --resume
  if cmp -s "$T/ref.tsv" "$T/c.tsv" && cmp -s "$T/ref.safetensors" "$out"; then
    pass train_diffusion_sigint_resume; else failt train_diffusion_sigint_resume "logs differ: $(diff "$T/ref.tsv" "$T/c.tsv" | head -3)"; fi
else
  failt train_diffusion_sigint_resume "rc $rc, checkpoint $(ls "$out.ckpt" 2>&1)"
fi

# ---- the built-in text encoder: mola synth -> train-vae (0 iterations: an
# initialised VAE) -> train-text -> train-diffusion without --text-emb-dir;
# M2 carries the text encoder and generates from a caption
S="$T/synth"; mkdir -p "$S"
if "$MOLA" --quiet synth --out "$S/corpus" --count 24 --seed 3 >/dev/null 2>&1 \
   && "$MOLA" --quiet train-vae --data "$S/corpus" --config models/configs/small.json --out "$S/vae.safetensors" --iters 0 \
   && "$MOLA" --quiet train-text --data "$S/corpus" --model "$S/vae.safetensors" --out "$S/vt.safetensors" --iters 3 >/dev/null 2>&1; then
  if "$MOLA" --quiet train-diffusion --data "$S/corpus" --vae "$S/vt.safetensors" --out "$S/m2.safetensors" --iters 3 --batch 8 2>"$T/e" \
     && "$MOLA" info "$S/m2.safetensors" | grep -q "text encoder: built in" \
     && "$MOLA" --quiet generate --model "$S/m2.safetensors" --text "a person walks forward" --steps 3 --out "$S/gen" 2>"$T/e" \
     && [ -n "$(ls "$S/gen" 2>/dev/null)" ]; then
    pass train_diffusion_builtin_text_encoder; else failt train_diffusion_builtin_text_encoder "$(head -c 300 "$T/e")"; fi
  # with --text-emb-dir the embeddings are of another space: M2 has no text encoder
  mkdir -p "$S/emb"
  for n in $(cat "$S/corpus/train.txt"); do cp "$T/corpus/emb/c000.npy" "$S/emb/$n.npy"; done
  if "$MOLA" --quiet train-diffusion --data "$S/corpus" --vae "$S/vt.safetensors" --text-emb-dir "$S/emb" --out "$S/m3.safetensors" --iters 2 --batch 8 2>"$T/e" \
     && "$MOLA" info "$S/m3.safetensors" | grep -q "text encoder: none"; then
    pass train_diffusion_emb_dir_drops_text_encoder; else failt train_diffusion_emb_dir_drops_text_encoder "$(head -c 300 "$T/e")"; fi
else
  failt train_diffusion_builtin_text_encoder "synth / train-vae / train-text failed"
fi
