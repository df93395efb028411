#!/bin/sh
# board.sh [BUILD [MOLA [NAME...]]] — `make board-check`: the whole-generation program built
# for a bare board (cortexm/Makefile gen_board.elf: the row's column board, a UART driver of
# cortexm/platform.h instead of semihosting) on every target of cortexm/targets.tsv that has a
# board channel and whose tools this machine has (or the NAMEs given).  Each image is checked
# to contain no semihosting call (Arm BKPT 0xab, the RISC-V slli/ebreak/srai sequence: a board
# without a debugger would stop there), then run under qemu on the row's gboard with semihosting off and the
# serial port as its only output (-serial file:..., -no-reboot: the program ends with a system
# reset or the virt test finisher), and its checksum compared with the host CLI's (MOLA,
# default build/mola; cortexm/gen_data.sh, GEN_STEPS DDIM steps, default 10; with
# GEN_REUSE=1 the inputs already in BUILD/gen are used).
# Prints the generation's instruction lines, then "ok board-NAME: ... checksum H = host's" or
# "FAIL board-NAME: why" per target, then "N passed, N failed".
build=${1:-build-targets}
mola=${2:-build/mola}
[ $# -ge 2 ] && shift 2 || shift $#
pass=0; fail=0
ok()  { echo "ok $1"; pass=$((pass + 1)); }
bad() { echo "FAIL $1"; fail=$((fail + 1)); }
. cortexm/lib_targets.sh
if [ $# -gt 0 ]; then names=$*; else
  names=""
  for n in $(sh cortexm/target.sh --names); do [ -n "$(tgt $n board)" ] && names="$names $n"; done
fi
[ -x "$mola" ] || { bad "board: no host CLI $mola (make first)"; echo "$pass passed, $fail failed"; exit 1; }
GEN=$build/gen
export GEN
mkdir -p "$build"
if [ "${GEN_REUSE:-0}" = 1 ] && [ -f "$GEN/host.txt" ] && [ -f "$GEN/gen_input.c" ]; then :
elif ! sh cortexm/gen_data.sh "$GEN" "$mola" >"$build/gen.log" 2>&1; then
  sed 's/^/# /' "$build/gen.log" | tail -20; bad "board: cortexm/gen_data.sh failed"; echo "$pass passed, $fail failed"; exit 1
fi
host=$(sed -n 's/.* all \([0-9a-f]*\)$/\1/p' "$GEN/host.txt")
for n in $names; do
  ch=$(tgt $n board) || { bad "board-$n: not a row of cortexm/targets.tsv"; continue; }
  [ -n "$ch" ] || { bad "board-$n: the row has no board channel (column board)"; continue; }
  miss=$(tgt_missing $n)
  [ -z "$miss" ] || { echo "# board-$n skipped: no $miss (sh tools/deps.sh targets)"; continue; }
  tgt_build $n "$build" gen_board || { bad "board-$n: the build failed ($build/$n.build.log)"; continue; }
  elf=$build/$n/gen_board.elf
  # a semihosting call: Arm's BKPT 0xab, RISC-V's "slli zero, zero, 0x1f; ebreak; srai ..."
  # (a lone ebreak / udf is a compiler-inserted trap of an undefined path, not a call)
  semi=$("$(tgt $n cross)objdump" -d "$elf" | awk -F'\t' '($3 == "bkpt" && $4 ~ /^0x0*ab/) || ($3 ~ /^slli?$/ && $4 ~ /^zero,zero,0x1f/)' | head -3)
  if [ -n "$semi" ]; then bad "board-$n: the image still has semihosting calls: $semi"; continue; fi
  if tgt_gen $n "$build" "$elf" "$ch" "$host"; then
    ok "board-$n: serial port only ($ch, no semihosting call in the image), $GEN_SECS s, checksum $GEN_SUM = host's"
  else
    bad "board-$n (qemu status $GEN_RC): checksum '$GEN_SUM', host's $host"
  fi
done
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
