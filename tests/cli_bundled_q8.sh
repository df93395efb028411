#!/bin/sh
# cli_bundled_q8.sh BUILD — the committed integer model is what the committed script
# makes from the committed float model: tools/make_bundled_q8.sh (deterministic: one
# OpenBLAS thread) regenerates models/mola-small.q8 from models/mola-small.safetensors
# byte for byte, so a change to the quantiser, the calibration corpus or the float model
# that is not followed by a re-quantisation fails here instead of drifting silently.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
T=$(mktemp -d /tmp/mola_cli_bq8.XXXXXX)
trap 'rm -rf "$T"' EXIT
. tests/lib_cli.sh
if [ ! -f models/mola-small.safetensors ] || [ ! -f models/mola-small.q8 ]; then
  echo "ok bundled_q8_reproduced # SKIP the bundled model is not in this tree"; exit 0
fi
if sh tools/make_bundled_q8.sh "$T/m.q8" "" "$MOLA" >"$T/o" 2>&1 && cmp -s "$T/m.q8" models/mola-small.q8; then
  pass bundled_q8_reproduced
else
  failt bundled_q8_reproduced "$(cmp "$T/m.q8" models/mola-small.q8 2>&1 | head -1; tail -c 200 "$T/o")"
fi
