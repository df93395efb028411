#!/bin/sh
# fixed_bitexact.sh — the fixed-point kernels and the whole pipeline give identical integers with every host compiler
# and optimisation level: builds fixed/ and tests/test_fixed_kernels.c with gcc and clang at
# -O0 and -O2 (fixed/ with -mgeneral-regs-only), runs each against vectors/fixed/kernels/ and
# compares the output checksums (and those of `make cortexm`, when its reports exist).
# Then the pipeline: cortexm/gen_main.c (a whole guided generation of the bundled model from
# its --emit-c arrays, 10 DDIM steps, seed 7) built for the host with the same compilers and
# options; its checksum of the integer latent and motion is compared with the host CLI's
# (`mola generate --model M.q8 --raw-out`, in GEN/host.txt) and with the three Cortex-M
# cores' (CMBUILD/CORE/gen.txt of `make cortexm`, when they exist).
# Prints one "ok NAME" / "FAIL NAME" line per build and a table row per platform.
#   tools/fixed_bitexact.sh [OUT [CMBUILD [MOLA]]]   (CMBUILD default build-cortexm, GEN = CMBUILD/gen,
#   written by cortexm/gen_data.sh with MOLA, default build/mola, when missing)
out=${1:-build-bitexact}
cm=${2:-build-cortexm}
mola=${3:-build/mola}
gen=$cm/gen
mkdir -p "$out"
pass=0; fail=0; rows=""
for cc in gcc clang; do
  command -v $cc >/dev/null 2>&1 || { echo "FAIL bitexact-$cc (not installed)"; fail=$((fail + 1)); continue; }
  opts="-O0 -O2"
  [ $cc = clang ] && opts="-O0 -O2 -O2_ubsan"   # clang's UBSan as a second sanitiser opinion
  for opt in $opts; do
    d="$out/$cc$opt"; mkdir -p "$d"
    flags=$opt; [ $opt = -O2_ubsan ] && flags="-O2 -fsanitize=undefined -fno-sanitize-recover=undefined"
    ok=1
    for f in fixed/*.c arch/*.c; do   # fixed/ needs arch/ (the layer lists, the shared generator)
      $cc -std=c99 $flags -Wall -Wextra -pedantic -mgeneral-regs-only -Iarch -c "$f" \
          -o "$d/$(basename "$f" .c).o" 2>"$d/build.log" || ok=0
    done
    [ $ok -eq 1 ] && $cc -std=c11 $flags -Iarch -Iref -Ifixed -Itests tests/test_fixed_kernels.c "$d"/*.o \
        -lcmocka -lm -o "$d/test_fixed_kernels" 2>>"$d/build.log" || ok=0
    if [ $ok -eq 1 ]; then
      line=$("$d/test_fixed_kernels" 2>/dev/null | grep '^fixed kernels:'); rc=$?
      "$d/test_fixed_kernels" >/dev/null 2>&1 || rc=1
    else
      cat "$d/build.log"; line=""; rc=1
    fi
    if [ $rc -eq 0 ] && [ -n "$line" ]; then echo "ok bitexact-$cc$opt: $line"; pass=$((pass + 1)); else echo "FAIL bitexact-$cc$opt: $line"; fail=$((fail + 1)); fi
    rows="$rows
x86-64 $cc $($cc -dumpversion) $opt|$(printf '%s' "$line" | sed -n 's/.*checksum //p')|$(printf '%s' "$line" | sed -n 's/fixed kernels: \([0-9]*\) passed, \([0-9]*\) failed.*/\1 \/ \2/p')"
  done
done
for core in m0plus m4f m7; do
  r="$cm/$core/report.txt"
  [ -f "$r" ] || continue
  line=$(grep '^fixed kernels:' "$r")
  rows="$rows
qemu $core (arm-none-eabi-gcc -O2)|$(printf '%s' "$line" | sed -n 's/.*checksum //p')|$(printf '%s' "$line" | sed -n 's/fixed kernels: \([0-9]*\) passed, \([0-9]*\) failed.*/\1 \/ \2/p')"
done
echo "| platform | checksum | passed / failed (vectors x fast/ref) |"
echo "|---|---|---|"
printf '%s\n' "$rows" | grep . | awk -F'|' '{printf "| %s | %s | %s |\n", $1, $2, $3}'
n=$(printf '%s\n' "$rows" | grep . | cut -d'|' -f2 | sort -u | grep -c .)
if [ "$n" -eq 1 ]; then echo "ok bitexact-all-identical"; pass=$((pass + 1)); else echo "FAIL bitexact-all-identical ($n different checksums)"; fail=$((fail + 1)); fi

# ---- the pipeline: a whole guided generation ----
if [ ! -f "$gen/gen_input.c" ] && [ -x "$mola" ]; then
  sh cortexm/gen_data.sh "$gen" "$mola" >"$out/gen_data.log" 2>&1 || { tail "$out/gen_data.log"; }
fi
if [ -f "$gen/gen_input.c" ] && [ -f "$gen/host.txt" ]; then
  host=$(sed -n 's/.* all \([0-9a-f]*\)$/\1/p' "$gen/host.txt")
  prow="mola generate --raw-out (host CLI, cc -O2)|$(sed -n 's/^host checksum latent \([0-9a-f]*\) motion \([0-9a-f]*\) all \([0-9a-f]*\)$/\1|\2|\3/p' "$gen/host.txt")"
  for cc in gcc clang; do
    command -v $cc >/dev/null 2>&1 || continue
    opts="-O0 -O2"
    [ $cc = clang ] && opts="-O0 -O2 -O2_ubsan"
    for opt in $opts; do
      d="$out/gen-$cc$opt"; mkdir -p "$d"
      flags=$opt; [ $opt = -O2_ubsan ] && flags="-O2 -fsanitize=undefined -fno-sanitize-recover=undefined"
      ok=1
      $cc -std=c99 $flags -Wall -Wextra -Wno-unused-parameter -mgeneral-regs-only -Iarch -Ifixed -Icortexm -I"$gen" \
          cortexm/gen_main.c cortexm/plat_host.c cortexm/plat_print.c "$gen/gen_input.c" "$gen/mola_q8.c" fixed/*.c arch/*.c \
          -o "$d/gen" 2>"$d/build.log" || ok=0
      line=""
      [ $ok -eq 1 ] && line=$("$d/gen" 2>&1 | grep '^gen checksum')
      got=$(printf '%s' "$line" | sed -n 's/.* all \([0-9a-f]*\)$/\1/p')
      if [ $ok -eq 1 ] && [ "$got" = "$host" ]; then echo "ok bitexact-gen-$cc$opt: $line"; pass=$((pass + 1))
      else cat "$d/build.log"; echo "FAIL bitexact-gen-$cc$opt: '$line', host CLI $host"; fail=$((fail + 1)); fi
      prow="$prow
x86-64 $cc $($cc -dumpversion) $opt|$(printf '%s' "$line" | sed -n 's/^gen checksum latent \([0-9a-f]*\) motion \([0-9a-f]*\) all \([0-9a-f]*\)$/\1|\2|\3/p')"
    done
  done
  for core in m0plus m4f m7; do
    r="$cm/$core/gen.txt"
    [ -f "$r" ] || continue
    case $core in m0plus) b="mps2-an385, v6-M build on qemu's M3";; m4f) b=mps2-an386;; m7) b=mps2-an500;; esac
    prow="$prow
qemu $core ($b, arm-none-eabi-gcc $(arm-none-eabi-gcc -dumpversion 2>/dev/null) -O2)|$(sed -n 's/^gen checksum latent \([0-9a-f]*\) motion \([0-9a-f]*\) all \([0-9a-f]*\)$/\1|\2|\3/p' "$r")"
  done
  echo
  echo "Whole guided generation ($(sed -n 's/^gen input: //p' "$cm/m4f/gen.txt" 2>/dev/null || echo "cortexm/gen_data.sh")):"
  echo
  echo "| platform | FNV-1a latent z_0 | FNV-1a motion | FNV-1a both |"
  echo "|---|---|---|---|"
  printf '%s\n' "$prow" | grep . | awk -F'|' '{printf "| %s | %s | %s | %s |\n", $1, $2, $3, $4}'
  n=$(printf '%s\n' "$prow" | grep . | cut -d'|' -f4 | sort -u | grep -c .)
  if [ "$n" -eq 1 ] && [ -n "$host" ]; then echo "ok bitexact-gen-all-identical"; pass=$((pass + 1)); else echo "FAIL bitexact-gen-all-identical ($n different checksums)"; fail=$((fail + 1)); fi
else
  echo "FAIL bitexact-gen: no $gen/gen_input.c (run make cortexm, or give MOLA)"; fail=$((fail + 1))
fi
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
