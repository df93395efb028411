#!/bin/sh
# kernel_cost.sh [TBUILD [TBUILD_REF]] — the cost tables of doc/fixed-point-measured.md "Cost", per core,
# the fast kernels against the _ref ones, from the reports `make targets` leaves
# (cortexm/targets.sh; TBUILD default build/targets; qemu -icount shift=0: instruction counts,
# not cycles of real silicon).  Reproduce the tables with
#   make -j2 && make targets && sh tools/kernel_cost.sh
#   and, for the _ref column of the second table, the targets with the _ref kernels everywhere
#   (cortexm/Makefile reads MOLA_KERNELS from the environment; the checksums stay the host's):
#   MOLA_KERNELS=ref sh cortexm/targets.sh build/targets-ref build/mola
#  1. each s16 kernel at the bundled model's shapes: TBUILD/CORE/fuzz.txt, the "bench" lines of
#     cortexm/fuzz_main.c ("_ref / fast" instructions per MAC or per element);
#  2. a conditional denoiser call, a decoder pass (instructions per MAC) and a 10-step guided
#     generation: TBUILD/CORE/gen.txt (cortexm/gen_main.c) for the fast kernels and, when it is
#     there, TBUILD_REF/CORE/gen.txt (default TBUILD-ref) for the _ref ones.
# A core without a report prints "—".  Cores: M0+ (portable C), M4F, M7, M33 (DSP), M55 (Helium).
set -eu
cm=${1:-build/targets}
ref=${2:-$cm-ref}
cores="m0plus m4f m7 m33 m55"
[ -f "$cm/m4f/fuzz.txt" ] || { echo "kernel_cost.sh: no $cm/m4f/fuzz.txt: run make targets first (cortexm/targets.sh)" >&2; exit 2; }
name() { case $1 in m0plus) echo "M0+";; m4f) echo "M4F";; m7) echo "M7";; m33) echo "M33";; m55) echo "M55";; esac; }

head="| kernel (shape) |"; rule="|---|"
for c in $cores; do head="$head $(name $c) \`_ref\` / fast |"; rule="$rule---|"; done
echo "$head"; echo "$rule"
sed -n 's/^bench \(.*\): fast .*instructions\/\(.*\)$/\1|\2/p' "$cm/m4f/fuzz.txt" | while IFS='|' read -r k unit; do
  line="| \`${k%% (*}\` (${k#* (} per $unit |"
  for c in $cores; do
    r=$( (grep -F "bench $k: " "$cm/$c/fuzz.txt" 2>/dev/null || true) | sed -n 's/.*: fast \([0-9.]*\), ref \([0-9.]*\) .*/\2 \/ \1/p')
    line="$line ${r:-—} |"
  done
  echo "$line"
done
echo
head="| per MAC |"; rule="|---|"
for c in $cores; do head="$head $(name $c) \`_ref\` / fast |"; rule="$rule---|"; done
echo "$head"; echo "$rule"
for what in "denoiser call" "decoder"; do
  line="| $what |"
  for c in $cores; do
    f=$(sed -n "s/^gen instructions: $what [0-9]*, [0-9]* MACs, \([0-9.]*\) instructions\/MAC$/\1/p" "$cm/$c/gen.txt" 2>/dev/null || true)
    r=$(sed -n "s/^gen instructions: $what [0-9]*, [0-9]* MACs, \([0-9.]*\) instructions\/MAC$/\1/p" "$ref/$c/gen.txt" 2>/dev/null || true)
    line="$line ${r:-—} / ${f:-—} |"
  done
  echo "$line"
done
line="| 10-step guided generation, G instructions |"
for c in $cores; do
  f=$( (sed -n 's/^gen instructions: generation \([0-9]*\) .*/\1/p' "$cm/$c/gen.txt" 2>/dev/null || true) | awk '{printf "%.3f", $1 / 1e9}')
  r=$( (sed -n 's/^gen instructions: generation \([0-9]*\) .*/\1/p' "$ref/$c/gen.txt" 2>/dev/null || true) | awk '{printf "%.3f", $1 / 1e9}')
  line="$line ${r:-—} / ${f:-—} |"
done
echo "$line"
