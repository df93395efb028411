#!/usr/bin/python3
"""make_fixed_vectors.py -- write the fixed-point kernel vectors vectors/fixed/kernels/.

    /usr/bin/python3 tools/make_fixed_vectors.py [OUTDIR]

Each vector ID is a set of .npy files (int8/int16/int32/int64, C order, 1-D):
    ID.params.npy  int32 [format version, rounding id, kernel parameters...]
    ID.in0.npy ... the kernel's inputs (fixed/fx_vectors.c lists them per kernel)
    ID.out.npy     the expected output, computed by tools/fixed_oracle.py
and MANIFEST.tsv lists: id, kernel, number of inputs, rounding mode, format
version, "exact" (the comparison rule: every integer equal) and the SHA-256
of each file.  Deterministic: the same numpy gives byte-identical files.
"""
import hashlib
import zlib
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fixed_oracle as fo  # noqa: E402

OUT = sys.argv[1] if len(sys.argv) > 1 else "vectors/fixed/kernels"
cases = []
rng = None


def reseed(name):
    """Each vector draws from its own stream (seeded by its name), so adding a
    vector never changes the others' bytes."""
    global rng
    rng = np.random.default_rng(zlib.crc32(name.encode()) + 20261212)


def case(cid, kernel, params, inputs, out):
    cases.append((cid, kernel, [fo.VECTOR_VERSION, fo.ROUNDING_ID] + [int(p) for p in params], inputs, out))


def i8(shape, lo=-128, hi=127):
    return rng.integers(lo, hi + 1, size=shape, dtype=np.int64).astype(np.int8)


def i16(shape, lo=-32768, hi=32767):
    return rng.integers(lo, hi + 1, size=shape, dtype=np.int64).astype(np.int16)


def i32(shape, lo=fo.I32_MIN, hi=fo.I32_MAX):
    return rng.integers(lo, hi, size=shape, dtype=np.int64, endpoint=True).astype(np.int32)


def qm(m):
    return fo.quantize_multiplier(m)


def per_channel(n, lo, hi):
    """per-channel multipliers for real scales drawn in [lo, hi] (log-uniform)."""
    ms, es = [], []
    for _ in range(n):
        m, e = qm(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        ms.append(m)
        es.append(e)
    return np.array(ms, dtype=np.int32), np.array(es, dtype=np.int32)


def empty(dtype):
    return np.zeros(0, dtype=dtype)


# ---- requantisation primitives -------------------------------------------
reseed("primitives")
edge32 = [0, 1, -1, 2, -2, 3, -3, fo.I32_MAX, fo.I32_MIN, fo.I32_MIN + 1, 1 << 30, -(1 << 30), (1 << 30) + 1,
          -(1 << 30) - 1, 12345, -12345]
a = np.array(edge32 * len(edge32), dtype=np.int32)
b = np.array([v for v in edge32 for _ in edge32], dtype=np.int32)
a = np.concatenate([a, i32(200)])
b = np.concatenate([b, i32(200)])
case("srdhm_edges", "srdhm", [len(a)], [a, b], np.array([fo.srdhm(int(x), int(y)) for x, y in zip(a, b)], np.int32))

x = np.concatenate([np.array([v for v in edge32 for _ in range(32)], np.int32), i32(300)])
e = np.concatenate([np.array(list(range(32)) * len(edge32), np.int32), rng.integers(0, 32, 300).astype(np.int32)])
case("rdbpot_edges", "rdbpot", [len(x)], [x, e], np.array([fo.rdbpot(int(u), int(v)) for u, v in zip(x, e)], np.int32))

n = 400
x = np.concatenate([np.array(edge32, np.int32), i32(n - len(edge32), -(1 << 24), 1 << 24)])
q = np.concatenate([np.full(len(edge32), fo.I32_MAX, np.int32), i32(n - len(edge32), 1 << 30, fo.I32_MAX)])
s = np.concatenate([np.array([30, -31] * (len(edge32) // 2), np.int32), rng.integers(-31, 31, n - len(edge32)).astype(np.int32)])
q[5] = 0
case("mbqm_shifts", "mbqm", [n], [x, q, s], np.array([fo.mbqm(int(u), int(v), int(w)) for u, v, w in zip(x, q, s)], np.int32))

x64 = np.concatenate([np.array([0, 1, -1, fo.I64_MAX, fo.I64_MIN, 1 << 40, -(1 << 40), (1 << 33) + 7, -(1 << 33) - 7], np.int64),
                      rng.integers(-(1 << 45), 1 << 45, 291, dtype=np.int64)])
q = np.concatenate([np.array([fo.I32_MAX, fo.I32_MAX, fo.I32_MAX, fo.I32_MAX, fo.I32_MAX, 1 << 30, 1 << 30, 1518500250,
                              1518500250], np.int32), i32(291, 1 << 30, fo.I32_MAX)])
s = np.concatenate([np.array([0, -31, 30, 30, 30, -10, -10, -20, 5], np.int32), rng.integers(-31, 31, 291).astype(np.int32)])
case("mbqm64_wide", "mbqm64", [len(x64)], [x64, q, s],
     np.array([fo.mbqm(int(u), int(v), int(w), bits=64) for u, v, w in zip(x64, q, s)], np.int32))

# ---- linear_s16, linear_s16_s32 ------------------------------------------------------
# Shapes: odd sizes (not multiples of 2, 4 or 16), length 1, the largest dot product of the
# official model (ff_out: Din = ff_hidden = 2048), saturating inputs, weights of -128, and
# the accumulator-chunk boundary: Din > 2 * FX_ACC_CHUNK products of (-32768) * (-128) = 2^22
# (a 32-bit partial sum over 512 of them would reach 2^31 and wrap).


def w8(shape, lo=-128, hi=127):
    return i8(shape, lo, hi)


def auto_scale(acc, bias, n_out, target=12000.0):
    """Per-output-channel multipliers that put the outputs of acc (..., n_out) (+ bias) mostly inside
    the s16 range (about +-target, a few saturating): S = target / rms, times a random factor in
    [0.5, 2] (log-uniform).  acc: the exact int64 sums."""
    a = acc.reshape(-1, n_out).astype(np.float64)
    if bias is not None:
        a = a + bias.astype(np.float64)[None, :]
    rms = np.sqrt((a * a).mean(axis=0)) + 1.0
    ms, es = [], []
    for o in range(n_out):
        m, e = qm(target / rms[o] * math.exp(rng.uniform(math.log(0.5), math.log(2.0))))
        ms.append(m)
        es.append(e)
    return np.array(ms, dtype=np.int32), np.array(es, dtype=np.int32)


def lin16_case(cid, N, Din, Dout, lo=-32768, hi=32767, bias=True, scale=None, x=None, w=None,
               kernel="linear_s16", target=12000.0):
    """scale None: auto_scale (outputs inside the range); else (lo, hi) of log-uniform real scales."""
    reseed(cid)
    x = i16((N, Din)) if x is None else x
    w = i8((Dout, Din), -128, 127) if w is None else w
    acc = x.astype(np.int64) @ w.astype(np.int64).T  # (N, Dout)
    spread = int(np.abs(acc).max()) + 1
    bb = rng.integers(-spread, spread, Dout, dtype=np.int64, endpoint=True) if bias else None
    m, sh = auto_scale(acc, bb, Dout, target) if scale is None else per_channel(Dout, *scale)
    dt = np.int16 if kernel == "linear_s16" else np.int32
    out = fo.linear_s16(x, w, bb, m, sh, lo, hi, dt)
    case(cid, kernel, [N, Din, Dout, lo, hi], [x.ravel(), w.ravel(), bb if bias else empty(np.int64), m, sh],
         out.ravel())


lin16_case("linear_s16_basic", 4, 33, 6)
lin16_case("linear_s16_nobias_len1", 1, 1, 3, bias=False)
lin16_case("linear_s16_saturate", 2, 48, 4, scale=(0.05, 1.0), x=np.full((2, 48), 32767, np.int16))
lin16_case("linear_s16_clamp", 3, 20, 5, lo=-1000, hi=1000, target=3000.0)
lin16_case("linear_s16_odd_N5_Din37_Dout7", 5, 37, 7)
lin16_case("linear_s16_mult16_N16_Din32_Dout16", 16, 32, 16)
reseed("linear_s16_weights_-128_data")
wm = np.where(i8((5, 45)) > 0, -128, 127).astype(np.int8)
lin16_case("linear_s16_weights_-128", 3, 45, 5, w=wm)
reseed("linear_s16_Din2048_data")
lin16_case("linear_s16_Din2048", 1, 2048, 2, x=i16((1, 2048)), w=i8((2, 2048), -128, 127))
reseed("linear_s16_chunk_extreme_data")
xc = np.full((2, 777), -32768, np.int16)
xc[1, ::3] = 32767
wc = np.full((2, 777), -128, np.int8)
wc[1, 1::2] = 127
lin16_case("linear_s16_chunk_extreme", 2, 777, 2, x=xc, w=wc)
lin16_case("linear_s16_dit_qkv", 5, 128, 12)
# int32 output: the denoiser's project_out (Q16 eps), saturating at int32
lin16_case("linear_s16_s32_project_out", 5, 128, 8, lo=fo.I32_MIN, hi=fo.I32_MAX, bias=False, target=2e5,
           kernel="linear_s16_s32")
lin16_case("linear_s16_s32_len1", 1, 1, 1, lo=fo.I32_MIN, hi=fo.I32_MAX, target=1e6,
           kernel="linear_s16_s32")
reseed("linear_s16_s32_saturate_data")
lin16_case("linear_s16_s32_saturate", 1, 517, 2, lo=fo.I32_MIN, hi=fo.I32_MAX, scale=(2.0, 9.0),
           x=np.full((1, 517), -32768, np.int16), w=np.full((2, 517), -128, np.int8), kernel="linear_s16_s32")
lin16_case("linear_s16_s32_clamp", 3, 19, 5, lo=-(1 << 20), hi=1 << 20, target=2e6, kernel="linear_s16_s32")

# ---- conv1d_s16, conv1d_s16_s32 ----------------------------------------------------------------


def conv16_case(cid, Cin, T, Cout, K, stride, pad, dil, lo=-32768, hi=32767, bias=True, scale=None,
                x=None, w=None, kind=0, leaky=0.01, layout=0, kernel="conv1d_s16", target=12000.0):
    """scale None: auto_scale on the exact sums (outputs inside the range)."""
    reseed(cid)
    x = i16((Cin, T)) if x is None else x
    w = i8((Cout, Cin, K), -128, 127) if w is None else w
    ones = np.ones(Cout, np.int32)
    acc = fo.conv1d_s16(x, w, None, ones << 30, ones, stride, pad, dil, fo.I32_MIN, fo.I32_MAX, dtype=np.int64)
    spread = int(np.abs(acc).max()) + 1  # (mult 2^30, shift 1: the exact sum, saturated to int32)
    bb = rng.integers(-spread, spread, Cout, dtype=np.int64, endpoint=True) if bias else None
    m, sh = auto_scale(acc.T, bb, Cout, target) if scale is None else per_channel(Cout, *scale)
    lm, le = qm(leaky) if kind == 2 else (0, 0)
    dt = np.int16 if kernel == "conv1d_s16" else np.int32
    out = fo.conv1d_s16(x, w, bb, m, sh, stride, pad, dil, lo, hi, kind, lm, le, dt)
    if layout == 1:
        out = out.T  # (Tout, Cout): out_cs 1, out_ts Cout (the decoder's last conv into the motion)
    case(cid, kernel, [Cin, T, Cout, K, stride, pad, dil, lo, hi, kind, lm, le, layout],
         [x.ravel(), w.ravel(), bb if bias else empty(np.int64), m, sh], np.ascontiguousarray(out).ravel())


conv16_case("conv1d_s16_k3", 5, 12, 4, 3, 1, 1, 1)
conv16_case("conv1d_s16_down_k4s2", 6, 16, 3, 4, 2, 1, 1)
conv16_case("conv1d_s16_down_k4s2_odd", 7, 15, 5, 4, 2, 1, 1)
conv16_case("conv1d_s16_dil9_T7", 3, 7, 2, 3, 1, 9, 9)
conv16_case("conv1d_s16_dil3_T13", 4, 13, 5, 3, 1, 3, 3)
conv16_case("conv1d_s16_len1", 4, 1, 3, 3, 1, 1, 1)
conv16_case("conv1d_s16_k1_nobias", 8, 5, 6, 1, 1, 0, 1, bias=False)
conv16_case("conv1d_s16_relu", 4, 9, 3, 3, 1, 1, 1, kind=1)
conv16_case("conv1d_s16_leaky", 5, 11, 7, 3, 1, 3, 3, kind=2)
conv16_case("conv1d_s16_clamp_relu", 3, 10, 4, 3, 1, 1, 1, lo=-500, hi=700, target=1000.0, kind=1)
conv16_case("conv1d_s16_s3d2_corner", 3, 11, 2, 3, 3, 0, 2)  # the last tap lands on t = T-1 exactly
conv16_case("conv1d_s16_wide_pad", 2, 3, 2, 4, 2, 3, 1)
conv16_case("conv1d_s16_transposed", 6, 9, 7, 3, 1, 1, 1, layout=1)
conv16_case("conv1d_s16_transposed_leaky_odd", 5, 7, 3, 3, 1, 1, 1, layout=1, kind=2)
reseed("conv1d_s16_saturate_data")
conv16_case("conv1d_s16_saturate", 6, 8, 4, 3, 1, 1, 1, scale=(0.05, 4.0),
            x=np.where(i16((6, 8)) > 0, 32767, -32768).astype(np.int16),
            w=np.where(i8((4, 6, 3)) > 0, 127, -128).astype(np.int8), kind=2, leaky=0.2)
reseed("conv1d_s16_chunk_extreme_data")
xc = np.full((200, 5), -32768, np.int16)
xc[7, :] = 32767
conv16_case("conv1d_s16_chunk_extreme", 200, 5, 3, 3, 1, 1, 1, x=xc,
            w=np.full((3, 200, 3), -128, np.int8))
conv16_case("conv1d_s16_width64_k3", 64, 10, 17, 3, 1, 1, 1, kind=2)
# int32 output: the encoder heads (Q16 latents)
conv16_case("conv1d_s16_s32_head", 16, 9, 5, 3, 1, 1, 1, lo=fo.I32_MIN, hi=fo.I32_MAX, target=2e5,
            kernel="conv1d_s16_s32")
conv16_case("conv1d_s16_s32_len1_nobias", 3, 1, 2, 3, 1, 1, 1, lo=fo.I32_MIN, hi=fo.I32_MAX, bias=False,
            target=1e6, kernel="conv1d_s16_s32")
reseed("conv1d_s16_s32_saturate_data")
conv16_case("conv1d_s16_s32_saturate", 4, 6, 3, 3, 1, 1, 1, lo=fo.I32_MIN, hi=fo.I32_MAX, scale=(1e3, 1e4),
            x=np.full((4, 6), 32767, np.int16), w=np.full((3, 4, 3), -128, np.int8), kernel="conv1d_s16_s32")

# ---- elementwise, rows ----------------------------------------------------------------------
edge16 = [0, 1, -1, 2, -2, 32767, -32768, -32767, 100, -100, 16384, -16384]
reseed("act_s16")
xa = np.concatenate([np.array(edge16, np.int16), i16(301)])
case("act_s16_relu", "act_s16", [len(xa), 1, 0, 0], [xa], fo.act_s16(xa, 1, 0, 0))
for cid, slope in [("act_s16_leaky", 0.01), ("act_s16_leaky_0.2", 0.2)]:
    lm, le = qm(slope)
    case(cid, "act_s16", [len(xa), 2, lm, le], [xa], fo.act_s16(xa, 2, lm, le))
case("act_s16_none", "act_s16", [len(xa), 0, 0, 0], [xa], fo.act_s16(xa, 0, 0, 0))
reseed("upsample2_s16")
u = i16((5, 7))
case("upsample2_s16", "upsample2_s16", [5, 7], [u.ravel()], fo.upsample2_s16(u).ravel())
u = i16((1, 1))
case("upsample2_s16_len1", "upsample2_s16", [1, 1], [u.ravel()], fo.upsample2_s16(u).ravel())


def add_case(cid, n, sa, sb, so, ls, lo, hi):
    reseed(cid)
    # TFLM's scales: twice the larger input scale is the common scale
    twice = 2 * max(sa, sb)
    am, ae = qm(sa / twice)
    bm, be = qm(sb / twice)
    om, oe = qm(twice / ((1 << ls) * so))
    a, b = i16(n), i16(n)
    case(cid, "add_s16", [n, am, ae, bm, be, ls, om, oe, lo, hi], [a, b],
         fo.add(a, b, 0, am, ae, 0, bm, be, ls, 0, om, oe, lo, hi, np.int16))


add_case("add_s16_basic", 200, 1e-3, 3e-4, 1.2e-3, 15, -32768, 32767)
add_case("add_s16_saturate", 100, 1e-3, 1e-3, 2e-4, 15, -32768, 32767)
add_case("add_s16_odd_clamp", 37, 2e-3, 5e-4, 1e-3, 15, -2000, 3000)

reseed("requantize")
x = np.concatenate([np.array(edge32, np.int32), i32(184, -(1 << 20), 1 << 20)])
for cid, ms, lo, hi in [("requantize_s16_basic", 0.01, -32768, 32767), ("requantize_s16_saturate", 30.0, -32768, 32767),
                        ("requantize_s16_clamp_posshift", 3.0, -100, 100)]:
    m, sh = qm(ms)
    case(cid, "requantize_s16", [len(x), m, sh, lo, hi], [x], fo.requantize(x, m, sh, 0, lo, hi, np.int16))


def ln_case(cid, N, D, eps_q, s_g, s_out, beta=False, x=None):
    reseed(cid)
    x = i16((N, D), -20000, 20000) if x is None else x
    gamma = i16(D, 1000, 30000)
    bt = rng.integers(-(1 << 24), 1 << 24, D, dtype=np.int64) if beta else None
    m, sh = qm(s_g / (4096 * s_out))
    out = fo.layernorm_s16(x, gamma, bt, eps_q, m, sh)
    case(cid, "layernorm_s16", [N, D, eps_q, m, sh], [x.ravel(), gamma, bt if beta else empty(np.int64)], out.ravel())


ln_case("layernorm_s16_basic", 4, 40, 5, 1e-4, 1e-3)
ln_case("layernorm_s16_small_var", 2, 24, 0, 1e-4, 1e-3, x=i16((2, 24), 100, 103))
ln_case("layernorm_s16_beta", 2, 48, 0, 1e-4, 1e-3, beta=True)
ln_case("layernorm_s16_D1", 2, 1, 0, 1e-4, 1e-3)
ln_case("layernorm_s16_constant_eps", 2, 16, 1000, 1e-4, 1e-3, x=np.full((2, 16), 1234, np.int16))
ln_case("layernorm_s16_extreme", 2, 64, 1, 1e-4, 3e-4, x=np.where(i16((2, 64)) > 0, 32767, -32768).astype(np.int16))
ln_case("layernorm_s16_D128", 3, 128, 7, 1e-4, 1e-3)


def silu_params(s_x, s_y, gate_scale=None):
    """(t_m, t_e) = S_x log2(e) 2^16; SiLU: (y_m, y_e) = S_x / (2^15 S_y); SwiGLU (gate_scale = S_a):
    S_a S_g / S_y."""
    t = qm(s_x * math.log2(math.e) * 65536)
    y = qm(s_x / (32768 * s_y)) if gate_scale is None else qm(gate_scale * s_x / s_y)
    return t + y


for cid, s_x, s_y in [("silu_s16_range8", 8 / 32767, 8 / 32767), ("silu_s16_range1", 1 / 32767, 1 / 32767),
                      ("silu_s16_range200", 200 / 32767, 100 / 32767), ("silu_s16_saturate", 8 / 32767, 0.5 / 32767)]:
    reseed(cid)
    xs = np.concatenate([np.array(edge16, np.int16), i16(201)])
    tm, te, ym, ye = silu_params(s_x, s_y)
    case(cid, "silu_s16", [len(xs), tm, te, ym, ye], [xs], fo.silu_s16(xs, tm, te, ym, ye))
for cid, N, H, s_g, s_a, s_y in [("swiglu_s16_basic", 3, 10, 6 / 32767, 4 / 32767, 10 / 32767),
                                 ("swiglu_s16_H1", 1, 1, 6 / 32767, 4 / 32767, 10 / 32767),
                                 ("swiglu_s16_odd_N5_H13", 5, 13, 3 / 32767, 2 / 32767, 2 / 32767),
                                 ("swiglu_s16_saturate", 2, 8, 8 / 32767, 8 / 32767, 1 / 32767)]:
    reseed(cid)
    xs = i16((N, 2 * H))
    if cid == "swiglu_s16_saturate":
        xs[:, :] = np.where(xs > 0, 32767, -32768)
    tm, te, ym, ye = silu_params(s_g, s_y, gate_scale=s_a)
    case(cid, "swiglu_s16", [N, H, tm, te, ym, ye], [xs.ravel()], fo.swiglu_s16(xs, tm, te, ym, ye).ravel())

# ---- the GRU step of the integer text encoder (fixed/kernels_gru.c) -------------------


def gru_case(cid, H, sat_state=False, sat_gi=False):
    """params [H, sig_m, sig_e, tanh_m, tanh_e]; in h (H) Q15, gi (3H) Q11, w (3H, H), bias (3H), mult, shift."""
    reseed(cid)
    h = np.where(i16(H) > 0, 32767, -32768).astype(np.int16) if sat_state else i16(H)
    gi = np.where(i16(3 * H) > 0, 32767, -32768).astype(np.int16) if sat_gi else i16(3 * H, -16000, 16000)
    w = i8((3 * H, H), -128, 127)
    acc = h.astype(np.int64).reshape(1, H) @ w.astype(np.int64).T
    spread = int(np.abs(acc).max()) + 1
    bb = rng.integers(-spread, spread, 3 * H, dtype=np.int64, endpoint=True)
    m, sh = auto_scale(acc, bb, 3 * H, 12000.0)
    sm, se = qm(math.log2(math.e) * 32)  # 2^-11 log2(e) 2^16: sigmoid of a Q11 value
    tm, te = qm(math.log2(math.e) * 64)
    out = fo.gru_step_s16(h, gi, w, bb, m, sh, sm, se, tm, te)
    case(cid, "gru_step_s16", [H, sm, se, tm, te], [h, gi, w.ravel(), bb, m, sh], out)


gru_case("gru_step_s16_basic", 16)
gru_case("gru_step_s16_H1", 1)
gru_case("gru_step_s16_saturate", 12, sat_state=True, sat_gi=True)
gru_case("gru_step_s16_H32", 32)

# ---- softmax, rotary, attention -----------------------------------------------------


def sm_params(s_in):
    return qm(s_in * math.log2(math.e) * 65536)


for cid, rows, n, s_in, x in [("softmax_q15_basic", 4, 9, 0.01, None), ("softmax_q15_len1", 2, 1, 0.01, None),
                              ("softmax_q15_wide_range", 2, 16, 1.0, None),
                              ("softmax_q15_saturated_diff", 1, 6, 1e-6,
                               np.array([[fo.I32_MIN, fo.I32_MAX, 0, -5, fo.I32_MAX, fo.I32_MIN + 1]], np.int32)),
                              ("softmax_q15_equal", 1, 51, 0.05, np.full((1, 51), 77, np.int32)),
                              ("softmax_q15_attention_like", 3, 51, 0.002, None)]:
    reseed(cid)
    x = i32((rows, n), -3000, 3000) if x is None else x
    m, sh = sm_params(s_in)
    case(cid, "softmax_q15", [rows, n, m, sh], [x.ravel()], fo.softmax_q15(x, m, sh).ravel())


def inc_table(R):
    """inv_freq_k / (2 pi) in Q32 turns, inv_freq_k = 10000^(-2k/R) (doc/model.md "Forward", step 6)."""
    return np.array([int(round(10000 ** (-2 * k / R) / (2 * math.pi) * 2 ** 32)) for k in range(R // 2)], np.int64)


for cid, N, R in [("rotary_tables_q15_R8", 51, 8), ("rotary_tables_q15_R64_N3", 3, 64)]:
    inc = inc_table(R)
    c, s = fo.rotary_tables_q15(inc, N)
    case(cid, "rotary_tables_q15", [N, R], [inc.astype(np.uint32).view(np.int32)], np.concatenate([c.ravel(), s.ravel()]))


def tables(N, R):
    if R:
        return fo.rotary_tables_q15(inc_table(R), N)
    return np.zeros((N, 0), np.int16), np.zeros((N, 0), np.int16)


for cid, N, H, hd, R, x in [("rotary_s16_basic", 5, 2, 8, 4, None), ("rotary_s16_full", 4, 1, 6, 6, None),
                            ("rotary_s16_odd_heads3_hd10", 7, 3, 10, 6, None),
                            ("rotary_s16_saturate", 6, 1, 4, 4, np.full((6, 1, 4), -32768, np.int16))]:
    c, s = tables(N, R)
    if cid == "rotary_s16_saturate":  # 45 degrees: |a c - b s| = sqrt(2) * 32768
        c = np.full((N, R // 2), 23170, np.int16)
        s = np.full((N, R // 2), -23170, np.int16)
    reseed(cid)
    x = i16((N, H, hd)) if x is None else x
    case(cid, "rotary_s16", [N, H, hd, R], [x.ravel(), c.ravel(), s.ravel()], fo.rotary_s16(x, c, s, R).ravel())

for cid, N, D, H, R, shift, amp in [("attention_s16_basic", 5, 16, 2, 8, 8, 6000), ("attention_s16_len1", 1, 8, 1, 8, 8, 6000),
                                    ("attention_s16_norotary", 4, 12, 3, 0, 8, 6000),
                                    ("attention_s16_N11", 11, 32, 2, 8, 8, 6000),
                                    ("attention_s16_odd_N17_hd9", 17, 27, 3, 6, 8, 8000),
                                    ("attention_s16_extreme", 6, 16, 2, 8, 0, 32767)]:
    reseed(cid)
    qkv = i16((N, 3 * D), -amp, amp)
    if cid == "attention_s16_extreme":
        qkv = np.where(qkv > 0, 32767, -32768).astype(np.int16)
    c, s = tables(N, R)
    s_q = s_k = 4.0 / 32767
    smm, sms = sm_params(s_q * s_k * 2 ** shift / math.sqrt(D // H))
    am, ae = qm(3.0 / 32767 / (32768 * 2.5 / 32767))
    out = fo.attention_s16(qkv, c, s, H, R, shift, smm, sms, am, ae)
    case(cid, "attention_s16", [N, D, H, R, shift, smm, sms, am, ae], [qkv.ravel(), c.ravel(), s.ravel()], out.ravel())

# ---- the editing backward's block-floating kernels --------------------------------------------
reseed("bf_renorm")
for cid, g in [("bf_renorm_s32_left", i32(37, -3000, 3000)), ("bf_renorm_s32_right", i32(41)),
               ("bf_renorm_s32_exact", np.array([(1 << 27) + 5, -3, 0, 17], np.int32)),
               ("bf_renorm_s32_zero", np.zeros(5, np.int32)),
               ("bf_renorm_s32_extreme", np.array([fo.I32_MIN, fo.I32_MAX, -1, 1, 3], np.int32))]:
    out, e = fo.bf_renorm(g, -12)
    case(cid, "bf_renorm_s32", [len(g), -12], [g], np.array(out + [e], np.int32))


def bf_scale_case(cid, C, T, pc1, pc2, m2, extra, zero=()):
    reseed(cid)
    g = i32((C * T,), -(1 << 27), 1 << 27)
    n1, n2 = (C if pc1 else 1), (C if pc2 else 1)
    m1 = i32(n1, 1 << 30, fo.I32_MAX)
    x1 = rng.integers(-20, 10, n1).astype(np.int32)
    for z in zero:
        m1[z] = 0
    mm2 = i32(n2, 1 << 30, fo.I32_MAX) if m2 else empty(np.int32)
    xx2 = rng.integers(-20, 10, n2).astype(np.int32) if m2 else empty(np.int32)
    out, e = fo.bf_scale_rows(g, C, T, m1, x1, mm2 if m2 else None, xx2 if m2 else None, pc1, pc2, extra, -30)
    case(cid, "bf_scale_rows_s32", [C, T, -30, pc1, pc2, extra], [g, m1, x1, mm2, xx2], np.array(out + [e], np.int32))


bf_scale_case("bf_scale_rows_s32_per_channel", 7, 9, 1, 0, False, 0)
bf_scale_case("bf_scale_rows_s32_two_pairs", 5, 6, 1, 1, True, 15)
bf_scale_case("bf_scale_rows_s32_scalar_pairs", 3, 11, 0, 0, True, 15)
bf_scale_case("bf_scale_rows_s32_zero_mults", 6, 4, 1, 0, False, 0, zero=(1, 4))
bf_scale_case("bf_scale_rows_s32_all_zero", 1, 5, 0, 0, False, 0, zero=(0,))


def bf_conv_case(cid, Cin, T, Cout, K, pad, dil, u=None, w=None):
    reseed(cid)
    Tout = fo.conv_out_len(T, K, 1, pad, dil)
    u = i32((Cout, Tout), -(1 << 27), 1 << 27) if u is None else u
    w = i8((Cout, Cin, K)) if w is None else w
    out, e = fo.bf_conv1d_backward(u, w, T, pad, dil, 3)
    case(cid, "bf_conv1d_backward_s32", [Cin, T, Cout, K, pad, dil, 3], [u.ravel(), w.ravel()],
         np.array(out + [e], np.int32))


bf_conv_case("bf_conv1d_backward_s32_k3", 5, 12, 4, 3, 1, 1)
bf_conv_case("bf_conv1d_backward_s32_dil9", 3, 20, 6, 3, 9, 9)
bf_conv_case("bf_conv1d_backward_s32_k1", 7, 6, 5, 1, 0, 1)
bf_conv_case("bf_conv1d_backward_s32_len1", 2, 1, 3, 3, 1, 1)
reseed("bf_conv1d_backward_s32_extreme_data")
bf_conv_case("bf_conv1d_backward_s32_extreme", 4, 5, 3, 3, 1, 1, u=np.full((3, 5), fo.I32_MIN, np.int32),
             w=np.full((3, 4, 3), -128, np.int8))
reseed("bf_conv1d_backward_s32_small_data")
bf_conv_case("bf_conv1d_backward_s32_no_shift", 3, 9, 2, 3, 1, 1, u=i32((2, 9), -50, 50), w=i8((2, 3, 3), -5, 5))

reseed("bf_act_backward")
g = np.concatenate([np.array([fo.I32_MIN, fo.I32_MAX, 0, -1, 1], np.int32), i32(96)])
mask = rng.integers(0, 2, len(g)).astype(np.int8)
case("bf_act_backward_s32_relu", "bf_act_backward_s32", [len(g), 1, 0, 0, 3], [g, mask],
     np.array(fo.bf_act_backward(g, mask, 1, 0, 0), np.int32))
lm, le = qm(0.01)
case("bf_act_backward_s32_leaky", "bf_act_backward_s32", [len(g), 2, lm, le, 5], [g, mask],
     np.array(fo.bf_act_backward(g, mask, 2, lm, le), np.int32))
reseed("bf_add")
for cid, ea, eb, a, b in [("bf_add_s32_basic", -30, -33, i32(29, -(1 << 27), 1 << 27), i32(29, -(1 << 27), 1 << 27)),
                          ("bf_add_s32_far", -10, -80, i32(9, -(1 << 27), 1 << 27), i32(9, -(1 << 27), 1 << 27)),
                          ("bf_add_s32_saturate", 0, 0, np.full(4, fo.I32_MAX, np.int32), np.full(4, fo.I32_MAX, np.int32))]:
    out, e = fo.bf_add(a, ea, b, eb)
    case(cid, "bf_add_s32", [len(a), ea, eb], [a, b], np.array(out + [e], np.int32))
reseed("bf_upsample2_backward")
gu = np.concatenate([np.array([fo.I32_MAX, fo.I32_MAX, fo.I32_MIN, fo.I32_MIN], np.int32), i32(6 * 14 - 4)])
case("bf_upsample2_backward_s32", "bf_upsample2_backward_s32", [6, 7], [gu], fo.bf_upsample2_backward(gu, 6, 7).ravel())

# ---- math -------------------------------------------------------------------------
reseed("sincos")
ph = np.concatenate([np.array([0, 1, 1 << 30, 1 << 31, 3 << 30, (1 << 32) - 1, (1 << 30) - 1, (1 << 30) + 1,
                               1 << 22, (1 << 22) - 1, 0x12345678], np.int64), rng.integers(0, 1 << 32, 189, dtype=np.int64)])
case("sincos_q15", "sincos_q15", [len(ph)], [ph.astype(np.uint32).view(np.int32)],
     np.concatenate([np.array([fo.sin_q15(int(p)) for p in ph], np.int16), np.array([fo.cos_q15(int(p)) for p in ph], np.int16)]))

for cid, t, w in [("fourier_q15_t999", 999, None), ("fourier_q15_t0", 0, None), ("fourier_q15_t500", 500, None),
                  ("fourier_q15_extreme_w", 999, np.array([fo.I32_MAX, fo.I32_MIN, 1, -1, 0, 1 << 26, -(1 << 26), 3 << 25], np.int32))]:
    reseed(cid)
    w = np.round(rng.standard_normal(16) * (1 << 26)).astype(np.int32) if w is None else w
    case(cid, "fourier_q15", [len(w), t], [w], fo.fourier_q15(t, w))

reseed("isqrt")
sq = [0, 1, 2, 3, 4, 15, 16, 17, 65535 ** 2, 65535 ** 2 - 1, 65535 ** 2 + 1, (1 << 32) - 1, 1 << 31, (1 << 31) - 1]
sq += [v * v for v in rng.integers(0, 65536, 40).tolist()] + [v * v - 1 for v in rng.integers(1, 65536, 40).tolist()]
sq += rng.integers(0, 1 << 32, 100).tolist()
v = np.array(sq, np.int64)
case("isqrt32", "isqrt32", [len(v)], [v], np.array([math.isqrt(int(u)) for u in sq], np.int32))
sq = [0, 1, 2, 3, (1 << 63) - 1, 1 << 62, (1 << 62) - 1, ((1 << 32) - 1) ** 2, ((1 << 32) - 1) ** 2 - 1, (1 << 64) - 1,
      1 << 63]
sq += [u * u for u in rng.integers(0, 1 << 32, 40, dtype=np.uint64).tolist()]
sq += [u * u - 1 for u in rng.integers(1, 1 << 32, 40, dtype=np.uint64).tolist()]
sq += rng.integers(0, 1 << 63, 60, dtype=np.int64).tolist()
v = np.array([u if u < (1 << 63) else u - (1 << 64) for u in sq], np.int64)  # uint64 bit patterns
case("isqrt64", "isqrt64", [len(v)], [v], np.array([math.isqrt(int(u)) for u in sq], np.int64))
iv = [1, 2, 3, 4, 5, 1 << 60, (1 << 62) - 1, 1 << 62, (1 << 63) - 1, 10 ** 12] + rng.integers(1, 1 << 55, 90, dtype=np.int64).tolist()
mk = [fo.inv_sqrt_q31(u) for u in iv]
case("inv_sqrt_q31", "inv_sqrt_q31", [len(iv)], [np.array(iv, np.int64)],
     np.array([m for m, _ in mk] + [k for _, k in mk], np.int32))
f = np.concatenate([np.array([0, 1, 1023, 1024, 1025, 65535, 32768], np.int32), rng.integers(0, 65536, 293).astype(np.int32)])
case("exp2_neg_q30", "exp2_neg_q30", [len(f)], [f], np.array([fo.exp2_neg_q30(int(u)) for u in f], np.int32))
reseed("exp2_q16")
t = np.concatenate([np.array([0, 1, -1, 65535, 65536, -65536, 14 << 16, (15 << 16) - 1, 15 << 16, -(16 << 16),
                              -(17 << 16), -(48 << 16) - 1, fo.I32_MAX, fo.I32_MIN], np.int32),
                    i32(286, -(20 << 16), 16 << 16)])
case("exp2_q16", "exp2_q16", [len(t)], [t], np.array([fo.exp2_q16(int(u)) for u in t], np.int32))
reseed("vae_sample_q16")
mu = np.concatenate([np.array([fo.I32_MAX, fo.I32_MIN, 0, 0, 0], np.int32), i32(195, -(4 << 16), 4 << 16)])
lv = np.concatenate([np.array([fo.I32_MAX, fo.I32_MAX, 0, fo.I32_MIN, 20 << 16], np.int32), i32(195, -(10 << 16), 4 << 16)])
nz = np.concatenate([np.array([fo.I32_MAX, fo.I32_MIN, 1 << 16, 6 << 16, -(6 << 16)], np.int32), i32(195, -(6 << 16), 6 << 16)])
case("vae_sample_q16", "vae_sample_q16", [len(mu)], [mu, lv, nz], fo.vae_sample_q16(mu, lv, nz))
case("table_exp2", "table_exp2", [], [], np.array(fo.EXP2, np.int32))
case("table_sin", "table_sin", [], [], np.array(fo.SIN, np.int16))

# ---- sampler ------------------------------------------------------------------------
betas = [(math.sqrt(0.00085) + i / 999 * (math.sqrt(0.012) - math.sqrt(0.00085))) ** 2 for i in range(1000)]
ab, p = [], 1.0
for bt in betas:
    p *= 1 - bt
    ab.append(p)


def q30(v):
    return int(round(v * (1 << 30)))


def q26(v):
    return int(round(v * (1 << 26)))


reseed("sampler")
z16 = np.concatenate([np.array([fo.I32_MAX, fo.I32_MIN, 0, 1, -1], np.int32), i32(95, -(6 << 16), 6 << 16)])
e16 = np.concatenate([np.array([fo.I32_MIN, fo.I32_MAX, 0, -1, 1], np.int32), i32(95, -(6 << 16), 6 << 16)])
for cid, scale in [("cfg_q16_s11", 11 << 16), ("cfg_q16_s7", 7 << 16), ("cfg_q16_s1", 1 << 16)]:
    case(cid, "cfg_q16", [len(z16), scale], [z16, e16], fo.cfg_q16(z16, e16, scale))
for cid, t, tp in [("ddim_step_q16_t999", 999, 979), ("ddim_step_q16_t19", 19, 0), ("ddim_step_q16_t519", 519, 499)]:
    c_eps, c_inv = q30(math.sqrt(1 - ab[t])), q26(1 / math.sqrt(ab[t]))
    a_prev, b_prev = q30(math.sqrt(ab[tp])), q30(math.sqrt(1 - ab[tp]))
    z0, zp = fo.ddim_step_q16(z16, e16, c_eps, c_inv, a_prev, b_prev)
    case(cid, "ddim_step_q16", [len(z16), c_eps, c_inv, a_prev, b_prev], [z16, e16], np.concatenate([z0, zp]))
for cid, a_, b_ in [("axpby_q30_renoise", q30(math.sqrt(ab[999] / ab[979])), q30(math.sqrt(1 - ab[999] / ab[979]))),
                    ("axpby_q30_extreme", fo.I32_MIN, fo.I32_MIN)]:
    case(cid, "axpby_q30", [len(z16), a_, b_], [z16, e16], fo.axpby_q30(a_, z16, b_, e16))

# ---- write ------------------------------------------------------------------------------
os.makedirs(OUT, exist_ok=True)
for fn in os.listdir(OUT):
    if fn.endswith(".npy") or fn == "MANIFEST.tsv":
        os.remove(os.path.join(OUT, fn))
ids = set()
rows = ["# id\tkernel\tn_in\trounding\tversion\trule\tsha256(params,in...,out)"]
for cid, kernel, params, inputs, out in cases:
    assert cid not in ids, cid
    ids.add(cid)
    files = [("params", np.array(params, np.int32))] + [(f"in{i}", a) for i, a in enumerate(inputs)] + [("out", out)]
    shas = []
    for role, arr in files:
        arr = np.ascontiguousarray(np.asarray(arr).ravel())
        assert arr.dtype in (np.int8, np.int16, np.int32, np.int64), (cid, role, arr.dtype)
        path = os.path.join(OUT, f"{cid}.{role}.npy")
        np.save(path, arr)
        with open(path, "rb") as fh:
            shas.append(hashlib.sha256(fh.read()).hexdigest())
    rows.append(f"{cid}\t{kernel}\t{len(inputs)}\t{fo.ROUNDING}\t{fo.VECTOR_VERSION}\texact\t{','.join(shas)}")
with open(os.path.join(OUT, "MANIFEST.tsv"), "w") as fh:
    fh.write("\n".join(rows) + "\n")
print(f"{len(cases)} vectors written to {OUT}")
