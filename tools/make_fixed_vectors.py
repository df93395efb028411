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

# ---- conv1d_s8 --------------------------------------------------------------


def conv_case(cid, Cin, T, Cout, K, stride, pad, dil, in_zp, out_zp, lo=-128, hi=127, bias=True, scale=(1e-3, 3e-2),
              x=None, w=None, mult=None):
    reseed(cid)
    x = i8((Cin, T)) if x is None else x
    w = i8((Cout, Cin, K), -127, 127) if w is None else w
    bb = i32(Cout, -20000, 20000) if bias else None
    m, sh = per_channel(Cout, *scale) if mult is None else mult
    out = fo.conv1d_s8(x, w, bb, m, sh, stride, pad, dil, in_zp, out_zp, lo, hi)
    case(cid, "conv1d_s8", [Cin, T, Cout, K, stride, pad, dil, in_zp, out_zp, lo, hi, int(bias)],
         [x.ravel(), w.ravel(), bb if bias else empty(np.int32), m, sh], out.ravel())


conv_case("conv1d_s8_k3", 5, 12, 4, 3, 1, 1, 1, -3, 5)
conv_case("conv1d_s8_down_k4s2", 6, 16, 3, 4, 2, 1, 1, 7, -2)
conv_case("conv1d_s8_dil9_T7", 3, 7, 2, 3, 1, 9, 9, -128, 0)
conv_case("conv1d_s8_len1", 4, 1, 3, 3, 1, 1, 1, 10, -10)
conv_case("conv1d_s8_k1_relu_nobias", 8, 5, 6, 1, 1, 0, 1, -20, -128, lo=-128 + 0, hi=127, bias=False)
conv_case("conv1d_s8_fused_relu", 4, 9, 3, 3, 1, 1, 1, 3, -40, lo=-40, hi=127)
conv_case("conv1d_s8_s3d2_corner", 3, 11, 2, 3, 3, 0, 2, 0, 0)  # last tap lands on t = T-1 exactly
conv_case("conv1d_s8_saturate", 6, 8, 4, 3, 1, 1, 1, -128, 127,
          x=np.where(i8((6, 8)) > 0, 127, -128).astype(np.int8), w=np.where(i8((4, 6, 3)) > 0, 127, -127).astype(np.int8),
          scale=(0.5, 4.0))
conv_case("conv1d_s8_posshift", 2, 6, 3, 3, 1, 1, 1, 1, 0, scale=(1.5, 40.0), x=i8((2, 6), -3, 3),
          w=i8((3, 2, 3), -2, 2))
conv_case("conv1d_s8_zero_input", 3, 6, 3, 3, 1, 1, 1, -7, 3, x=np.full((3, 6), -7, np.int8))
conv_case("conv1d_s8_wide_pad", 2, 3, 2, 4, 2, 3, 1, 5, 1)

# ---- linear_s8 / linear_s16 ----------------------------------------------------


def lin_case(cid, N, Din, Dout, in_zp, out_zp, lo=-128, hi=127, bias=True, scale=(1e-3, 2e-2), x=None, w=None):
    reseed(cid)
    x = i8((N, Din)) if x is None else x
    w = i8((Dout, Din), -127, 127) if w is None else w
    bb = i32(Dout, -30000, 30000) if bias else None
    m, sh = per_channel(Dout, *scale)
    out = fo.linear_s8(x, w, bb, m, sh, in_zp, out_zp, lo, hi)
    case(cid, "linear_s8", [N, Din, Dout, in_zp, out_zp, lo, hi],
         [x.ravel(), w.ravel(), bb if bias else empty(np.int32), m, sh], out.ravel())


lin_case("linear_s8_basic", 3, 17, 5, -5, 9)
lin_case("linear_s8_1x1", 1, 1, 1, 0, 0, scale=(0.3, 0.5))
lin_case("linear_s8_nobias_zp-128", 4, 32, 7, -128, -128, bias=False)
lin_case("linear_s8_saturate", 2, 64, 4, 127, 0, scale=(0.2, 2.0), x=np.full((2, 64), -128, np.int8),
         w=np.full((4, 64), 127, np.int8))
lin_case("linear_s8_fused_relu", 5, 24, 6, 2, -17, lo=-17)


def lin816_case(cid, N, Din, Dout, in_zp, lo=-32768, hi=32767, bias=True, scale=(0.05, 2.0), x=None):
    reseed(cid)
    x = i8((N, Din)) if x is None else x
    w = i8((Dout, Din), -127, 127)
    bb = i32(Dout, -30000, 30000) if bias else None
    m, sh = per_channel(Dout, *scale)
    out = fo.linear_s8_s16(x, w, bb, m, sh, in_zp, lo, hi)
    case(cid, "linear_s8_s16", [N, Din, Dout, in_zp, lo, hi],
         [x.ravel(), w.ravel(), bb if bias else empty(np.int32), m, sh], out.ravel())


lin816_case("linear_s8_s16_basic", 3, 40, 6, -9)
lin816_case("linear_s8_s16_saturate", 2, 64, 3, -128, scale=(4.0, 30.0), x=np.full((2, 64), 127, np.int8))
lin816_case("linear_s8_s16_len1_nobias", 1, 1, 2, 5, bias=False)


def lin16_case(cid, N, Din, Dout, lo=-32768, hi=32767, bias=True, scale=(1e-4, 5e-3), x=None):
    reseed(cid)
    x = i16((N, Din)) if x is None else x
    w = i8((Dout, Din), -127, 127)
    bb = rng.integers(-(1 << 36), 1 << 36, Dout, dtype=np.int64) if bias else None
    m, sh = per_channel(Dout, *scale)
    out = fo.linear_s16(x, w, bb, m, sh, lo, hi)
    case(cid, "linear_s16", [N, Din, Dout, lo, hi], [x.ravel(), w.ravel(), bb if bias else empty(np.int64), m, sh],
         out.ravel())


lin16_case("linear_s16_basic", 4, 33, 6)
lin16_case("linear_s16_nobias_len1", 1, 1, 3, bias=False, scale=(0.5, 8.0))
lin16_case("linear_s16_saturate", 2, 48, 4, scale=(0.05, 1.0), x=np.full((2, 48), 32767, np.int16))
lin16_case("linear_s16_clamp", 3, 20, 5, lo=-1000, hi=1000, scale=(1e-3, 1e-2))

# ---- elementwise ------------------------------------------------------------------
reseed("elementwise")
x = np.arange(-128, 128, dtype=np.int64).astype(np.int8)
case("relu_s8_zp-5", "relu_s8", [256, -5], [x], fo.relu_s8(x, -5))
for cid, in_zp, out_zp, s_in, s_out in [("leaky_relu_s8_basic", -3, 4, 0.05, 0.04), ("leaky_relu_s8_zp-128", -128, -128, 0.02, 0.03)]:
    reseed(cid)
    mp, ep = qm(s_in / s_out)
    mn, en = qm(0.01 * s_in / s_out)
    case(cid, "leaky_relu_s8", [256, in_zp, out_zp, mp, ep, mn, en], [x], fo.leaky_relu_s8(x, in_zp, out_zp, mp, ep, mn, en))
u = i8((5, 7))
case("upsample2_s8", "upsample2_s8", [5, 7], [u.ravel()], fo.upsample2_s8(u).ravel())
u = i8((1, 1))
case("upsample2_s8_len1", "upsample2_s8", [1, 1], [u.ravel()], fo.upsample2_s8(u).ravel())


def table(fn, s_in, zp_in, s_out, zp_out):
    """A 256-entry s8 table of fn (what the quantiser builds)."""
    return np.array([fo.sat(int(round(fn((q - zp_in) * s_in) / s_out)) + zp_out, 8) for q in range(-128, 128)], np.int8)


sigmoid = lambda v: 1.0 / (1.0 + math.exp(-v))  # noqa: E731
silu = lambda v: v * sigmoid(v)  # noqa: E731
tab = table(sigmoid, 0.06, -4, 1.0 / 256, -128)
xx = i8(300)
case("lut_s8_sigmoid", "lut_s8", [300], [xx, tab], fo.lut_s8(xx, tab))
s_in, zp_in = 0.05, 3
s_silu, zp_silu = 0.03, -100
stab = table(silu, s_in, zp_in, s_silu, zp_silu)
for cid, N, H, s_out, zp_out in [("swiglu_s8_basic", 3, 10, 0.02, 5), ("swiglu_s8_saturate", 2, 8, 0.002, -1)]:
    reseed(cid)
    inp = i8((N, 2 * H))
    m, sh = qm(s_in * s_silu / s_out)
    case(cid, "swiglu_s8", [N, H, zp_in, zp_silu, m, sh, zp_out], [inp.ravel(), stab],
         fo.swiglu_s8(inp, stab, zp_in, zp_silu, m, sh, zp_out).ravel())


def add_case(cid, kernel, n, sa, sb, so, za, zb, zo, ls, lo, hi, dtype):
    reseed(cid)
    # TFLM's scales: twice the larger input scale is the common scale
    twice = 2 * max(sa, sb)
    am, ae = qm(sa / twice)
    bm, be = qm(sb / twice)
    om, oe = qm(twice / ((1 << ls) * so))
    if dtype == np.int8:
        a, b = i8(n), i8(n)
        params = [n, za, am, ae, zb, bm, be, ls, zo, om, oe, lo, hi]
    else:
        a, b = i16(n), i16(n)
        params = [n, am, ae, bm, be, ls, om, oe, lo, hi]
    case(cid, kernel, params, [a, b], fo.add(a, b, za, am, ae, zb, bm, be, ls, zo, om, oe, lo, hi, dtype))


add_case("add_s8_basic", "add_s8", 200, 0.05, 0.02, 0.06, -3, 10, 2, 20, -128, 127, np.int8)
add_case("add_s8_saturate", "add_s8", 100, 0.5, 0.5, 0.1, 127, -128, 0, 20, -128, 127, np.int8)
add_case("add_s16_basic", "add_s16", 200, 1e-3, 3e-4, 1.2e-3, 0, 0, 0, 15, -32768, 32767, np.int16)
add_case("add_s16_saturate", "add_s16", 100, 1e-3, 1e-3, 2e-4, 0, 0, 0, 15, -32768, 32767, np.int16)

reseed("requantize")
x = np.concatenate([np.array(edge32, np.int32), i32(184, -(1 << 20), 1 << 20)])
for cid, kernel, ms, zp, lo, hi, dt in [("requantize_s8_basic", "requantize_s8", 1e-4, -7, -128, 127, np.int8),
                                        ("requantize_s8_posshift", "requantize_s8", 3.0, 0, -100, 100, np.int8),
                                        ("requantize_s16_basic", "requantize_s16", 0.01, 0, -32768, 32767, np.int16)]:
    m, sh = qm(ms)
    params = [len(x), m, sh, zp, lo, hi] if dt == np.int8 else [len(x), m, sh, lo, hi]
    case(cid, kernel, params, [x], fo.requantize(x, m, sh, zp, lo, hi, dt))

# ---- layernorm ------------------------------------------------------------------


def ln_case(cid, N, D, eps_q, s_g, s_out, out_zp, out_bits, beta=False, x=None):
    reseed(cid)
    x = i16((N, D), -20000, 20000) if x is None else x
    gamma = i16(D, 1000, 30000)
    bt = rng.integers(-(1 << 24), 1 << 24, D, dtype=np.int64) if beta else None
    m, sh = qm(s_g / (4096 * s_out))
    out = fo.layernorm_s16(x, gamma, bt, eps_q, m, sh, out_zp, out_bits)
    kernel = "layernorm_s16_s8" if out_bits == 8 else "layernorm_s16"
    params = [N, D, eps_q, m, sh] + ([out_zp] if out_bits == 8 else [])
    case(cid, kernel, params, [x.ravel(), gamma, bt if beta else empty(np.int64)], out.ravel())


ln_case("layernorm_s16_s8_basic", 3, 32, 10, 1e-4, 0.03, -6, 8)
ln_case("layernorm_s16_s8_beta", 2, 48, 0, 1e-4, 0.03, 4, 8, beta=True)
ln_case("layernorm_s16_s8_D1", 2, 1, 0, 1e-4, 0.03, 0, 8)
ln_case("layernorm_s16_s8_constant_eps", 2, 16, 1000, 1e-4, 0.03, 0, 8, x=np.full((2, 16), 1234, np.int16))
ln_case("layernorm_s16_s8_extreme", 2, 64, 1, 1e-4, 0.01, 0, 8,
        x=np.where(i16((2, 64)) > 0, 32767, -32768).astype(np.int16))
ln_case("layernorm_s16_basic", 4, 40, 5, 1e-4, 1e-3, 0, 16)
ln_case("layernorm_s16_small_var", 2, 24, 0, 1e-4, 1e-3, 0, 16, x=i16((2, 24), 100, 103))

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

for cid, N, H, hd, R, x in [("rotary_s8_basic", 5, 2, 8, 4, None), ("rotary_s8_full", 4, 1, 6, 6, None),
                            ("rotary_s8_saturate", 6, 1, 4, 4, np.full((6, 1, 4), -128, np.int8))]:
    c, s = fo.rotary_tables_q15(inc_table(R), N)
    if cid == "rotary_s8_saturate":  # 45 degrees: |a c - b s| = sqrt(2) * 128
        c = np.full((N, R // 2), 23170, np.int16)
        s = np.full((N, R // 2), -23170, np.int16)
    reseed(cid)
    x = i8((N, H, hd)) if x is None else x
    case(cid, "rotary_s8", [N, H, hd, R], [x.ravel(), c.ravel(), s.ravel()], fo.rotary_s8(x, c, s, R).ravel())

for cid, N, D, H, R in [("attention_s8_basic", 5, 16, 2, 8), ("attention_s8_len1", 1, 8, 1, 8),
                        ("attention_s8_norotary", 4, 12, 3, 0), ("attention_s8_N11", 11, 32, 2, 8)]:
    reseed(cid)
    qkv = i8((N, 3 * D), -60, 60)
    if R:
        c, s = fo.rotary_tables_q15(inc_table(R), N)
    else:
        c, s = np.zeros((N, 0), np.int16), np.zeros((N, 0), np.int16)
    s_q = s_k = 0.05
    smm, sms = sm_params(s_q * s_k / math.sqrt(D // H))
    om, oe = qm(0.04 / (32768 * 0.03))
    out = fo.attention_s8(qkv, c, s, H, R, smm, sms, om, oe, -3)
    case(cid, "attention_s8", [N, D, H, R, smm, sms, om, oe, -3], [qkv.ravel(), c.ravel(), s.ravel()], out.ravel())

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
