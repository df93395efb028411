#!/usr/bin/python3
"""tools/fake_quant.py IN.safetensors OUT.safetensors PART [BITS]

Writes a float model whose PART weights are replaced by their symmetric
per-output-channel fake-quantised values, round(w / s) * s with
s = max|w_row| / (2^(BITS-1) - 1) and halves away from zero: exactly the
integers quant/quantize.c puts in a .q8 (BITS 8), times their scale.  The float
engine run on OUT then shows what the int8 weights alone cost (the error
budget of tools/fixed_error_budget.sh, doc/fixed-point-measured.md).

PART: "dit"  every denoiser matrix the .q8 holds as w8: the timestep and text
             MLPs, to_qkv, to_out, the FF in/out, and project_in / project_out
             folded with preprocess_conv / postprocess_conv as the quantiser
             folds them (P_in (I + W_pre), (I + W_post) P_out, in float64; the
             1x1 convs are then set to zero so that OUT computes the folded
             quantised matrix).  LayerNorm gains (int16 in the .q8), biases
             (int64), the Fourier frequencies and rotary buffer stay float.
      "dec"  every VAE decoder conv, per output channel over (Cin, K).
      "enc"  every VAE encoder conv and the two heads.
Several parts can be joined with "+" (dit+dec).  BITS default 8.
"""
import json
import struct
import sys

import numpy as np


def load(path):
    raw = open(path, "rb").read()
    n = struct.unpack("<Q", raw[:8])[0]
    head = json.loads(raw[8:8 + n])
    data = raw[8 + n:]
    meta = head.pop("__metadata__", None)
    ts = {}
    for k, v in head.items():
        assert v["dtype"] == "F32", (k, v["dtype"])
        a, b = v["data_offsets"]
        ts[k] = np.frombuffer(data[a:b], dtype="<f4").reshape(v["shape"]).copy()
    return meta, ts


def save(path, meta, ts):
    head, off, blobs = {}, 0, []
    if meta is not None:
        head["__metadata__"] = meta
    for k, a in ts.items():
        b = np.ascontiguousarray(a, dtype="<f4").tobytes()
        head[k] = {"dtype": "F32", "shape": list(a.shape), "data_offsets": [off, off + len(b)]}
        blobs.append(b)
        off += len(b)
    h = json.dumps(head, separators=(",", ":")).encode()
    h += b" " * (-len(h) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)) + h + b"".join(blobs))


def fq(w, bits):
    """per output channel (axis 0) symmetric fake quantisation, float64 in, float64 out"""
    w = np.asarray(w, dtype=np.float64)
    qmax = 2 ** (bits - 1) - 1
    rows = w.reshape(w.shape[0], -1)
    amax = np.abs(rows).max(axis=1, keepdims=True)
    s = np.where(amax > 0, amax / qmax, 1.0)
    v = rows / s
    q = np.clip(np.sign(v) * np.floor(np.abs(v) + 0.5), -qmax, qmax)  # halves away from zero
    return (q * s).reshape(w.shape)


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    src, dst, parts = sys.argv[1], sys.argv[2], sys.argv[3].split("+")
    bits = int(sys.argv[4]) if len(sys.argv) == 5 else 8
    meta, ts = load(src)
    for part in parts:
        if part == "dit":
            d = "denoiser."
            for k in list(ts):
                if not k.startswith(d) or not k.endswith(".weight") or ts[k].ndim != 2:
                    continue
                if k in (d + "transformer.project_in.weight", d + "transformer.project_out.weight", d + "timestep_features.weight"):
                    continue
                ts[k] = fq(ts[k], bits).astype(np.float32)
            pin = ts[d + "transformer.project_in.weight"].astype(np.float64)     # (D, Z)
            pre = ts[d + "preprocess_conv.weight"][:, :, 0].astype(np.float64)  # (Z, Z)
            pout = ts[d + "transformer.project_out.weight"].astype(np.float64)   # (Z, D)
            post = ts[d + "postprocess_conv.weight"][:, :, 0].astype(np.float64)
            eye = np.eye(pre.shape[0])
            ts[d + "transformer.project_in.weight"] = fq(pin @ (eye + pre), bits).astype(np.float32)
            ts[d + "transformer.project_out.weight"] = fq((eye + post) @ pout, bits).astype(np.float32)
            ts[d + "preprocess_conv.weight"][:] = 0
            ts[d + "postprocess_conv.weight"][:] = 0
        elif part in ("dec", "enc"):
            pre = "vae.decoder." if part == "dec" else "vae.encoder."
            for k in list(ts):
                if k.startswith(pre) and k.endswith(".weight") and ts[k].ndim == 3:
                    ts[k] = fq(ts[k], bits).astype(np.float32)
        else:
            sys.exit(f"fake_quant.py: unknown part {part!r} (dit, dec, enc)")
    save(dst, meta, ts)


if __name__ == "__main__":
    main()
