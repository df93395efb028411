#!/bin/sh
# fixed_cost.sh [CMBUILD [MOLA [REPS]]] — the cost of the integer engine ("Cost"),
# as the markdown tables of doc/fixed-point-measured.md "Cost of the pipeline".
#  1. Instructions per multiply-accumulate on the Cortex-M cores: from the reports of the
#     whole-generation program (CMBUILD/CORE/gen.txt, written by `make cortexm` /
#     cortexm/run.sh; qemu -icount shift=0, instructions counted with SysTick (cortexm/targets.tsv),
#     cortexm/gen_main.c): one conditional denoiser call (L = 50, the first DDIM timestep)
#     and one decoder pass, each divided by its MAC count from the model's sizes, and the
#     whole 10-step guided generation.
#  2. Host wall time of integer against float generation: `mola generate` of the bundled
#     model (models/mola-small.safetensors, float ref/, OpenBLAS with one thread) and of its
#     .q8 (CMBUILD/gen/mola-small.q8, fixed/), the same text embedding, seed 7, 196 frames,
#     10 and 50 DDIM steps; the median of REPS (default 5) runs each, in seconds, with the
#     load average at the start (the machine is shared).
set -eu
cm=${1:-build-cortexm}
mola=${2:-build/mola}
reps=${3:-5}
model=models/mola-small.safetensors
for core in m0plus m4f m7; do
  [ -f "$cm/$core/gen.txt" ] || { echo "no $cm/$core/gen.txt: run make cortexm (cortexm/run.sh $cm $mola) first" >&2; exit 2; }
done
[ -f "$cm/gen/mola-small.q8" ] || { echo "no $cm/gen/mola-small.q8 (cortexm/gen_data.sh)" >&2; exit 2; }
echo "| core (qemu board) | denoiser call: instructions / MACs | instructions per MAC | decoder: instructions / MACs | instructions per MAC | 10-step guided generation, instructions |"
echo "|---|---|---:|---|---:|---:|"
for core in m0plus m4f m7; do
  case $core in m0plus) b="M0+ (v6-M build, mps2-an385)";; m4f) b="M4F (mps2-an386)";; m7) b="M7 (mps2-an500)";; esac
  r="$cm/$core/gen.txt"
  d=$(sed -n 's/^gen instructions: denoiser call \([0-9]*\), \([0-9]*\) MACs, \([0-9.]*\) instructions\/MAC$/\1 \/ \2|\3/p' "$r")
  v=$(sed -n 's/^gen instructions: decoder \([0-9]*\), \([0-9]*\) MACs, \([0-9.]*\) instructions\/MAC$/\1 \/ \2|\3/p' "$r")
  g=$(sed -n 's/^gen instructions: generation \([0-9]*\) .*/\1/p' "$r")
  echo "| $b | $(echo "$d" | cut -d'|' -f1) | $(echo "$d" | cut -d'|' -f2) | $(echo "$v" | cut -d'|' -f1) | $(echo "$v" | cut -d'|' -f2) | $g |"
done
echo
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
tmp=$(mktemp -d /tmp/mola_cost.XXXXXX)
trap 'rm -rf "$tmp"' EXIT INT TERM
emb=$cm/gen/text_emb.npy
now() { date +%s.%N; }
median() { sort -n | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}'; }
echo "Host ($(uname -m), load average $(cut -d' ' -f1 /proc/loadavg) at the start), median of $reps runs:"
echo
echo "| DDIM steps | float ref/ (s) | integer fixed/ (s) | integer / float |"
echo "|---:|---:|---:|---:|"
for steps in 10 50; do
  : >"$tmp/f"; : >"$tmp/q"
  i=0
  while [ $i -lt "$reps" ]; do
    a=$(now)
    "$mola" --quiet generate --model "$model" --text-emb "$emb" --seed 7 --length 196 --steps $steps --out "$tmp/gf" >/dev/null
    b=$(now)
    "$mola" --quiet generate --model "$cm/gen/mola-small.q8" --text-emb "$emb" --seed 7 --length 196 --steps $steps \
      --out "$tmp/gq" >/dev/null
    c=$(now)
    echo "$b - $a" | bc >>"$tmp/f"
    echo "$c - $b" | bc >>"$tmp/q"
    i=$((i + 1))
  done
  tf=$(median <"$tmp/f"); tq=$(median <"$tmp/q")
  echo "| $steps | $(printf '%.3f' "$tf") | $(printf '%.3f' "$tq") | $(echo "$tq $tf" | awk '{printf "%.2f", $1 / $2}') |"
done
