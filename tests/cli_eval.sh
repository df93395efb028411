#!/bin/sh
# cli_eval.sh BUILD — `mola eval` end to end: a 64-clip
# procedural corpus, the small random model given a text encoder by a short
# `mola train-text`, a tiny evaluator from a short `mola train-evaluator`;
# the JSON has every key, the Markdown table both rows, the sweep SVG is
# drawn; runs repeat bit for bit; bad inputs give one-line errors and no output file.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
T=$(mktemp -d /tmp/mola_cli_eval.XXXXXX)
trap 'rm -rf "$T"' EXIT
. tests/lib_cli.sh
BASE=vectors/ref/small/model.safetensors

if ! "$MOLA" --quiet synth --out "$T/c" --count 64 --seed 4 >/dev/null 2>&1 ||
   ! "$MOLA" --quiet train-text --data "$T/c" --model $BASE --out "$T/m.safetensors" --iters 2 --batch 8 \
       --threads 1 >/dev/null 2>&1 ||
   ! "$MOLA" --quiet train-evaluator --data "$T/c" --out "$T/e.safetensors" --iters 2 --batch 8 --small \
       --threads 1 --no-eval >/dev/null 2>&1; then
  failt eval_setup "cannot make the corpus / model / evaluator"; exit 1
fi
A="--model $T/m.safetensors --evaluator $T/e.safetensors --data $T/c --split all --steps 2"
EV="--evaluator $T/e.safetensors"; MD="--model $T/m.safetensors"; DA="--data $T/c --split all --steps 2"

if "$MOLA" --quiet eval $A --reps 2 --mm-texts 2 --recon --sweep 1,5 --sweep-svg "$T/s.svg" \
     --out-json "$T/r.json" --out-md "$T/r.md" >"$T/o" 2>"$T/e"; then
  ok=1
  for k in '"model"' '"engine": "float"' '"n_samples": 64' '"n_used": 64' '"reps": 2' '"seconds_per_sample"' \
           '"real"' '"generated"' '"r_precision"' '"fid"' '"mm_dist"' '"diversity"' '"mmodality"' '"recon"' \
           '"mpjpe_mm"' '"sweep"' '"guidance": 5'; do
    grep -q "$k" "$T/r.json" || { ok=0; echo "# missing $k"; }
  done
  # the real row has no MModality, the generated row has one (2 texts x 30)
  tr -d '\n ' <"$T/r.json" | grep -q '"mmodality":null},"generated"' || ok=0
  tr -d '\n ' <"$T/r.json" | grep -q '"mmodality":{"mean"' || ok=0
  [ $ok = 1 ] && pass eval_json_keys || failt eval_json_keys "$(cat "$T/r.json")"
  if grep -q '^| Real data |' "$T/r.md" && grep -q '^| Model |' "$T/r.md" && grep -q 'MPJPE' "$T/r.md" &&
     grep -q '^| 5 |' "$T/r.md"; then pass eval_markdown; else failt eval_markdown "$(cat "$T/r.md")"; fi
  if grep -q '<svg' "$T/s.svg" && grep -q 'guidance' "$T/s.svg"; then pass eval_sweep_svg; else failt eval_sweep_svg; fi
else
  failt eval_run "$(cat "$T/e")"
fi

# the same seed gives the same figures
if "$MOLA" --quiet eval $A --reps 1 --out-json "$T/a.json" >/dev/null 2>&1 &&
   "$MOLA" --quiet eval $A --reps 1 --out-json "$T/b.json" >/dev/null 2>&1 &&
   grep -v '"seconds' "$T/a.json" >"$T/a2" && grep -v '"seconds' "$T/b.json" >"$T/b2" && cmp -s "$T/a2" "$T/b2"; then
  pass eval_deterministic; else failt eval_deterministic; fi

# the protocol on the VAE's reconstructions (--recon): its row in both outputs, its R-Precision a
# probability, its length rule the official one by default (--gen-length flag) and the real
# windows' lengths on request: another generation, so other generated figures, the same real row
if tr -d '\n ' <"$T/r.json" | grep -q '"reconstructed":{"r_precision":{"mean":\[0\.[0-9]*,0\.[0-9]*,\(0\.[0-9]*\|1\)\]' &&
   grep -q '^| VAE reconstruction |' "$T/r.md" && grep -q '"gen_length": "flag"' "$T/r.json"; then
  pass eval_recon_protocol; else failt eval_recon_protocol "$(cat "$T/r.md")"; fi
if "$MOLA" --quiet eval $A --reps 1 --gen-length real --out-json "$T/gl.json" >/dev/null 2>"$T/e" &&
   grep -q '"gen_length": "real"' "$T/gl.json"; then
  gen_a=$(tr -d '\n ' <"$T/a.json" | sed -n 's/.*"generated":\({[^}]*}\).*/\1/p')
  gen_b=$(tr -d '\n ' <"$T/gl.json" | sed -n 's/.*"generated":\({[^}]*}\).*/\1/p')
  real_a=$(tr -d '\n ' <"$T/a.json" | sed -n 's/.*"real":\({[^}]*}\).*/\1/p')
  real_b=$(tr -d '\n ' <"$T/gl.json" | sed -n 's/.*"real":\({[^}]*}\).*/\1/p')
  if [ -n "$gen_a" ] && [ "$gen_a" != "$gen_b" ] && [ "$real_a" = "$real_b" ]; then pass eval_gen_length_real;
  else failt eval_gen_length_real "$gen_a / $gen_b"; fi
else
  failt eval_gen_length_real "$(cat "$T/e")"
fi

# ---- errors: status 2, one line naming the problem, no output
err() { # name, expected text, args...
  name=$1; want=$2; shift 2
  "$MOLA" eval "$@" --out-json "$T/x.json" >"$T/o" 2>"$T/e"
  rc=$?
  if [ $rc -eq 2 ] && [ "$(wc -l <"$T/e")" -eq 1 ] && grep -q -- "$want" "$T/e" && [ ! -e "$T/x.json" ]; then
    pass "$name"; else failt "$name" "rc $rc: $(cat "$T/e")"; fi
}
err eval_missing_data "$T/nope" $MD $EV --data "$T/nope"
err eval_few_samples "need at least 32" $A --max-samples 10
err eval_bad_gen_length "--gen-length" $A --gen-length maybe
err eval_bad_sweep "--sweep" $A --sweep 1,,3
err eval_svg_without_sweep "--sweep-svg needs --sweep" $A --sweep-svg "$T/y.svg"
err eval_bad_evaluator "$T/m.safetensors" $MD $DA --evaluator "$T/m.safetensors"
err eval_mm_too_many "--mm-texts" $A --mm-texts 1000
printf 'MOLAQ8\r\n' >"$T/f.q8"; head -c 200 /dev/zero >>"$T/f.q8"
err eval_q8_corrupt "$T/f.q8" $EV $DA --model "$T/f.q8" --text-model "$T/m.safetensors"

# ---- the integer engine: a .q8 of the same model, captions embedded by --text-model
if "$MOLA" --quiet quantize --model "$T/m.safetensors" --calib "$T/c" --out "$T/m.q8" --max-clips 8 --dit-clips 2 \
     --dit-steps 2 >/dev/null 2>"$T/e"; then
  if "$MOLA" --quiet eval --model "$T/m.q8" --text-model "$T/m.safetensors" $EV $DA --reps 1 --sweep 1,5 \
       --out-json "$T/q.json" --out-md "$T/q.md" >/dev/null 2>"$T/e" &&
     grep -q '"engine": "fixed"' "$T/q.json" && grep -q '"n_samples": 64' "$T/q.json" && grep -q '"guidance": 5' "$T/q.json" &&
     grep -q '^| Model |' "$T/q.md"; then pass eval_q8_run; else failt eval_q8_run "$(cat "$T/e")"; fi
  # the real row does not depend on the engine; the generated one does (another engine, other numbers)
  "$MOLA" --quiet eval $A --reps 1 --out-json "$T/f1.json" >/dev/null 2>&1
  real_f=$(tr -d '\n ' <"$T/f1.json" | sed -n 's/.*"real":\({[^}]*}\).*/\1/p')
  real_q=$(tr -d '\n ' <"$T/q.json" | sed -n 's/.*"real":\({[^}]*}\).*/\1/p')
  if [ -n "$real_f" ] && [ "$real_f" = "$real_q" ]; then pass eval_q8_same_real_row; else failt eval_q8_same_real_row "$real_f / $real_q"; fi
  err eval_q8_recon "--recon" $EV $DA --model "$T/m.q8" --text-model "$T/m.safetensors" --recon
  err eval_q8_text_model_without_encoder "no built-in text encoder" $EV $DA --model "$T/m.q8" --text-model $BASE
else
  failt eval_q8_quantize "$(cat "$T/e")"
fi
err eval_text_model_for_float "--text-model is for a .q8" $A --text-model "$T/m.safetensors"

# ---- --recon-only: the stage-1 figures of a file without denoiser or text encoder
if "$MOLA" --quiet eval --model $BASE $EV $DA --recon-only --max-samples 16 --out-json "$T/ro.json" >"$T/ro.md" 2>"$T/e" &&
   grep -q '"mpjpe_mm"' "$T/ro.json" && grep -q '"n": 16' "$T/ro.json" && grep -q 'MPJPE' "$T/ro.md" &&
   grep -q '"pa_mpjpe_mm": [0-9]' "$T/ro.json" && grep -q '"mpjpe_rel_mm": [0-9]' "$T/ro.json" &&
   grep -q '"accel_mm": [0-9]' "$T/ro.json" && grep -q 'root-relative MPJPE .* PA-MPJPE .* acceleration error' "$T/ro.md"; then
  pass eval_recon_only; else failt eval_recon_only "$(cat "$T/e")"; fi
err eval_recon_only_with_sweep "--recon-only" $EV $DA --model $BASE --recon-only --sweep 1,2
err eval_no_text_encoder "no built-in text encoder" $EV $DA --model $BASE

# ---- the motion-VAE figures of the committed model's VAE on a v1 corpus: aligning more
# removes more (PA-MPJPE < root-relative < global MPJPE), the acceleration error is positive
if [ -f models/mola-small.safetensors ] && [ -f models/evaluator.safetensors ]; then
  if "$MOLA" --quiet synth --out "$T/v1" --count 100 --seed 77 --families v1 >/dev/null 2>&1 &&
     "$MOLA" --quiet eval --model models/mola-small.safetensors --evaluator models/evaluator.safetensors --data "$T/v1" \
       --split test --recon-only --out-json "$T/b.json" >/dev/null 2>"$T/e"; then
    g=$(sed -n 's/.*"mpjpe_mm": \([0-9.e+-]*\).*/\1/p' "$T/b.json"); r=$(sed -n 's/.*"mpjpe_rel_mm": \([0-9.e+-]*\).*/\1/p' "$T/b.json")
    p=$(sed -n 's/.*"pa_mpjpe_mm": \([0-9.e+-]*\).*/\1/p' "$T/b.json"); a=$(sed -n 's/.*"accel_mm": \([0-9.e+-]*\).*/\1/p' "$T/b.json")
    if awk -v g="$g" -v r="$r" -v p="$p" -v a="$a" 'BEGIN { exit !(p > 0 && p < r && r < g && a > 0) }'; then
      pass eval_recon_vae_figures; else failt eval_recon_vae_figures "global $g, root-relative $r, PA $p, accel $a"; fi
  else
    failt eval_recon_vae_figures "$(cat "$T/e")"
  fi
fi
