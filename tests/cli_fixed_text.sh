#!/bin/sh
# cli_fixed_text.sh BUILD — `--text` on a .q8 (doc/fixed-point.md "The integer text encoder"):
# the bundled models/mola-small.q8 holds the text part; `mola info` lists it; `mola generate`
# and `mola edit --text` run the integer text encoder (deterministic: the same caption twice
# gives the same integers, another caption others); a .q8 without the part refuses --text,
# exit 2, no output; one flipped byte of the text part is refused by name ("part text: CRC
# mismatch"); `mola quantize --no-text` leaves the part out.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
T=$(mktemp -d /tmp/mola_cli_text.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
. tests/lib_cli.sh
Q=models/mola-small.q8
[ -f "$Q" ] || { echo "ok fixed_text # SKIP no $Q"; exit 0; }
"$MOLA" info "$Q" >"$T/info" 2>&1 || bad info "$(cat "$T/info")"
if grep -q '^parts: vae denoiser text$' "$T/info" && grep -q '^text encoder: integer, vocabulary 111 words' "$T/info" &&
   grep -q '^flash split: .* + text [0-9]* bytes$' "$T/info" && grep -q '^integrity: .* text [0-9a-f]\{8\}$' "$T/info"; then
  ok "info_lists_text ($(grep '^text encoder' "$T/info" | cut -c1-80)...)"
else
  bad info_lists_text "$(grep -E '^(parts|text|flash split|integrity)' "$T/info")"
fi
G="$MOLA --quiet generate --model $Q --steps 2 --length 40 --seed 3 --raw-out"
$G --text "a person walks forward then turns left" --out "$T/a" 2>"$T/err" || bad generate_text "$(cat "$T/err")"
$G --text "a person walks forward then turns left" --out "$T/b" 2>"$T/err" || bad generate_text_again "$(cat "$T/err")"
$G --text "someone jumps twice" --out "$T/c" 2>"$T/err" || bad generate_text_other "$(cat "$T/err")"
if cmp -s "$T/a/latent_q16.npy" "$T/b/latent_q16.npy" && ! cmp -s "$T/a/latent_q16.npy" "$T/c/latent_q16.npy"; then
  ok "generate_q8_text (the integer text encoder: same caption same integers, another caption others)"
else
  bad generate_q8_text "latent_q16.npy: same caption $(cmp "$T/a/latent_q16.npy" "$T/b/latent_q16.npy" 2>&1 | head -1)"
fi
if "$MOLA" --quiet edit --model "$Q" --text "a person walks" --control path:zigzag --steps 2 --out "$T/e" 2>"$T/err" &&
   [ -f "$T/e/joints.npy" ]; then ok edit_q8_text; else bad edit_q8_text "$(cat "$T/err")"; fi
# a .q8 without the text part (the conformance vector, version 2) refuses --text
expect_fail generate_q8_no_text "carries no text encoder" "$T/n" -- "$MOLA" generate --model vectors/fixed/dit/small.q8 \
  --text "a person walks" --out "$T/n"
# one flipped byte in the text part (the last part of the file)
cp "$Q" "$T/flip.q8"
n=$(wc -c <"$T/flip.q8")
printf '\377' | dd of="$T/flip.q8" bs=1 seek=$((n - 100)) conv=notrunc 2>/dev/null
expect_fail generate_q8_text_crc "part text: CRC mismatch" "$T/f" -- "$MOLA" generate --model "$T/flip.q8" \
  --text "a person walks" --out "$T/f"
exit 0
