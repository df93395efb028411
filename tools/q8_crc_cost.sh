#!/bin/sh
# q8_crc_cost.sh [BUILD [MOLA [TARGET]]] — the cost of the device's boot check of the .q8
# (fixed/model.c: the CRC-32 of the header and of every part, doc/fixed-point.md "Integrity")
# in instructions under qemu -icount shift=0, as `make cortexm` counts (cortexm/gen_main.c
# prints "gen instructions: boot check N"): the whole-generation program of TARGET (default
# m4f) built twice from the same flash image (cortexm/gen_data.sh), once as is and once with
# FX_DEFS=-DFXQ_SKIP_CRC (the build option that skips the CRCs); the difference is the CRC.
# Prints both lines and the difference per byte of the image.
set -eu
build=${1:-build-crccost}
mola=${2:-build/mola}
t=${3:-m4f}
. cortexm/lib_targets.sh
[ -f "$build/gen/host.txt" ] || sh cortexm/gen_data.sh "$build/gen" "$mola" >"$build.gen.log" 2>&1
host=$(sed -n 's/.* all \([0-9a-f]*\)$/\1/p' "$build/gen/host.txt")
GEN="$build/gen" tgt_build "$t" "$build/crc" gen
make -s -j2 -f cortexm/Makefile TARGET="$t" BUILD="$build/skip" GEN="$build/gen" FX_DEFS=-DFXQ_SKIP_CRC \
  "$build/skip/$t/gen.elf" >"$build/skip.log" 2>&1 || { tail -20 "$build/skip.log"; exit 1; }
for v in crc skip; do
  tgt_gen "$t" "$build/$v" "$build/$v/$t/gen.elf" semihost "$host" >/dev/null || { echo "$v: generation failed" >&2; exit 1; }
done
a=$(sed -n 's/^gen instructions: boot check \([0-9]*\) .*/\1/p' "$build/crc/$t/gen.txt")
b=$(sed -n 's/^gen instructions: boot check \([0-9]*\) .*/\1/p' "$build/skip/$t/gen.txt")
n=$(sed -n 's/^gen instructions: boot check [0-9]* (fxq_model_parse of \([0-9]*\) bytes.*/\1/p' "$build/crc/$t/gen.txt")
grep -h '^gen instructions: boot check' "$build/crc/$t/gen.txt" "$build/skip/$t/gen.txt" | sed "s/^/$t /"
grep -h '^gen checksum' "$build/crc/$t/gen.txt" "$build/skip/$t/gen.txt" | sed "s/^/$t /"
awk -v a="$a" -v b="$b" -v n="$n" 'BEGIN {printf "CRC-32 at boot: %d instructions (%.2f a byte of the %d-byte image)\n", a - b, (a - b) / n, n}'
