#!/bin/sh
# bench/x86_icount.sh [BUILD] — instructions per generation of the integer engine at each x86
# SIMD level against the float reference (`make bench-x86-icount`; doc/performance.md
# "Integer engine against the float reference"; no wall clock: counts do not depend on load).
#
# The generation: caption "a person walks forward then turns left", seed 7, 196 frames,
# STEPS (default 50) guided DDIM steps, both engines from the float model's text embedding.
#   - float (models/mola-small.safetensors) and the integer engine (models/mola-small.q8) at
#     levels 0 (portable C) and 1 (AVX2): the whole `mola generate` under callgrind;
#   - level 2 (AVX-512 VNNI): valgrind 3.19 decodes no AVX-512 and perf has no instruction
#     counter on this virtual machine, so bench/x86_icount.c single-steps (ptrace) its regions:
#     one guided denoiser call and one decode, at level 2 and (callgrind) at level 1; the
#     generation at level 2 = the one at level 1 - STEPS x (guided call at 1 - at 2)
#     - (decode at 1 - at 2) (everything else runs the same code at both levels).  Its
#     "linear" region is counted both ways at level 1 as the check of the two counters.
# Level 0 takes some 10 minutes under callgrind and the level-2 stepping some 20 (a step is a
# context switch): BENCH_SKIP_L0=1 leaves level 0 out.  Prints a markdown table.
set -eu
build=${1:-build}
mola=$build/mola
ic=$build/bench_x86_icount
steps=${STEPS:-50}
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 LC_ALL=C
unset MOLA_X86_LEVEL
for f in "$mola" "$ic"; do [ -x "$f" ] || { echo "bench/x86_icount.sh: $f: not built (make bench-x86-icount)" >&2; exit 2; }; done
command -v valgrind >/dev/null || { echo "bench/x86_icount.sh: needs valgrind (apt-get install valgrind)" >&2; exit 2; }
work=$(mktemp -d "${TMPDIR:-/tmp}/mola_x86ic.XXXXXX")
trap 'rm -rf "$work"' EXIT INT TERM

cap="a person walks forward then turns left"
"$mola" --quiet generate --model models/mola-small.safetensors --text "$cap" --seed 7 --length 196 --steps 1 \
  --out "$work/emb" >/dev/null
emb=$work/emb/text_emb.npy
top=$("$mola" info models/mola-small.q8 | sed -n 's/^integer kernels: x86-64 level \([0-9]\).*/\1/p')

cg() { # cg OUT CMD...: callgrind's total instruction count of CMD
  out=$1
  shift
  valgrind --tool=callgrind --callgrind-out-file="$work/$out.cg" "$@" >"$work/$out.log" 2>&1 || { cat "$work/$out.log" >&2; exit 1; }
  sed -n 's/.*Collected : \([0-9]*\).*/\1/p' "$work/$out.log"
}
gen_args="--text-emb $emb --seed 7 --length 196 --steps $steps"
float=$(cg float "$mola" --quiet generate --model models/mola-small.safetensors $gen_args --out "$work/gf")
l1=$(MOLA_X86_LEVEL=1 cg l1 "$mola" --quiet generate --model models/mola-small.q8 $gen_args --out "$work/g1" --raw-out)
l0=""
[ "${BENCH_SKIP_L0:-0}" = 1 ] || l0=$(MOLA_X86_LEVEL=0 cg l0 "$mola" --quiet generate --model models/mola-small.q8 $gen_args --out "$work/g0" --raw-out)

# regions at level 1 (callgrind) and level 2 (single steps)
region_cg() { # region_cg LEVEL NAME
  valgrind --tool=callgrind --callgrind-out-file="$work/r$1$2.cg" --collect-atstart=no \
    --toggle-collect="icount_region_$2" "$ic" models/mola-small.q8 "$emb" "$1" >"$work/r$1$2.log" 2>&1
  sed -n 's/.*Collected : \([0-9]*\).*/\1/p' "$work/r$1$2.log"
}
lin1=$(region_cg 1 linear)
den1=$(region_cg 1 denoise)
dec1=$(region_cg 1 decode)
lin1s=""; den2=""; dec2=""; lin2=""
if [ "${top:-0}" -ge 2 ]; then
  "$ic" models/mola-small.q8 "$emb" 1 --trace linear >"$work/t1.txt"
  lin1s=$(sed -n 's/^region linear instructions //p' "$work/t1.txt")
  "$ic" models/mola-small.q8 "$emb" 2 --trace >"$work/t2.txt"
  lin2=$(sed -n 's/^region linear instructions //p' "$work/t2.txt")
  den2=$(sed -n 's/^region denoise instructions //p' "$work/t2.txt")
  dec2=$(sed -n 's/^region decode instructions //p' "$work/t2.txt")
fi

g() { echo "$1" | awk '{ printf "%.3f", $1 / 1e9 }'; }
m() { echo "$1" | awk '{ printf "%.2f", $1 / 1e6 }'; }
cpu=$(lscpu 2>/dev/null | sed -n 's/^Model name: *//p' | head -1)
echo "# Instructions of one $steps-step generation: integer engine (x86 levels) against the float reference"
echo
echo "Written by \`bench/x86_icount.sh\` ($(date -u +%Y-%m-%d), ${cpu:-unknown CPU}; valgrind $(valgrind --version | sed 's/valgrind-//'))."
echo
echo "| engine | how counted | instructions per generation | / float |"
echo "|---|---|---:|---:|"
echo "| float reference (models/mola-small.safetensors, OpenBLAS 1 thread) | callgrind, whole mola generate | $(g "$float") G | 1.00 |"
[ -n "$l0" ] && echo "| integer, level 0 (portable C) | callgrind, whole mola generate | $(g "$l0") G | $(echo "$l0 $float" | awk '{ printf "%.2f", $1 / $2 }') |"
echo "| integer, level 1 (AVX2) | callgrind, whole mola generate | $(g "$l1") G | $(echo "$l1 $float" | awk '{ printf "%.2f", $1 / $2 }') |"
if [ -n "$den2" ]; then
  l2=$(echo "$l1 $steps $den1 $den2 $dec1 $dec2" | awk '{ printf "%.0f", $1 - $2 * ($3 - $4) - ($5 - $6) }')
  echo "| integer, level 2 (AVX-512 VNNI) | level 1 - $steps x (guided call 1 - 2) - (decode 1 - 2), regions single-stepped | $(g "$l2") G | $(echo "$l2 $float" | awk '{ printf "%.2f", $1 / $2 }') |"
fi
echo
echo "| region (bench/x86_icount.c) | level 1, callgrind | level 1, single steps | level 2, single steps |"
echo "|---|---:|---:|---:|"
echo "| one linear_s16 (51 x 128 -> 512, block 0's ff_in) | $(m "$lin1") M | ${lin1s:+$(m "$lin1s") M} | ${lin2:+$(m "$lin2") M} |"
echo "| one guided denoiser call (2 passes + guidance) | $(m "$den1") M | | ${den2:+$(m "$den2") M} |"
echo "| one decode (latent (16, 49) -> motion (196, 264)) | $(m "$dec1") M | | ${dec2:+$(m "$dec2") M} |"
