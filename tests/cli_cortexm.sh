#!/bin/sh
# cli_cortexm.sh BUILD — `make cortexm` inside `make test` when the Arm toolchain and qemu
# are there (tools/deps.sh cortexm), with the plain build only (the device programs do not
# depend on the host's sanitizers): cortexm/run.sh builds fixed/ for Cortex-M0+, M4F and M7,
# checks that it needs no floating-point helper and runs the kernel vectors with their
# instruction counts on the three cores under qemu.  Its "ok" / "FAIL" lines are this
# script's.  The whole guided generation of `make cortexm` runs on every row of the target
# table in tests/cli_targets.sh (`make targets`, with the proofs that its comparison fails
# when it must), so it is not run twice here (CORTEXM_GEN=0).
build=${1:-build}
MOLA=${MOLA:-$build/mola}
for tool in arm-none-eabi-gcc qemu-system-arm; do
  if ! command -v $tool >/dev/null 2>&1; then
    echo "# cortexm skipped: $tool missing (sh tools/deps.sh cortexm)"; exit 0
  fi
done
if nm "$MOLA" 2>/dev/null | grep -q __asan_init; then
  echo "# cortexm skipped: the sanitized build (the plain make test runs it)"; exit 0
fi
if ! /usr/bin/python3 -c 'import numpy' 2>/dev/null; then
  echo "# cortexm skipped: /usr/bin/python3 has no numpy (tools/fixed_vectors_to_c.py)"; exit 0
fi
# the build directory of tests/cli_targets.sh: the three rows' libraries are built once
CORTEXM_GEN=0 sh cortexm/run.sh "$build/targets" "$MOLA" | grep -E '^(ok|FAIL|#) '
