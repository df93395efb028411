#!/bin/sh
# conform.sh [BUILD [MOLA]] — `make conform-cortexm`: link the fixed vectors of the golden suite
# (emitted as C sources by tools/fixed_vectors_to_c.py, SHA-256 checked) with fixed/ for
# Cortex-M0+, M4F and M7, run them under qemu-system-arm and print the device's report
# (the format of `mola conform`); with MOLA (the host CLI) also check that each core's
# lines are exactly the host's `mola conform --engine fixed --filter fixed.kernel.` lines.
# Then the pipeline-stage vectors (fixed.pipeline.*) the same way on the mps2 boards
# (cortexm/conform_pipeline.c, tools/fixed_pipeline_to_c.py).
# Prints "ok NAME" / "FAIL NAME" per core, then "N passed, N failed".
build=${1:-build-conform-cortexm}
mola=${2:-}
pass=0; fail=0
ok()  { echo "ok $1"; pass=$((pass + 1)); }
bad() { echo "FAIL $1"; fail=$((fail + 1)); }
for tool in arm-none-eabi-gcc qemu-system-arm; do
  command -v $tool >/dev/null 2>&1 || { echo "FAIL conform-cortexm: $tool missing (sh tools/deps.sh cortexm)"; echo "0 passed, 1 failed"; exit 1; }
done
mkdir -p "$build"
# run_suite NAME FILTER PROGRAM TIMEOUT BOARDS: build PROGRAM.elf for each core, run it under
# qemu on the core's board (BOARDS: the name prefix of the board_* variables), check its report
# against the host CLI's `mola conform --engine fixed --filter FILTER` lines (when MOLA is given)
suite() {
  name=$1 filter=$2 prog=$3 limit=$4 boards=$5
  hostf=""
  if [ -n "$mola" ] && [ -x "$mola" ]; then
    hostf="$build/host_$prog.txt"
    "$mola" conform --engine fixed --filter "$filter" vectors | grep -v 'passed, ' | sort >"$hostf"
  fi
  for core in m0plus m4f m7; do
    if ! make -s -f cortexm/Makefile CORE=$core BUILD="$build" "$build/$core/$prog.elf" >"$build/$core.$prog.build.log" 2>&1; then
      cat "$build/$core.$prog.build.log"; bad "$name-$core (build)"; continue
    fi
    eval board=\$${boards}_$core
    t0=$(date +%s)
    timeout "$limit" qemu-system-arm $board -nographic -monitor none -serial none \
      -semihosting-config enable=on,target=native -kernel "$build/$core/$prog.elf" </dev/null \
      >"$build/$core/$prog.txt" 2>/dev/null; rc=$?
    t1=$(date +%s)
    cat "$build/$core/$prog.txt"
    summary=$(tail -n 1 "$build/$core/$prog.txt")
    same=""
    if [ -n "$hostf" ]; then
      if grep -v 'passed, ' "$build/$core/$prog.txt" | sort | cmp -s - "$hostf"; then same=", lines identical to the host's"
      else same=", lines DIFFER from the host's"; rc=1; fi
    fi
    if [ $rc -eq 0 ] && printf '%s\n' "$summary" | grep -q ' passed, 0 failed$'; then
      ok "$name-$core: $summary ($((t1 - t0)) s$same)"
    else
      bad "$name-$core (qemu status $rc): $summary$same"
    fi
  done
}
board_m0plus="-M lm3s6965evb -cpu cortex-m0"
board_m4f="-M mps2-an386"
board_m7="-M mps2-an500"
suite conform-cortexm fixed.kernel. conform 300 board
# The pipeline-stage vectors (fixed.pipeline.*: the small model's decode, encode, denoiser calls,
# DDIM, generation, recover_from_ric, editing gradient; cortexm/conform_pipeline.c) need 383 KB
# of flash for the model: the mps2 boards (M0+ v6-M build on mps2-an385's M3, as make cortexm).
pboard_m0plus="-M mps2-an385"
pboard_m4f="-M mps2-an386"
pboard_m7="-M mps2-an500"
suite conform-cortexm-pipeline fixed.pipeline. conform_pipeline 600 pboard
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
