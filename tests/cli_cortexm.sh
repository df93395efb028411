#!/bin/sh
# cli_cortexm.sh BUILD — `make cortexm` inside `make test` when the Arm toolchain and qemu
# are there (tools/deps.sh cortexm): cortexm/run.sh builds fixed/ for Cortex-M0+, M4F and
# M7, checks that it needs no floating-point helper, runs the kernel vectors and a whole
# guided generation of the bundled model (10 DDIM steps) on the three cores under qemu and
# compares each core's checksum of the integer latent and motion with the host CLI's
# (`mola generate --model M.q8 --raw-out`).  Its "ok" / "FAIL" lines are this script's.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
for tool in arm-none-eabi-gcc qemu-system-arm; do
  if ! command -v $tool >/dev/null 2>&1; then
    echo "# cortexm skipped: $tool missing (sh tools/deps.sh cortexm)"; exit 0
  fi
done
if ! /usr/bin/python3 -c 'import numpy' 2>/dev/null; then
  echo "# cortexm skipped: /usr/bin/python3 has no numpy (tools/fixed_vectors_to_c.py)"; exit 0
fi
sh cortexm/run.sh "$build/cortexm" "$MOLA" | grep -E '^(ok|FAIL|#) '
