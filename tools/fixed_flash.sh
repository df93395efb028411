#!/bin/sh
# fixed_flash.sh [MOLA [MODEL [CMBUILD]]] — the flash footprint of the integer model (the
# target: weights <= 1 MiB of flash), as the markdown table of doc/fixed-point-measured.md
# "Footprint".  MOLA defaults to build/mola, MODEL to models/mola-small.safetensors,
# CMBUILD to build-cortexm.
#  1. MODEL quantised as tools/make_bundled_q8.sh does (the `mola synth --count 200 --seed 1`
#     calibration corpus, quantize's defaults), once whole and once with --no-encoder (the
#     deployable image: generation and editing run the VAE decoder and the denoiser only);
#     the split by part from `mola info` ("flash split:" and "flash deployable" lines; the
#     bytes of each part include its record headers and padding).
#  2. The Cortex-M whole-generation program (cortexm/gen_main.c, linked with the
#     --no-encoder arrays by cortexm/gen_data.sh): text + data of CMBUILD/CORE/gen.elf
#     (arm-none-eabi-size), i.e. what the program needs in flash, when `make cortexm`
#     has built it; skipped, saying so, otherwise.
#  3. What narrower storage would save in the deployable image without changing what the
#     engine computes (not implemented: it changes the .q8 layout and the kernels'
#     parameter types): the per-channel biases (B records, int64) as int32 and the shifts
#     (S records, int32) as int8, each record re-padded to 16 bytes, with the largest |bias|
#     and the shift range of this model (whether they would fit).
# Deterministic for a given MODEL (one OpenBLAS thread, as make_bundled_q8.sh).
set -eu
mola=${1:-build/mola}
model=${2:-models/mola-small.safetensors}
cm=${3:-build-cortexm}
[ -x "$mola" ] || { echo "no $mola: make first" >&2; exit 2; }
tmp=$(mktemp -d /tmp/mola_flash.XXXXXX)
trap 'rm -rf "$tmp"' EXIT INT TERM
sh tools/make_bundled_q8.sh "$tmp/full.q8" "" "$mola" "$model"
Q8_FLAGS=--no-encoder sh tools/make_bundled_q8.sh "$tmp/gen.q8" "" "$mola" "$model"
"$mola" info "$tmp/full.q8" >"$tmp/info_full"
"$mola" info "$tmp/gen.q8" >"$tmp/info_gen"
target=1048576
# the split: "flash split: header H + statistics S + encoder E + decoder D + denoiser N bytes"
# (version 3: "+ text T" when the file holds the integer text encoder)
split=$(sed -n 's/^flash split: header \([0-9]*\) + statistics \([0-9]*\) + encoder \([0-9]*\) + decoder \([0-9]*\) + denoiser \([0-9]*\)\( + text \([0-9]*\)\)\{0,1\} bytes$/\1 \2 \3 \4 \5 x\7/p' "$tmp/info_full")
[ -n "$split" ] || { echo "mola info printed no flash split" >&2; exit 2; }
set -- $split
hdr=$1 stats=$2 enc=$3 dec=$4 dit=$5 txt=${6#x}
txt=${txt:-0}
full=$(wc -c <"$tmp/full.q8")
gen=$(wc -c <"$tmp/gen.q8")
dep=$(sed -n 's/^flash deployable .*image): \([0-9]*\) bytes.*/\1/p' "$tmp/info_full")
[ "$dep" = "$gen" ] || { echo "mola info's deployable image ($dep) is not the --no-encoder file ($gen)" >&2; exit 2; }
kib() { awk -v b="$1" 'BEGIN {printf "%.1f KiB", b / 1024}'; }
vs() { awk -v b="$1" -v t=$target 'BEGIN {if (b <= t) printf "met (%d bytes to spare)", t - b; else printf "**over** by %d bytes", b - t}'; }
echo "Model: $model (config: $(sed -n 's/^denoiser: //p' "$tmp/info_full"))"
echo
echo "| flash | bytes | | 1 MiB target |"
echo "|---|---:|---:|---|"
echo "| .q8, VAE + denoiser (\`mola quantize\`) | $full | $(kib "$full") | $(vs "$full") |"
echo "| — header + normalisation statistics | $((hdr + stats)) | $(kib $((hdr + stats))) | |"
echo "| — VAE encoder (only \`mola encode\` uses it) | $enc | $(kib "$enc") | |"
echo "| — VAE decoder | $dec | $(kib "$dec") | |"
echo "| — denoiser (weights, biases, multipliers, shifts, LayerNorm, schedule and Fourier tables) | $dit | $(kib "$dit") | |"
echo "| — text encoder (integer: word and POS tables, BiGRU, output layers; part text) | $txt | $(kib "$txt") | |"
echo "| **deployable image** (\`mola quantize --no-encoder\`: header and part table, statistics, decoder, denoiser, text encoder) | $gen | $(kib "$gen") | $(vs "$gen") |"
cms=""
for core in m0plus m4f m7; do
  elf=$cm/$core/gen.elf
  case $core in m0plus) name="M0+";; m4f) name="M4F";; m7) name="M7";; esac
  if [ -f "$elf" ] && command -v arm-none-eabi-size >/dev/null 2>&1; then
    set -- $(arm-none-eabi-size "$elf" | tail -1)
    text=$1 data=$2
    img=$(sed -n 's/^const size_t mola_q8_model_size = \([0-9]*\);$/\1/p' "$cm/gen/mola_q8.c" 2>/dev/null || true)
    fl=$((text + data))
    echo "| Cortex-M whole-generation program, $name (\`$elf\`: text $text + data $data; the model array $img, code and other constants $((fl - ${img:-0}))) | $fl | $(kib "$fl") | $(vs "$fl") |"
  else
    cms="$cms $name"
  fi
done
echo
[ -n "$cms" ] && { echo "(no Cortex-M program for$cms in $cm: run \`make cortexm\` first)"; echo; }
# 3. narrower biases and shifts, from the deployable image's records
/usr/bin/python3 - "$tmp/gen.q8" $target "$cm" <<'PYEOF'
import struct, sys
path, target, cm = sys.argv[1], int(sys.argv[2]), sys.argv[3]
b = open(path, "rb").read()
pad = lambda n: (n + 15) // 16 * 16
first = 256 if struct.unpack_from("<I", b, 8)[0] == 3 else 128  # version 3: header + part table
pos, old, new, bmax, smin, smax = first, {"B": 0, "S": 0}, {"B": 0, "S": 0}, 0, 99, -99
while pos < len(b):
    tag, es, cnt, seq = struct.unpack_from("<4I", b, pos)
    t, size = chr(tag), 16 + pad(es * cnt)
    if t == "B" and es == 8:
        v = struct.unpack_from(f"<{cnt}q", b, pos + 16)
        bmax = max([bmax] + [abs(x) for x in v])
        old["B"] += size; new["B"] += 16 + pad(4 * cnt)
    if t == "S" and es == 4:
        v = struct.unpack_from(f"<{cnt}i", b, pos + 16)
        smin, smax = min([smin] + list(v)), max([smax] + list(v))
        old["S"] += size; new["S"] += 16 + pad(cnt)
    pos += size
save = old["B"] - new["B"] + old["S"] - new["S"]
print("What narrower storage would save in the deployable image (not implemented; the engine would compute the same):")
print()
print("| records | now | narrowed | saved | this model's values |")
print("|---|---:|---:|---:|---|")
fits_b = "fit int32" if bmax < 2**31 else "**do not fit** int32"
fits_s = "fit int8" if -128 <= smin and smax <= 127 else "**do not fit** int8"
print(f"| biases (B, int64 → int32) | {old['B']} | {new['B']} | {old['B'] - new['B']} | max abs {bmax}: {fits_b} |")
print(f"| shifts (S, int32 → int8) | {old['S']} | {new['S']} | {old['S'] - new['S']} | [{smin}, {smax}]: {fits_s} |")
n = len(b) - save
print(f"| deployable image | {len(b)} | {n} | {save} | {target - n} bytes under 1 MiB |")
PYEOF
