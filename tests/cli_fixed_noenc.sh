#!/bin/sh
# cli_fixed_noenc.sh BUILD — `mola quantize --no-encoder` (the deployable
# image): the small oracle model (vectors/ref/small/) quantised twice on the same
# synthetic corpus, with and without the VAE encoder's records.  Checked:
#   - the encoder-less file is the full one minus exactly the encoder's bytes, and
#     `mola info` prints the flash split and the deployable image of both
#     (the same decoder / denoiser / deployable figures; encoder 0 in the second);
#   - --emit-c writes the encoder-less bytes;
#   - generate (same seed), edit (same seed), decode, denoise and joints give
#     byte-identical outputs from the two files (--raw-out integers included);
#   - encode on it: exit 2, one line naming the file, "no VAE encoder: quantised
#     with --no-encoder"; --no-encoder with --vae-only is refused;
#   - a truncated or corrupted encoder-less file (parts mask claiming the encoder,
#     a record header) fails by name.
# Prints "ok NAME" / "FAIL NAME".
build=${1:-build}
MOLA=${MOLA:-$build/mola}
V=vectors/ref/small
M=$V/model.safetensors
T=$(mktemp -d /tmp/mola_cli_noenc.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
export LC_ALL=C

. tests/lib_cli.sh

# put32 FILE OFFSET VALUE: a little-endian u32 into FILE at OFFSET
put32() {
  printf "\\$(printf '%03o' $(($3 & 255)))\\$(printf '%03o' $((($3 >> 8) & 255)))\\$(printf '%03o' $((($3 >> 16) & 255)))\\$(printf '%03o' $((($3 >> 24) & 255)))" |
    dd of="$1" bs=1 seek="$2" conv=notrunc 2>/dev/null
}
# field FILE PATTERN: the first number after PATTERN in `mola info FILE`'s output
field() { sed -n "s/.*$2 \([0-9][0-9]*\).*/\1/p" "$1" | head -1; }

"$MOLA" --quiet synth --out "$T/calib" --count 24 >/dev/null 2>&1 || bad synth
Q="$MOLA --quiet quantize --model $M --calib $T/calib --max-clips 12 --dit-clips 2 --dit-steps 4"
$Q --out "$T/full.q8" 2>"$T/err" || bad quantize_full "$(cat "$T/err")"
if $Q --out "$T/gen.q8" --no-encoder --emit-c "$T/emit" 2>"$T/err"; then ok quantize_no_encoder; else
  bad quantize_no_encoder "$(cat "$T/err")"
fi
nf=$(wc -c <"$T/full.q8") ne=$(wc -c <"$T/gen.q8")
grep -q "mola_q8_model_size = $ne;" "$T/emit/mola_q8.c" && ok emit_c_no_encoder || bad emit_c_no_encoder

# ---- mola info: the flash split, the deployable image ----
"$MOLA" info "$T/full.q8" >"$T/info_full" 2>&1 || bad info_full "$(cat "$T/info_full")"
"$MOLA" info "$T/gen.q8" >"$T/info_gen" 2>&1 || bad info_gen "$(cat "$T/info_gen")"
ef=$(field "$T/info_full" "encoder") ee=$(field "$T/info_gen" "+ encoder")
df=$(field "$T/info_full" "decoder") de=$(field "$T/info_gen" "decoder")
nf_dit=$(field "$T/info_full" "+ denoiser") ne_dit=$(field "$T/info_gen" "+ denoiser")
hf=$(field "$T/info_full" "header") sf=$(field "$T/info_full" "statistics")
pf=$(field "$T/info_full" "--no-encoder image):") pe=$(field "$T/info_gen" "--no-encoder image):")
if [ -n "$ef" ] && [ "$ee" = 0 ] && [ "$df" = "$de" ] && [ "$nf_dit" = "$ne_dit" ] &&
   [ $((hf + sf + ef + df + nf_dit)) -eq "$nf" ] && [ $((nf - ef)) -eq "$ne" ] && [ "$pf" = "$ne" ] && [ "$pe" = "$ne" ]; then
  ok "info_flash_split (file $nf = header $hf + statistics $sf + encoder $ef + decoder $df + denoiser $nf_dit; deployable $ne)"
else
  bad info_flash_split "full $nf: enc '$ef' dec '$df' dit '$nf_dit' deploy '$pf'; no-encoder $ne: enc '$ee' dec '$de' dit '$ne_dit' deploy '$pe'"
fi
grep -q "^flash deployable .*target 1 MiB (1048576): met (margin $((1048576 - ne)) bytes)" "$T/info_gen" \
  && ok info_deployable_target || bad info_deployable_target "$(grep deployable "$T/info_gen")"
grep -q "^parts: vae-decoder denoiser" "$T/info_gen" && grep -q "no VAE encoder: quantised with --no-encoder" "$T/info_gen" &&
  grep -q "^arena encode: n/a" "$T/info_gen" && grep -q "^parts: vae denoiser" "$T/info_full" \
  && ok info_parts || bad info_parts "$(grep -E '^(parts|encoder|arena encode)' "$T/info_gen")"
# the lines other scripts read stay (tools/fixed_accuracy.sh: weight bytes; tests/cli_fixed.sh)
grep -q "^flash: $ne bytes" "$T/info_gen" && grep -q "^weight bytes: [0-9]* VAE + $ne_dit denoiser" "$T/info_gen" \
  && ok info_old_lines || bad info_old_lines "$(grep -E '^(flash|weight)' "$T/info_gen")"

# ---- the integer engine gives the same bytes from both files ----
same_dirs() { # same_dirs NAME DIR1 DIR2: the same file names, each byte-identical
  a=$(cd "$2" && find . -type f | sort) b=$(cd "$3" && find . -type f | sort)
  if [ -z "$a" ] || [ "$a" != "$b" ]; then bad "$1" "files differ: $a / $b"; return; fi
  for f in $a; do cmp -s "$2/$f" "$3/$f" || { bad "$1" "$f differs"; return; }; done
  ok "$1 ($(echo $a | wc -w) files byte-identical)"
}
for m in full gen; do
  mkdir -p "$T/d_$m" "$T/n_$m" "$T/j_$m"
  "$MOLA" --quiet generate --model "$T/$m.q8" --text-emb $V/ddim_text.npy --seed 5 --length 40 --steps 4 --cfg 11 \
    --out "$T/g_$m" --raw-out 2>"$T/err" || bad "generate_$m" "$(cat "$T/err")"
  "$MOLA" --quiet decode --model "$T/$m.q8" --latent $V/dec_latent.npy --out "$T/d_$m/d.npy" --raw \
    --raw-out "$T/d_$m/raw.npy" 2>"$T/err" || bad "decode_$m" "$(cat "$T/err")"
  "$MOLA" --quiet denoise --model "$T/$m.q8" --latent $V/den_zt.npy --timestep 57 --text-emb $V/den_text.npy --cfg 11 \
    --out "$T/n_$m/eps.npy" --raw-out "$T/n_$m/raw.npy" 2>"$T/err" || bad "denoise_$m" "$(cat "$T/err")"
  "$MOLA" --quiet joints --model "$T/$m.q8" --features $V/joints_features.npy --out "$T/j_$m/j.npy" \
    --raw-out "$T/j_$m/raw.npy" 2>"$T/err" || bad "joints_$m" "$(cat "$T/err")"
  "$MOLA" --quiet edit --model "$T/$m.q8" --text-emb $V/ddim_text.npy --control path:zigzag --length 40 --steps 4 \
    --edit-scale 2 --seed 3 --out "$T/e_$m" --raw-out "$T/e_$m/raw" 2>"$T/err" || bad "edit_$m" "$(cat "$T/err")"
done
same_dirs generate_same_bytes "$T/g_full" "$T/g_gen"
same_dirs decode_same_bytes "$T/d_full" "$T/d_gen"
same_dirs denoise_same_bytes "$T/n_full" "$T/n_gen"
same_dirs joints_same_bytes "$T/j_full" "$T/j_gen"
# control_error.json holds the wall time (and may name the model file): compare the rest
for m in full gen; do
  grep -v '"seconds"' "$T/e_$m/control_error.json" | sed "s|$T/[a-z]*\.q8|M|g" >"$T/ce_$m" 2>/dev/null
done
[ -s "$T/ce_full" ] && cmp -s "$T/ce_full" "$T/ce_gen" && rm -f "$T/e_full/control_error.json" "$T/e_gen/control_error.json"
same_dirs edit_same_bytes "$T/e_full" "$T/e_gen"

# ---- refusals ----
expect_fail encode_no_encoder "gen.q8: no VAE encoder: quantised with --no-encoder" "$T/o.npy" -- \
  "$MOLA" encode --model "$T/gen.q8" --motion $V/enc_motion.npy --out "$T/o.npy"
"$MOLA" --quiet encode --model "$T/full.q8" --motion $V/enc_motion.npy --out "$T/o_full.npy" 2>"$T/err" \
  && ok encode_full || bad encode_full "$(cat "$T/err")"
expect_fail quantize_no_encoder_vae_only "--vae-only" "$T/o.q8" -- $Q --out "$T/o.q8" --no-encoder --vae-only
head -c $((ne - 1000)) "$T/gen.q8" >"$T/trunc.q8"
expect_fail no_encoder_truncated trunc.q8 "$T/go" -- \
  "$MOLA" generate --model "$T/trunc.q8" --text-emb $V/ddim_text.npy --out "$T/go"
cp "$T/gen.q8" "$T/claims.q8"
put32 "$T/claims.q8" 20 5 # parts: VAE + denoiser, but the encoder's records are not there
expect_fail no_encoder_parts_claims_encoder claims.q8 "$T/go" -- \
  "$MOLA" generate --model "$T/claims.q8" --text-emb $V/ddim_text.npy --out "$T/go"
cp "$T/full.q8" "$T/lies.q8"
put32 "$T/lies.q8" 20 12 # parts: decoder + denoiser, but the encoder's records are there
expect_fail full_parts_claims_no_encoder lies.q8 "$T/o.npy" -- \
  "$MOLA" decode --model "$T/lies.q8" --latent $V/dec_latent.npy --out "$T/o.npy"
cp "$T/gen.q8" "$T/seq.q8"
hdr=$(($(field "$T/info_gen" "header") + $(field "$T/info_gen" "statistics"))) # the decoder's first record
put32 "$T/seq.q8" $((hdr + 12)) 999
expect_fail no_encoder_record_sequence seq.q8 "$T/o.npy" -- \
  "$MOLA" decode --model "$T/seq.q8" --latent $V/dec_latent.npy --out "$T/o.npy"
exit 0
