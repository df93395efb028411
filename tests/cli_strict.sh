#!/bin/sh
# cli_strict.sh BUILD — fixed/ and arch/ compile without a warning under
#   -std=c99 -pedantic -Wall -Wextra -Wconversion -Wsign-conversion
# (doc/porting.md "Build flags") with every compiler the machine has of: arm-none-eabi-gcc
# (Cortex-M4, and Cortex-M55 with Helium as cortexm/targets.tsv's m55 row, where
# fixed/kernels_mve.c is not an empty unit), clang for Arm (thumbv7em-none-eabi and
# thumbv8.1m.main-none-eabi, newlib's headers) and the host's cc.
# The files of CLEAN must give none; the others (the kernels, still to be cleaned) are
# counted and listed as a comment, so the list only grows.  First a file with an int to
# size_t conversion must warn under the same flags: the flags are in effect.
# Prints "ok NAME" / "FAIL NAME" lines.
build=${1:-build}
CLEAN="arch/mola_arch.c arch/mola_text.c fixed/model.c fixed/sampler.c fixed/motion.c fixed/edit_sample.c fixed/vae.c fixed/dit.c fixed/edit.c
  fixed/fx_vectors.c fixed/kernels_attn.c fixed/kernels_bf.c fixed/kernels_elem.c fixed/kernels_math.c fixed/kernels_s16.c
  fixed/kernels_sched.c fixed/kernels_dsp.c fixed/kernels_mve.c fixed/kernels_x86.c fixed/textenc.c fixed/kernels_gru.c"
CLEAN=$(echo $CLEAN) # one space between names, for the case match below
STRICT="-std=c99 -pedantic -Wall -Wextra -Wconversion -Wsign-conversion -O2 -fsyntax-only -Iarch -Ifixed"
tmp=$(mktemp -d /tmp/mola_cli_strict.XXXXXX)
trap 'rm -rf "$tmp"' EXIT INT TERM

ccs=""
command -v arm-none-eabi-gcc >/dev/null 2>&1 && ccs="$ccs arm-gcc arm-gcc-m55"
[ -d /usr/lib/arm-none-eabi/include ] && command -v clang >/dev/null 2>&1 && ccs="$ccs arm-clang arm-clang-m55"
command -v "${CC:-cc}" >/dev/null 2>&1 && ccs="$ccs host-cc"
compile() { # compile COMPILER FILE -> warnings on stdout
  case $1 in
    arm-gcc)   arm-none-eabi-gcc $STRICT -mcpu=cortex-m4 -mthumb "$2" 2>&1 ;;
    arm-clang) clang --target=thumbv7em-none-eabi -mcpu=cortex-m4 $STRICT -isystem /usr/lib/arm-none-eabi/include "$2" 2>&1 ;;
    arm-gcc-m55) arm-none-eabi-gcc $STRICT -mcpu=cortex-m55+nomve.fp -mthumb -mfloat-abi=hard -DFX_TARGET_MVE=1 "$2" 2>&1 ;;
    arm-clang-m55) clang --target=thumbv8.1m.main-none-eabi -mcpu=cortex-m55 -mfloat-abi=hard -DFX_TARGET_MVE=1 $STRICT \
                     -isystem /usr/lib/arm-none-eabi/include "$2" 2>&1 ;;
    host-cc)   ${CC:-cc} $STRICT "$2" 2>&1 ;;
  esac | grep 'warning:\|error:'
}
printf '#include <stddef.h>\nsize_t f(int n, size_t m) { return m * n; }\n' >"$tmp/bad.c"
for c in $ccs; do
  if [ -n "$(compile $c "$tmp/bad.c")" ]; then ok_flags="$ok_flags $c"; else echo "FAIL strict-flags-$c: an int to size_t conversion gave no warning"; fi
done
[ -n "$ok_flags" ] && echo "ok strict-flags-warn ($ok_flags: an int to size_t conversion warns)"

for c in $ccs; do
  n=0; out=""
  for f in $CLEAN; do
    w=$(compile $c "$f")
    [ -n "$w" ] && { out="$out$w
"; n=$((n + $(printf '%s\n' "$w" | grep -c .))); }
  done
  if [ $n -eq 0 ]; then
    echo "ok strict-$c ($(echo $CLEAN | wc -w) files: 0 warnings)"
  else
    printf '%s' "$out" | head -20 | sed 's/^/# /'; echo "FAIL strict-$c: $n warnings in $CLEAN"
  fi
  rest=""; nr=0
  for f in arch/*.c fixed/*.c; do
    case " $CLEAN " in *" $f "*) continue ;; esac
    k=$(compile $c "$f" | grep -c .)
    [ "$k" -gt 0 ] && { rest="$rest $f:$k"; nr=$((nr + k)); }
  done
  [ -n "$rest" ] && echo "# strict-$c: $nr warnings left in the files not yet clean:$rest"
done
exit 0
