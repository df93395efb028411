#!/bin/sh
# text_data.sh GEN [MOLA] [MODEL] — the host's side of the caption-driven program
# (cortexm/text_main.c), next to the generation's (cortexm/gen_data.sh made GEN): the same
# caption, seed, length, steps and guidance, but encoded by the integer text encoder of the .q8
# instead of the float model:
#   GEN/text/host/     mola generate --model GEN/mola-small.q8 --text CAPTION --raw-out
#   GEN/text_input.c   const uint32_t text_host_checksum (FNV-1a of latent_q16 + motion_s16, as
#                      tools/gen_input_to_c.py)
#   GEN/text_host.txt  "host caption checksum latent H motion H all H"
# Fails (status 2, the CLI's message) while `mola generate` cannot take --text on a .q8.
set -eu
gen=$1
mola=${2:-build/mola}
model=${3:-models/mola-small.safetensors}
steps=${GEN_STEPS:-10}
caption=$(sed -n 's/^const char gen_caption\[\] = "\(.*\)";$/\1/p' "$gen/gen_input.c")
L=$(sed -n 's/^const int gen_L = \([0-9]*\);$/\1/p' "$gen/gen_input.c")
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
g=$("$mola" info "$model" | sed -n 's/.*guidance \([0-9.]*\).*/\1/p' | head -1)
rm -rf "$gen/text"
"$mola" --quiet generate --model "$gen/mola-small.q8" --text "$caption" --seed 7 --length $((4 * L - 4)) --steps "$steps" \
  --cfg "$g" --out "$gen/text/host" --raw-out >/dev/null || exit 2
/usr/bin/python3 - "$gen" <<'PY'
import sys, numpy as np
g = sys.argv[1]
def fnv(h, b):
    for x in b:
        h = ((h ^ x) * 16777619) & 0xFFFFFFFF
    return h
lat = np.load(g + "/text/host/latent_q16.npy").astype("<i4").tobytes()
mot = np.load(g + "/text/host/motion_s16.npy").astype("<i2").tobytes()
h0 = 2166136261
hl, hm = fnv(h0, lat), fnv(h0, mot)
ha = fnv(hl, mot)
open(g + "/text_input.c", "w").write("/* written by cortexm/text_data.sh */\n#include <stdint.h>\n"
                                     "const uint32_t text_host_checksum = 0x%08xu;\n" % ha)
open(g + "/text_host.txt", "w").write("host caption checksum latent %08x motion %08x all %08x\n" % (hl, hm, ha))
PY
cat "$gen/text_host.txt"
