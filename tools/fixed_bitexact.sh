#!/bin/sh
# fixed_bitexact.sh — the fixed-point kernels give identical integers with every host compiler
# and optimisation level: builds fixed/ and tests/test_fixed_kernels.c with gcc and clang at
# -O0 and -O2 (fixed/ with -mgeneral-regs-only), runs each against vectors/fixed/kernels/ and
# compares the output checksums (and those of `make cortexm`, when its reports exist).
# Prints one "ok NAME" / "FAIL NAME" line per build and a table row per platform.
out=${1:-build-bitexact}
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
    for f in fixed/*.c; do
      $cc -std=c99 $flags -Wall -Wextra -Wno-unused-parameter -pedantic -mgeneral-regs-only -Iarch -c "$f" \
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
  r="build-cortexm/$core/report.txt"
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
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
