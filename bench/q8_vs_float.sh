#!/bin/sh
# bench/q8_vs_float.sh [BUILD] — host wall time of the integer engine against the float
# reference on the same generation: `mola generate` on models/mola-small.q8 (the integer
# engine, fixed/ with the x86 SIMD kernels) against models/mola-small.safetensors (ref/,
# OpenBLAS), caption "a person walks forward then turns left", seed 7, 196 frames, 50 guided
# DDIM steps at the model's guidance, both from the same text embedding (the float model's,
# written once before timing: a .q8 carries no text encoder).
#
# Method (doc/performance.md "Integer engine against the float reference"): one untimed warm-up
# of each, then BENCH_PAIRS (default 7) alternating pairs A B (A = float, B = integer), each run's
# wall time from date +%s%N around the process, the ratio B / A per pair, and the median of the
# per-pair ratios (robust to a slow moment hitting one run).  The 1-minute load average is
# printed at the start and at the end; with a start load >= 1.5 the script refuses to run
# (exit 3), or with BENCH_FORCE=1 runs and marks the table INVALID.  OpenBLAS threads:
# BENCH_THREADS (default 1; the integer engine is single-threaded).  MOLA_X86_LEVEL is passed
# through (unset: the CPU's highest level).  Prints a markdown table on stdout; nothing is
# written to the tree (doc/performance.md carries the table of a quiet run, pasted).
set -eu
build=${1:-build}
mola=$build/mola
pairs=${BENCH_PAIRS:-7}
threads=${BENCH_THREADS:-1}
export OPENBLAS_NUM_THREADS=$threads OMP_NUM_THREADS=$threads LC_ALL=C
[ -x "$mola" ] || { echo "bench/q8_vs_float.sh: $mola: not built (make)" >&2; exit 2; }
work=$(mktemp -d "${TMPDIR:-/tmp}/mola_q8bench.XXXXXX")
trap 'rm -rf "$work"' EXIT INT TERM

load() { cut -d' ' -f1 /proc/loadavg; }
load0=$(load)
valid=yes
if awk -v l="$load0" 'BEGIN { exit !(l >= 1.5) }'; then
  if [ "${BENCH_FORCE:-0}" != 1 ]; then
    echo "bench/q8_vs_float.sh: load average $load0 >= 1.5: the machine is not quiet; not measuring (BENCH_FORCE=1 runs and marks the table INVALID)" >&2
    exit 3
  fi
  valid=no
fi

cap="a person walks forward then turns left"
common="--seed 7 --length 196 --steps 50"
"$mola" --quiet generate --model models/mola-small.safetensors --text "$cap" --seed 7 --length 196 --steps 1 \
  --out "$work/emb" >/dev/null
emb=$work/emb/text_emb.npy
run_float() { "$mola" --quiet generate --model models/mola-small.safetensors --text-emb "$emb" $common --out "$work/f" >/dev/null; }
run_int() { "$mola" --quiet generate --model models/mola-small.q8 --text-emb "$emb" $common --out "$work/q" >/dev/null; }
now() { date +%s%N; }
timed() { # timed FUNCTION: wall seconds of one run
  t0=$(now)
  "$1"
  t1=$(now)
  echo "$t0 $t1" | awk '{ printf "%.4f", ($2 - $1) / 1e9 }'
}

run_float
run_int # warm-up: page cache, model files, CPU frequency
rows=""
ratios=""
i=1
while [ "$i" -le "$pairs" ]; do
  a=$(timed run_float)
  b=$(timed run_int)
  r=$(echo "$a $b" | awk '{ printf "%.3f", $2 / $1 }')
  rows="$rows| $i | $a | $b | $r |
"
  ratios="$ratios $r"
  i=$((i + 1))
done
load1=$(load)
median=$(echo "$ratios" | tr ' ' '\n' | sed '/^$/d' | sort -g | awk '{ v[NR] = $1 } END { if (NR % 2) print v[(NR + 1) / 2]; else printf "%.3f", (v[NR / 2] + v[NR / 2 + 1]) / 2 }')
level=$("$mola" info models/mola-small.q8 | sed -n 's/^integer kernels: //p')
cpu=$(lscpu 2>/dev/null | sed -n 's/^Model name: *//p' | head -1)

echo "# Integer engine (.q8) against the float reference: mola generate, 50 guided steps"
echo
echo "Written by \`bench/q8_vs_float.sh\` ($(date -u +%Y-%m-%d)); the committed copy is in doc/performance.md."
echo
echo "- Machine: ${cpu:-unknown}, $(getconf _NPROCESSORS_ONLN) cores; load average (1 min) $load0 at the start, $load1 at the end"
[ "$valid" = yes ] || echo "- **INVALID**: the start load $load0 was >= 1.5 (BENCH_FORCE=1); do not use these figures"
echo "- Integer kernels: ${level:-not the x86 kernels}${MOLA_X86_LEVEL:+ (MOLA_X86_LEVEL=$MOLA_X86_LEVEL)}; OpenBLAS threads $threads"
echo "- Generation: \"$cap\", seed 7, 196 frames, 50 steps, the model's guidance; both engines from the same text embedding"
echo "- $pairs alternating pairs after one warm-up of each; ratio = integer / float per pair"
echo
echo "| pair | float (s) | integer (s) | integer / float |"
echo "|---:|---:|---:|---:|"
printf '%s' "$rows"
echo
echo "Median of the per-pair ratios: **${median}x** (the target: <= 1.5x)."
