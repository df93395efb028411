#!/usr/bin/python3
"""gen_input_to_c.py TEXT_EMB.npy RAW_DIR OUT.c CAPTION L STEPS CFG_Q16 SEED

Writes the inputs of cortexm/gen_main.c (declared in cortexm/gen_input.h): the text
embedding in Q16 (floor(x * 2^16 + 0.5), the rounding of `mola generate`'s float
boundary), the generation's sizes, and gen_host_checksum, the FNV-1a (32-bit) of
RAW_DIR/latent_q16.npy (int32) followed by RAW_DIR/motion_s16.npy (int16), every value
as its little-endian bytes: the checksum the device program prints.  Prints that
checksum as "host checksum latent H motion H all H"."""
import sys
import numpy as np


def fnv(h, data):
    for b in data:
        h = ((h ^ b) * 16777619) & 0xFFFFFFFF
    return h


def main():
    emb_path, raw, out, caption, L, steps, cfg, seed = sys.argv[1:9]
    emb = np.load(emb_path).astype(np.float64).reshape(-1)
    q = np.floor(emb * 65536.0 + 0.5)
    q = np.clip(q, -2147483648.0, 2147483647.0).astype(np.int64)
    lat = np.load(raw + "/latent_q16.npy")
    mot = np.load(raw + "/motion_s16.npy")
    assert lat.dtype == np.int32 and mot.dtype == np.int16, (lat.dtype, mot.dtype)
    assert lat.shape[1] == int(L), (lat.shape, L)
    lb = lat.astype("<i4").tobytes()
    mb = mot.astype("<i2").tobytes()
    h0 = 2166136261
    hl, hm = fnv(h0, lb), fnv(h0, mb)
    ha = fnv(hl, mb)
    cap = caption.replace("\\", "\\\\").replace('"', '\\"')
    with open(out + ".tmp", "w") as f:
        f.write("/* gen_input.c — written by tools/gen_input_to_c.py (cortexm/gen_data.sh). */\n")
        f.write('#include "gen_input.h"\n')
        f.write('const char gen_caption[] = "%s";\n' % cap)
        f.write("const int gen_text_n = %d;\n" % q.size)
        f.write("const int gen_L = %d;\nconst int gen_steps = %d;\n" % (int(L), int(steps)))
        f.write("const int32_t gen_cfg_q16 = %d;\nconst uint32_t gen_seed = %du;\n" % (int(cfg), int(seed)))
        f.write("const uint32_t gen_host_checksum = 0x%08xu;\n" % ha)
        f.write("const int32_t gen_text_q16[%d] = {\n" % q.size)
        for i in range(0, q.size, 8):
            f.write("    " + ", ".join("%d" % v for v in q[i:i + 8]) + ",\n")
        f.write("};\n")
    import os
    os.replace(out + ".tmp", out)
    print("host checksum latent %08x motion %08x all %08x" % (hl, hm, ha))


if __name__ == "__main__":
    main()
