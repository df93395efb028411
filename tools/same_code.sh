#!/bin/sh
# same_code.sh REV [FILE...] — compile each fixed/ or arch/ unit as it is at git revision REV
# and as it is in the working tree, for the Cortex-M4F and Cortex-M55 rows of
# cortexm/targets.tsv (arm-none-eabi-gcc -O2) and the host's cc -O2, and compare the
# disassembled instructions (addresses dropped).  A source change meant to change no
# integer (explicit casts, (void) parameters) must print "same" for every unit.  The
# headers are the working tree's for both (-Ifixed -Iarch).  Prints "same|DIFFERENT TARGET FILE".
rev=${1:?usage: same_code.sh REV [FILE...]}; shift
[ $# -eq 0 ] && set -- fixed/*.c arch/*.c
tmp=$(mktemp -d /tmp/mola_same_code.XXXXXX)
trap 'rm -rf "$tmp"' EXIT INT TERM
ndiff=0
dis() { # dis OBJDUMP OBJ -> instructions without addresses
  "$1" -d "$2" | grep -E '^ +[0-9a-f]+:' | cut -f2-
}
for f in "$@"; do
  git show "$rev:$f" >"$tmp/old.c" 2>/dev/null || { echo "new $f"; continue; }
  for t in m4f m55 host; do
    case $t in
      m4f)  cc="arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16"; od=arm-none-eabi-objdump ;;
      m55)  cc="arm-none-eabi-gcc -mcpu=cortex-m55+nomve.fp -mthumb -mfloat-abi=hard -DFX_TARGET_MVE=1"; od=arm-none-eabi-objdump ;;
      host) cc="${CC:-cc}"; od=objdump ;;
    esac
    command -v ${cc%% *} >/dev/null 2>&1 || continue
    $cc -std=c99 -O2 -Ifixed -Iarch -I"$(dirname "$f")" -c "$tmp/old.c" -o "$tmp/old.o" 2>/dev/null &&
      $cc -std=c99 -O2 -Ifixed -Iarch -c "$f" -o "$tmp/new.o" 2>/dev/null || { echo "FAIL-compile $t $f"; ndiff=$((ndiff + 1)); continue; }
    if [ "$(dis $od "$tmp/old.o")" = "$(dis $od "$tmp/new.o")" ]; then echo "same $t $f"
    else echo "DIFFERENT $t $f"; ndiff=$((ndiff + 1)); fi
  done
done
[ $ndiff -eq 0 ]
