#!/usr/bin/python3
"""edit_input_to_c.py TEXT_EMB.npy OUT.c STEPS CFG_Q16 SEED EDIT_SCALE NAME=DIR...

Writes the inputs of cortexm/edit_main.c (declared in cortexm/edit_input.h), the editing
runs of `mola edit --model M.q8 --raw-out` made by cortexm/edit_data.sh: the text embedding
and, per run NAME, DIR/control.npy (N, J, 3) float32 (the control the CLI used, `mola edit`
writes it) in Q16 by the CLI's float boundary (cli/cmd_edit.c edit_q8: floor(x * 2^16 + 0.5),
a non-zero coordinate that rounds to 0 becomes +-1: it stays constrained), and the host's
checksum: the FNV-1a (32-bit) of DIR/raw/latent_q16.npy (int32), DIR/raw/motion_s16.npy
(int16) and DIR/raw/joints_q16.npy (int32), every value as its little-endian bytes, the
checksum the device program prints.  EDIT_SCALE is the float32 value `mola edit --edit-scale`
read (Q16 as the CLI rounds it).  Prints "host NAME checksum latent H motion H joints H all H"
per run."""
import os
import sys

import numpy as np


def fnv(h, data):
    for b in data:
        h = ((h ^ b) * 16777619) & 0xFFFFFFFF
    return h


def q16(x):
    """mola_q16_of (quant/quantize.c) of float32 values, in float64 as the C code."""
    v = np.floor(np.asarray(x, dtype=np.float32).astype(np.float64) * 65536.0 + 0.5)
    return np.clip(v, -2147483648.0, 2147483647.0).astype(np.int64)


def words(f, name, ctype, q):
    f.write("const %s %s[%d] = {\n" % (ctype, name, q.size))
    for i in range(0, q.size, 12):
        f.write("    " + ", ".join("%d" % v for v in q[i:i + 12]) + ",\n")
    f.write("};\n")


def main():
    emb_path, out, steps, cfg, seed, scale = sys.argv[1:7]
    runs = [a.split("=", 1) for a in sys.argv[7:]]
    emb = q16(np.load(emb_path).reshape(-1))
    scale_q16 = int(q16(np.float32(float(scale))))
    lines = []
    with open(out + ".tmp", "w") as f:
        f.write("/* edit_input.c — written by tools/edit_input_to_c.py (cortexm/edit_data.sh). */\n")
        f.write('#include "edit_input.h"\n')
        f.write("const int edit_text_n = %d;\n" % emb.size)
        words(f, "edit_text_q16", "int32_t", emb)
        for k, (name, d) in enumerate(runs):
            ctl = np.load(os.path.join(d, "control.npy"))
            assert ctl.dtype == np.float32 and ctl.ndim == 3 and ctl.shape[2] == 3, (ctl.dtype, ctl.shape)
            cq = q16(ctl.reshape(-1))
            nz = (ctl.reshape(-1) != 0) & (cq == 0)
            cq[nz] = np.where(ctl.reshape(-1)[nz] > 0, 1, -1)
            raw = os.path.join(d, "raw")
            lat = np.load(raw + "/latent_q16.npy")
            mot = np.load(raw + "/motion_s16.npy")
            jnt = np.load(raw + "/joints_q16.npy")
            assert lat.dtype == np.int32 and mot.dtype == np.int16 and jnt.dtype == np.int32
            assert jnt.shape == ctl.shape, (jnt.shape, ctl.shape)
            lb, mb, jb = lat.astype("<i4").tobytes(), mot.astype("<i2").tobytes(), jnt.astype("<i4").tobytes()
            h0 = 2166136261
            hl, hm, hj = fnv(h0, lb), fnv(h0, mb), fnv(h0, jb)
            ha = fnv(fnv(hl, mb), jb)
            words(f, "edit_control_q16_%d" % k, "int32_t", cq)
            lines.append((name, ctl.shape[0], ctl.shape[1], lat.shape[1], ha))
            print("host %s checksum latent %08x motion %08x joints %08x all %08x" % (name, hl, hm, hj, ha))
        f.write("const int edit_steps = %d;\nconst int32_t edit_cfg_q16 = %d;\n" % (int(steps), int(cfg)))
        f.write("const uint32_t edit_seed = %du;\nconst int32_t edit_scale_q16 = %d;\n" % (int(seed), scale_q16))
        f.write("const int edit_n_runs = %d;\nconst edit_run edit_runs[%d] = {\n" % (len(lines), len(lines)))
        for k, (name, N, J, L, ha) in enumerate(lines):
            f.write('    {"%s", edit_control_q16_%d, %d, %d, %d, 0x%08xu},\n' % (name, k, N, J, L, ha))
        f.write("};\n")
    os.replace(out + ".tmp", out)


if __name__ == "__main__":
    main()
