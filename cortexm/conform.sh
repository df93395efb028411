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
host=""
if [ -n "$mola" ] && [ -x "$mola" ]; then
  host="$build/host.txt"
  "$mola" conform --engine fixed --filter fixed.kernel. vectors | grep -v 'passed, ' | sort >"$host"
fi
board_m0plus="-M lm3s6965evb -cpu cortex-m0"
board_m4f="-M mps2-an386"
board_m7="-M mps2-an500"
for core in m0plus m4f m7; do
  if ! make -s -f cortexm/Makefile CORE=$core BUILD="$build" "$build/$core/conform.elf" >"$build/$core.build.log" 2>&1; then
    cat "$build/$core.build.log"; bad "conform-cortexm-$core (build)"; continue
  fi
  eval board=\$board_$core
  t0=$(date +%s)
  timeout 300 qemu-system-arm $board -nographic -monitor none -serial none \
    -semihosting-config enable=on,target=native -kernel "$build/$core/conform.elf" </dev/null \
    >"$build/$core/conform.txt" 2>/dev/null; rc=$?
  t1=$(date +%s)
  cat "$build/$core/conform.txt"
  summary=$(tail -n 1 "$build/$core/conform.txt")
  same=""
  if [ -n "$host" ]; then
    if grep -v 'passed, ' "$build/$core/conform.txt" | sort | cmp -s - "$host"; then same=", lines identical to the host's"
    else same=", lines DIFFER from the host's"; rc=1; fi
  fi
  if [ $rc -eq 0 ] && printf '%s\n' "$summary" | grep -q ' passed, 0 failed$'; then
    ok "conform-cortexm-$core: $summary ($((t1 - t0)) s$same)"
  else
    bad "conform-cortexm-$core (qemu status $rc): $summary$same"
  fi
done
# The pipeline-stage vectors (fixed.pipeline.*: the small model's decode, encode, denoiser calls,
# DDIM, generation, recover_from_ric, editing gradient; cortexm/conform_pipeline.c) need 383 KB
# of flash for the model: the mps2 boards (M0+ v6-M build on mps2-an385's M3, as make cortexm).
hostp=""
if [ -n "$mola" ] && [ -x "$mola" ]; then
  hostp="$build/host_pipeline.txt"
  "$mola" conform --engine fixed --filter fixed.pipeline. vectors | grep -v 'passed, ' | sort >"$hostp"
fi
pboard_m0plus="-M mps2-an385"
pboard_m4f="-M mps2-an386"
pboard_m7="-M mps2-an500"
for core in m0plus m4f m7; do
  if ! make -s -f cortexm/Makefile CORE=$core BUILD="$build" "$build/$core/conform_pipeline.elf" >"$build/$core.pbuild.log" 2>&1; then
    cat "$build/$core.pbuild.log"; bad "conform-cortexm-pipeline-$core (build)"; continue
  fi
  eval board=\$pboard_$core
  t0=$(date +%s)
  timeout 600 qemu-system-arm $board -nographic -monitor none -serial none \
    -semihosting-config enable=on,target=native -kernel "$build/$core/conform_pipeline.elf" </dev/null \
    >"$build/$core/conform_pipeline.txt" 2>/dev/null; rc=$?
  t1=$(date +%s)
  cat "$build/$core/conform_pipeline.txt"
  summary=$(tail -n 1 "$build/$core/conform_pipeline.txt")
  same=""
  if [ -n "$hostp" ]; then
    if grep -v 'passed, ' "$build/$core/conform_pipeline.txt" | sort | cmp -s - "$hostp"; then same=", lines identical to the host's"
    else same=", lines DIFFER from the host's"; rc=1; fi
  fi
  if [ $rc -eq 0 ] && printf '%s\n' "$summary" | grep -q ' passed, 0 failed$'; then
    ok "conform-cortexm-pipeline-$core: $summary ($((t1 - t0)) s$same)"
  else
    bad "conform-cortexm-pipeline-$core (qemu status $rc): $summary$same"
  fi
done
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
