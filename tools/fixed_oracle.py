#!/usr/bin/python3
"""fixed_oracle.py -- the independent oracle of the integer kernels of fixed/.

Every kernel of fixed/fixed_kernels.h is restated here from its written
definition (the header comments and doc/fixed-point.md), with Python's
unbounded integers and numpy int64 arrays: no float ever touches a kernel
value.  The only floating point is in the *tables* (2^(-j/64), sin(j pi/512)),
which are computed with 60-digit Decimal arithmetic, and in the vector
generator's choice of scales (tools/make_fixed_vectors.py), which only picks
integer parameters.

Written from the definitions, not from the C: e.g. the convolution pads the
input with its zero point and slices it, sums use numpy int64 matmuls, square
roots use math.isqrt, divisions are Python floor divisions.

    /usr/bin/python3 tools/fixed_oracle.py --emit-c-tables fixed/   # writes fixed/tables_*.inc
    /usr/bin/python3 tools/fixed_oracle.py --selftest
    /usr/bin/python3 tools/fixed_oracle.py --accuracy   # the accuracy table of doc/fixed-point-measured.md
"""
import math
import sys
from decimal import Decimal, getcontext

import numpy as np

ROUNDING = "double-rounding-v1"
ROUNDING_ID = 1
VECTOR_VERSION = 1

I32_MIN, I32_MAX = -(1 << 31), (1 << 31) - 1
I64_MIN, I64_MAX = -(1 << 63), (1 << 63) - 1


# ---- integer primitives (the TensorFlow Lite / CMSIS-NN int8 conventions, doc/fixed-point.md) -----------

def clamp(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


def sat(v, bits):
    return clamp(v, -(1 << (bits - 1)), (1 << (bits - 1)) - 1)


def div_toward_zero(a, b):
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q


def srdhm(a, b, bits=32):
    """SaturatingRoundingDoublingHighMul on an a of `bits` bits, b int32."""
    if bits == 32 and a == I32_MIN and b == I32_MIN:
        return I32_MAX
    ab = a * b
    nudge = (1 << 30) if ab >= 0 else 1 - (1 << 30)
    return sat(div_toward_zero(ab + nudge, 1 << 31), bits)


def rdbpot(x, e):
    """x / 2^e to nearest, ties away from zero (gemmlowp's RoundingDivideByPOT)."""
    if e == 0:
        return x
    mask = (1 << e) - 1
    rem = x & mask                      # Python: the non-negative remainder
    threshold = (mask >> 1) + (1 if x < 0 else 0)
    return (x >> e) + (1 if rem > threshold else 0)   # >> is floor division


def mbqm(x, q, shift, bits=32):
    """Double rounding: RDBPOT(SRDHM(sat(x * 2^max(shift,0)), q), max(-shift,0))."""
    left, right = max(shift, 0), max(-shift, 0)
    return sat(rdbpot(srdhm(sat(x << left, bits), q, bits), right), 32)


def quantize_multiplier(m):
    """A real multiplier -> (Q31 mantissa, shift): frexp, round half away from zero.
    (Vector generation only: it picks the integers the kernels receive.)"""
    if m == 0:
        return 0, 0
    mant, e = math.frexp(m)
    q = int(Decimal(mant * (1 << 31)).to_integral_value(rounding="ROUND_HALF_UP"))
    if q == 1 << 31:
        q //= 2
        e += 1
    if e < -31:
        return 0, 0
    return q, e


# ---- tables (Decimal, 60 digits) --------------------------------------------

getcontext().prec = 60
PI = Decimal("3.14159265358979323846264338327950288419716939937510582097494459")


def _round_half_away(d):
    return int(d.to_integral_value(rounding="ROUND_HALF_UP")) if d >= 0 else -int((-d).to_integral_value(rounding="ROUND_HALF_UP"))


def _dsin(x):
    # Taylor series, |x| <= pi/2
    term, s, k = x, Decimal(0), 1
    while abs(term) > Decimal(10) ** -55:
        s += term
        term = -term * x * x / ((2 * k) * (2 * k + 1))
        k += 1
    return s


def exp2_table():
    return [_round_half_away((Decimal(2) ** (Decimal(-j) / 64)) * (1 << 30)) for j in range(65)]


def sin_table():
    return [min(_round_half_away(_dsin(PI * j / 512) * 32768), 32767) for j in range(257)]


EXP2 = exp2_table()
SIN = sin_table()
LOG2E_HALF_Q30 = _round_half_away(1 / Decimal(2).ln() / 2 * (1 << 30))  # log2(e)/2 in Q30


def exp2_neg_q30(f):
    j, r = f >> 10, f & 1023
    a, b = EXP2[j], EXP2[j + 1]
    return a - rdbpot((a - b) * r, 10)


def exp2_q16(t):
    """2^(t/65536) in Q16."""
    n, f = t >> 16, t & 0xFFFF
    v = (1 << 30) if f == 0 else 2 * exp2_neg_q30(65536 - f)
    if n >= 14:
        return sat(v << (n - 14), 32)
    return rdbpot(v, 14 - n) if 14 - n <= 62 else 0


def vae_sample_q16(mu, logvar, noise):
    out = []
    for m, lv, nz in zip(mu.tolist(), logvar.tolist(), noise.tolist()):
        t = sat(rdbpot(lv * LOG2E_HALF_Q30, 30), 32)
        out.append(sat(m + rdbpot(exp2_q16(t) * nz, 16), 32))
    return np.array(out, dtype=np.int32)


def _sin_quarter(w):
    j = w >> 22
    if j >= 256:
        return SIN[256]
    frac = (w >> 6) & 0xFFFF
    return SIN[j] + rdbpot((SIN[j + 1] - SIN[j]) * frac, 16)


def sin_q15(phase):
    phase %= 1 << 32
    quad, w = phase >> 30, phase & ((1 << 30) - 1)
    v = _sin_quarter(w if quad in (0, 2) else (1 << 30) - w)
    return v if quad < 2 else -v


def cos_q15(phase):
    return sin_q15(phase + (1 << 30))


def inv_sqrt_q31(v):
    """1/sqrt(v) = m * 2^-k; returns (m, k)."""
    v = max(v, 1)
    e = 0
    if v >= 1 << 62:
        v >>= 2
        e = -2
    while v < 1 << 60:
        v <<= 2
        e += 2
    sq = math.isqrt(v)
    m = min((2 ** 61 + sq // 2) // sq, I32_MAX)
    return m, 61 - e // 2


# ---- kernels ------------------------------------------------------------

def conv_out_len(T, K, stride, pad, dil):
    span = T + 2 * pad - dil * (K - 1) - 1
    return 0 if span < 0 else span // stride + 1


def shift64(x, sh):
    """x * 2^sh for any sh: RDBPOT right (0 from 63 bits down), saturating left (requant.h shift_s64)."""
    if sh >= 0:
        return sat(x << min(sh, 63), 64)
    if sh <= -63:
        return 0
    return rdbpot(x, -sh)


def requant_out(acc, bias_o, m, sh, lo, hi):
    """The epilogue of linear / conv: clamp(mbqm64(sat64(acc + bias), m, sh), lo, hi)."""
    if bias_o is not None:
        acc = sat(acc + int(bias_o), 64)
    return clamp(mbqm(acc, int(m), int(sh), bits=64), lo, hi)


def act(v, kind, lm, le):
    """fx_act_kind: 0 none, 1 ReLU, 2 LeakyReLU with slope (lm, le) on v < 0."""
    if v >= 0 or kind == 0:
        return v
    return mbqm(v, lm, le) if kind == 2 else 0


def linear_s16(x, w, bias, mult, shift, lo, hi, dtype=np.int16):
    """x (N, Din) int16, w (Dout, Din) -> (N, Dout) int16 (or int32 for linear_s16_s32)."""
    acc = x.astype(np.int64) @ w.astype(np.int64).T  # (N, Dout), exact: |.| < 2^22 * Din
    N, Dout = acc.shape
    out = np.empty((N, Dout), dtype=dtype)
    for n in range(N):
        for o in range(Dout):
            out[n, o] = requant_out(int(acc[n, o]), None if bias is None else bias[o], mult[o], shift[o], lo, hi)
    return out


def conv1d_s16(x, w, bias, mult, shift, stride, pad, dil, lo, hi, kind=0, lm=0, le=0, dtype=np.int16):
    """x (Cin, T) int16, w (Cout, Cin, K) -> (Cout, Tout): zero padding, then the epilogue
    and the fused activation."""
    Cin, T = x.shape
    Cout, _, K = w.shape
    Tout = conv_out_len(T, K, stride, pad, dil)
    xp = np.zeros((Cin, T + 2 * pad), dtype=np.int64)  # padding = 0 (zp 0)
    xp[:, pad:pad + T] = x
    acc = np.zeros((Cout, Tout), dtype=np.int64)
    for k in range(K):
        cols = xp[:, k * dil: k * dil + stride * (Tout - 1) + 1: stride]  # (Cin, Tout)
        acc += w[:, :, k].astype(np.int64) @ cols
    out = np.empty((Cout, Tout), dtype=dtype)
    for o in range(Cout):
        for t in range(Tout):
            v = requant_out(int(acc[o, t]), None if bias is None else bias[o], mult[o], shift[o], lo, hi)
            out[o, t] = act(v, kind, lm, le)
    return out


def act_s16(x, kind, lm, le):
    return np.array([act(int(v), kind, lm, le) for v in x], dtype=np.int16)


def upsample2_s16(x):
    return np.repeat(x, 2, axis=1)


def add(a, b, a_zp, a_m, a_e, b_zp, b_m, b_e, ls, out_zp, out_m, out_e, lo, hi, dtype):
    out = []
    for u, v in zip(a.tolist(), b.tolist()):
        su = mbqm(sat((u - a_zp) << ls, 32), a_m, a_e)
        sv = mbqm(sat((v - b_zp) << ls, 32), b_m, b_e)
        out.append(clamp(sat(mbqm(sat(su + sv, 32), out_m, out_e) + out_zp, 32), lo, hi))
    return np.array(out, dtype=dtype)


def requantize(x, mult, shift, zp, lo, hi, dtype):
    return np.array([clamp(sat(mbqm(int(v), mult, shift) + zp, 32), lo, hi) for v in x], dtype=dtype)


def layernorm_s16(x, gamma, beta, eps_q, mult, shift):
    """x (N, D) int16 -> (N, D) int16."""
    N, D = x.shape
    out = np.empty((N, D), dtype=np.int16)
    for n in range(N):
        row = [int(v) for v in x[n]]
        s1 = sum(row)
        V = D * sum(v * v for v in row) - s1 * s1 + D * D * eps_q
        if V > 0:
            m, k = inv_sqrt_q31(V)
            e = 43 - k
        for i, v in enumerate(row):
            z = mbqm(D * v - s1, m, e) if V > 0 else 0
            y = z * int(gamma[i])
            if beta is not None:
                y = sat(y + int(beta[i]), 64)
            out[n, i] = sat(mbqm(y, mult, shift, bits=64), 16)
    return out


def sigmoid_q15(x, t_m, t_e):
    """(2^31 + den/2) // den, den = 2^16 + exp2_q16(mbqm(-x, t_m, t_e)): sigmoid(x) in Q15."""
    den = 65536 + exp2_q16(mbqm(-x, t_m, t_e))
    return ((1 << 31) + den // 2) // den


def tanh_q15(x, t_m, t_e):
    """fx_tanh_q15: 2 sigmoid_q15(x; the doubled exponent) - 32768, clamped to +-32767."""
    return clamp(2 * sigmoid_q15(x, t_m, t_e) - 32768, -32767, 32767)


def gru_step_s16(h, gi, w, bias, mult, shift, sig_m, sig_e, tanh_m, tanh_e):
    """One GRU step (fixed/kernels_gru.c): h (H) Q15, gi (3H) Q11 rows r, z, n; gh = linear_s16(h) Q11;
    r, z = sigmoid; n = tanh(gi_n + RDBPOT(r gh_n, 15)); h' = sat16(n + RDBPOT(z (h - n), 15))."""
    H = len(h)
    gh = linear_s16(np.asarray(h, np.int16).reshape(1, H), w, bias, mult, shift, -32768, 32767)[0].tolist()
    g = [int(v) for v in gi]
    out = np.empty(H, np.int16)
    for i in range(H):
        r = sigmoid_q15(g[i] + gh[i], sig_m, sig_e)
        z = sigmoid_q15(g[H + i] + gh[H + i], sig_m, sig_e)
        n = tanh_q15(g[2 * H + i] + rdbpot(r * gh[2 * H + i], 15), tanh_m, tanh_e)
        out[i] = sat(n + rdbpot(z * (int(h[i]) - n), 15), 16)
    return out


def silu_s16(x, t_m, t_e, y_m, y_e):
    return np.array([sat(mbqm(v * sigmoid_q15(v, t_m, t_e), y_m, y_e), 16) for v in x.tolist()], dtype=np.int16)


def swiglu_s16(x, t_m, t_e, y_m, y_e):
    """x (N, 2H) = [a | g] -> (N, H)."""
    N, H2 = x.shape
    H = H2 // 2
    out = np.empty((N, H), dtype=np.int16)
    for n in range(N):
        for i in range(H):
            a, g = int(x[n, i]), int(x[n, H + i])
            out[n, i] = sat(mbqm(rdbpot(a * g * sigmoid_q15(g, t_m, t_e), 15), y_m, y_e, bits=64), 16)
    return out


def softmax_q15(x, mult, shift):
    """x (rows, n) int32 -> (rows, n) int16 Q15."""
    rows, n = x.shape
    out = np.empty((rows, n), dtype=np.int16)
    for r in range(rows):
        row = [int(v) for v in x[r]]
        mx = max(row)
        es = []
        for v in row:
            t = max(mbqm(sat(mx - v, 32), mult, shift), 0)
            es.append(0 if t >= 31 << 16 else rdbpot(exp2_neg_q30(t & 0xFFFF), t >> 16))
        s = sum(es)
        recip = (1 << 62) // s
        for j, e in enumerate(es):
            out[r, j] = min((e * recip + (1 << 46)) >> 47, 32767)
    return out


def rotary_s16(x, cos_t, sin_t, R):
    """x (N, heads, head_dim) int16; tables (N, R/2) Q15."""
    h = R // 2
    y = x.astype(np.int64).copy()
    if h == 0:
        return y.astype(np.int16)
    a, b = y[:, :, :h].copy(), y[:, :, h:R].copy()
    c = cos_t.astype(np.int64)[:, None, :]
    s = sin_t.astype(np.int64)[:, None, :]
    rnd = np.vectorize(lambda v: sat(rdbpot(int(v), 15), 16))
    y[:, :, :h] = rnd(a * c - b * s)
    y[:, :, h:R] = rnd(b * c + a * s)
    return y.astype(np.int16)


def attention_s16(qkv, cos_t, sin_t, heads, R, score_shift, sm_m, sm_e, av_m, av_e):
    N, D3 = qkv.shape
    D = D3 // 3
    hd = D // heads
    q = qkv[:, :D].reshape(N, heads, hd)
    k = qkv[:, D:2 * D].reshape(N, heads, hd)
    v = qkv[:, 2 * D:].reshape(N, heads, hd).astype(np.int64)
    q, k = rotary_s16(q, cos_t, sin_t, R), rotary_s16(k, cos_t, sin_t, R)
    out = np.empty((N, heads, hd), dtype=np.int16)
    for h in range(heads):
        dots = q[:, h, :].astype(np.int64) @ k[:, h, :].astype(np.int64).T  # (N, N), |.| <= hd 2^30
        scores = np.vectorize(lambda d: sat(rdbpot(int(d), score_shift), 32))(dots).astype(np.int64).reshape(N, N)
        P = softmax_q15(scores, sm_m, sm_e).astype(np.int64)
        acc = P @ v[:, h, :]  # (N, hd)
        for i in range(N):
            for d in range(hd):
                out[i, h, d] = sat(mbqm(int(acc[i, d]), av_m, av_e, bits=64), 16)
    return out.reshape(N, D)


# ---- the editing backward's block-floating kernels (mantissas int32, one exponent) ----

BF_BITS = 28


def bf_renorm(g, e):
    g = [int(v) for v in g]
    mx = max(abs(v) for v in g)
    if mx == 0:
        return g, e
    sh = BF_BITS - mx.bit_length()
    if sh == 0:
        return g, e
    return [shift64(v, sh) for v in g], e - sh


def chmul_get(m1, x1, m2, x2, pc1, pc2, extra, o):
    i1 = o if pc1 else 0
    mm, xx = int(m1[i1]), int(x1[i1]) + extra
    if m2 is not None:
        i2 = o if pc2 else 0
        mm = rdbpot(mm * int(m2[i2]), 31)
        xx += int(x2[i2])
    return mm, xx


def bf_scale_rows(g, C, T, m1, x1, m2, x2, pc1, pc2, extra, e):
    """g (C*T) -> (out (C*T), e)."""
    ms = [chmul_get(m1, x1, m2, x2, pc1, pc2, extra, o) for o in range(C)]
    xs = [x for m, x in ms if m]
    if not xs:
        return [0] * (C * T), e
    X = max(xs)
    out = []
    for o in range(C):
        m, x = ms[o]
        sh = 31 + X - x
        for t in range(T):
            out.append(0 if m == 0 or sh >= 63 else rdbpot(int(g[o * T + t]) * m, sh))
    return out, e + X


def bf_conv1d_backward(u, w, T, pad, dil, e):
    """u (Cout, Tout) int32, w (Cout, Cin, K) -> (dx (Cin, T), e): the transposed stride-1 conv,
    shifted by the a-priori bound."""
    Cout, Cin, K = w.shape
    Tout = u.shape[1]
    umax = int(np.abs(u.astype(np.int64)).max()) if u.size else 0
    wmax = int(np.abs(w.astype(np.int64)).sum(axis=(0, 2)).max())
    sh = max(0, (umax * wmax).bit_length() - BF_BITS)
    acc = np.zeros((Cin, T), dtype=np.int64)
    for k in range(K):
        off = pad - k * dil  # dx[i, ti] takes u[o, ti + off]
        us = np.zeros((Cout, T), dtype=np.int64)
        for ti in range(T):
            if 0 <= ti + off < Tout:
                us[:, ti] = u[:, ti + off]
        acc += w[:, :, k].astype(np.int64).T @ us
    return [rdbpot(int(v), sh) for v in acc.ravel()], e + sh


def bf_act_backward(g, mask, kind, lm, le):
    return [int(v) if b else (shift64(int(v) * lm, le - 31) if kind == 2 else 0) for v, b in zip(g, mask)]


def bf_add(a, ea, b, eb):
    E = max(ea, eb)
    s = [sat(shift64(int(u), ea - E) + shift64(int(v), eb - E), 32) for u, v in zip(a, b)]
    return bf_renorm(s, E)


def bf_upsample2_backward(g, C, T):
    g = g.reshape(C, 2 * T).astype(np.int64)
    return np.array([[sat(int(g[c, 2 * t]) + int(g[c, 2 * t + 1]), 32) for t in range(T)] for c in range(C)],
                    dtype=np.int32)


def fourier_q15(t, w_q26):
    F = len(w_q26)
    out = np.empty(2 * F, dtype=np.int16)
    for i, w in enumerate(w_q26):
        phase = (t * int(w) * 64) % (1 << 32)  # t * w turns in Q32
        out[i] = cos_q15(phase)
        out[F + i] = sin_q15(phase)
    return out


def rotary_tables_q15(inc, N):
    h = len(inc)
    c = np.empty((N, h), dtype=np.int16)
    s = np.empty((N, h), dtype=np.int16)
    for p in range(N):
        for i, u in enumerate(inc):
            ph = (p * (int(u) % (1 << 32))) % (1 << 32)
            c[p, i], s[p, i] = cos_q15(ph), sin_q15(ph)
    return c, s


def cfg_q16(c, u, scale):
    return np.array([sat(uu + rdbpot((cc - uu) * scale, 16), 32) for cc, uu in zip(c.tolist(), u.tolist())],
                    dtype=np.int32)


def axpby_q30(a, x, b, y):
    return np.array([sat(rdbpot(sat(a * xx + b * yy, 64), 30), 32) for xx, yy in zip(x.tolist(), y.tolist())],
                    dtype=np.int32)


def ddim_step_q16(z_t, eps, c_eps, c_inv, a_prev, b_prev):
    z0, zp = [], []
    for z, e in zip(z_t.tolist(), eps.tolist()):
        x0 = sat(rdbpot(sat(z - sat(rdbpot(c_eps * e, 30), 32), 32) * c_inv, 26), 32)
        z0.append(x0)
        zp.append(sat(rdbpot(sat(a_prev * x0 + b_prev * e, 64), 30), 32))
    return np.array(z0, dtype=np.int32), np.array(zp, dtype=np.int32)


def accuracy():
    """Accuracy of the integer kernels against float64 math (printed as a markdown table).
    The oracle is bit-exact with fixed/ (tests/test_fixed_kernels.c), so these are the C figures."""
    rng = np.random.default_rng(7)
    rows = []
    # sin / cos
    ph = list(range(0, 1 << 32, 4099 * 1021)) + [0, 1 << 30, 1 << 31, 3 << 30]
    e = max(max(abs(sin_q15(p) - 32768 * math.sin(2 * math.pi * p / 2 ** 32)),
                abs(cos_q15(p) - 32768 * math.cos(2 * math.pi * p / 2 ** 32))) for p in ph)
    rows.append(("sin/cos Q15 (quarter table 257 + interpolation)", f"max abs err {e:.2f} LSB of 2^-15 ({len(ph)} phases)"))
    # exp2
    e = max(abs(exp2_neg_q30(f) / 2 ** 30 / 2 ** (-f / 65536) - 1) for f in range(0, 65536, 7))
    rows.append(("2^-f Q30 (65-entry table + interpolation)", f"max relative err {e:.2e}"))
    # inverse square root
    vs = [int(v) for v in rng.integers(1, 1 << 62, 2000, dtype=np.int64)] + list(range(1, 200))
    e = max(abs(m / 2 ** k * math.sqrt(v) - 1) for v in vs for m, k in [inv_sqrt_q31(v)])
    rows.append(("1/sqrt(v) Q31 mantissa (isqrt of v normalised to [2^60, 2^62))", f"max relative err {e:.2e}"))
    # softmax
    worst, worst_sum = 0.0, 0
    for _ in range(200):
        n = int(rng.integers(1, 52))
        s_in = 10 ** rng.uniform(-3, -1)
        x = rng.integers(-int(8 / s_in), int(8 / s_in), size=(1, n)).astype(np.int64)
        m, sh = quantize_multiplier(s_in * math.log2(math.e) * 65536)
        p = softmax_q15(x, m, sh)[0].astype(np.int64)
        ref = np.exp((x[0] - x[0].max()) * s_in)
        ref = ref / ref.sum()
        worst = max(worst, float(np.abs(p / 32768 - ref).max()))
        worst_sum = max(worst_sum, abs(int(p.sum()) - 32768))
    rows.append(("softmax Q15 (logits spanning 16 nats, n <= 51)",
                 f"max abs(p - p_float) {worst:.2e} ({worst * 32768:.2f} LSB); row sums 32768 +- {worst_sum}"))
    # layernorm's normalised value z (Q12) = layernorm with gamma 1
    worst = 0.0
    for _ in range(100):
        D = int(rng.choice([16, 64, 128, 512]))
        x = rng.integers(-20000, 20000, size=(1, D)).astype(np.int16)
        if rng.random() < 0.3:
            x = (x // 200).astype(np.int16)
        s_x = 1e-3
        eps_q = max(0, round(1e-5 / s_x ** 2))
        g = np.full(D, 4096, np.int16)  # gamma = 1 with S_g = 1/4096
        m, sh = quantize_multiplier((1 / 4096) / (4096 * (1 / 4096)))  # out = z in Q12 (int16 saturates at |z| 8)
        y = layernorm_s16(x, g, None, eps_q, m, sh)[0].astype(np.int64)
        xf = x[0].astype(np.float64) * s_x
        zf = (xf - xf.mean()) / np.sqrt(xf.var() + 1e-5)
        mask = np.abs(zf) < 7.9
        worst = max(worst, float(np.abs(y[mask] / 4096 - zf[mask]).max()))
    rows.append(("layernorm z = (x-mean)/sqrt(var+eps), Q12 out (D 16..512)",
                 f"max abs err {worst:.2e} ({worst * 4096:.2f} LSB of 2^-12)"))
    # Fourier features with w in Q26
    worst = 0.0
    w = rng.standard_normal(128)
    wq = [int(round(v * 2 ** 26)) for v in w]
    for t in (0, 1, 19, 500, 999):
        f = fourier_q15(t, wq).astype(np.int64) / 32768
        ref = np.concatenate([np.cos(2 * np.pi * t * w), np.sin(2 * np.pi * t * w)])
        worst = max(worst, float(np.abs(f - ref).max()))
    rows.append(("Fourier features [cos, sin] of 2 pi t w, w ~ N(0,1) in Q26, t <= 999",
                 f"max abs err {worst:.2e} (w quantisation: 999 * 2^-27 turns)"))
    # DDIM step in Q16
    betas = [(math.sqrt(0.00085) + i / 999 * (math.sqrt(0.012) - math.sqrt(0.00085))) ** 2 for i in range(1000)]
    ab, p_ = [], 1.0
    for b in betas:
        p_ *= 1 - b
        ab.append(p_)
    worst0, worstp = 0.0, 0.0
    z = rng.standard_normal(2000)
    eps = rng.standard_normal(2000)
    zq = np.round(z * 65536).astype(np.int64)
    eq = np.round(eps * 65536).astype(np.int64)
    for t in range(999, 0, -20):
        tp = t - 20 if t >= 20 else 0
        c_eps, c_inv = round(math.sqrt(1 - ab[t]) * 2 ** 30), round(2 ** 26 / math.sqrt(ab[t]))
        a_p, b_p = round(math.sqrt(ab[tp]) * 2 ** 30), round(math.sqrt(1 - ab[tp]) * 2 ** 30)
        z0, zp = ddim_step_q16(zq, eq, c_eps, c_inv, a_p, b_p)
        zf, ef = zq / 65536, eq / 65536
        z0f = (zf - math.sqrt(1 - ab[t]) * ef) / math.sqrt(ab[t])
        zpf = math.sqrt(ab[tp]) * z0f + math.sqrt(1 - ab[tp]) * ef
        worst0 = max(worst0, float(np.abs(z0 / 65536 - z0f).max()))
        worstp = max(worstp, float(np.abs(zp / 65536 - zpf).max()))
    rows.append(("DDIM step in Q16 (all 50 steps, z and eps ~ N(0,1))",
                 f"max abs err z0 {worst0:.2e}, z_prev {worstp:.2e} (2^-16 = 1.5e-5)"))
    # exp2_q16 and the VAE sampling sigma = exp(logvar/2)
    worst = 0.0
    for lv in np.linspace(-12, 6, 4001):
        lq = int(round(lv * 65536))
        t = sat(rdbpot(lq * LOG2E_HALF_Q30, 30), 32)
        worst = max(worst, abs(exp2_q16(t) / 65536 / math.exp(lq / 65536 / 2) - 1) if lv > -6 else 0)
    rows.append(("exp(logvar/2) in Q16 (VAE sampling), logvar in [-6, 6]", f"max relative err {worst:.2e}"))
    # SiLU on s16 (sigmoid through exp2_q16 and one division), input range +-8
    s_x = 8 / 32767
    s_y = 8 / 32767
    t_m, t_e = quantize_multiplier(s_x * math.log2(math.e) * 65536)
    y_m, y_e = quantize_multiplier(s_x / (32768 * s_y))
    xs = list(range(-32768, 32768, 37)) + [32767]
    ys = silu_s16(np.array(xs, np.int64), t_m, t_e, y_m, y_e).astype(np.int64)
    e = max(abs(int(y) * s_y - xv * s_x / (1 + math.exp(-xv * s_x))) for xv, y in zip(xs, ys))
    rows.append(("SiLU on s16 (sigmoid Q15 = 2^31 / (2^16 + 2^(-x log2 e))), input and output range +-8",
                 f"max abs err {e:.2e} = {e / s_y:.2f} LSB"))
    print("| kernel | accuracy against float64 |")
    print("|---|---|")
    for k, v in rows:
        print(f"| {k} | {v} |")


# ---- command line -----------------------------------------------------------

def emit_c_tables(d):
    with open(f"{d}/tables_exp2.inc", "w") as f:
        f.write("/* 2^(-j/64) in Q30, j = 0..64: written by tools/fixed_oracle.py --emit-c-tables */\n")
        for i in range(0, 65, 6):
            f.write("    " + " ".join(f"{v}," for v in EXP2[i:i + 6]) + "\n")
    with open(f"{d}/tables_sin.inc", "w") as f:
        f.write("/* sin(j pi / 512) in Q15, j = 0..256: written by tools/fixed_oracle.py --emit-c-tables */\n")
        for i in range(0, 257, 12):
            f.write("    " + " ".join(f"{v}," for v in SIN[i:i + 12]) + "\n")


def selftest():
    # a few facts of the definitions
    assert srdhm(I32_MIN, I32_MIN) == I32_MAX
    assert srdhm(1 << 30, 1 << 30) == 1 << 29
    assert rdbpot(5, 1) == 3 and rdbpot(-5, 1) == -3 and rdbpot(-4, 1) == -2
    assert EXP2[0] == 1 << 30 and EXP2[64] == 1 << 29
    assert SIN[0] == 0 and SIN[256] == 32767 and SIN[128] == 23170
    for v in (1, 2, 3, 10 ** 6, 2 ** 54 + 12345):
        m, k = inv_sqrt_q31(v)
        assert abs(m / 2 ** k * math.sqrt(v) - 1) < 1e-8, v
    assert LOG2E_HALF_Q30 == 774541002  # FX_LOG2E_HALF_Q30 of fixed/fixed_kernels.h
    assert sigmoid_q15(0, 1 << 30, 0) == 16384 and shift64(-1, 63) == I64_MIN and shift64(5, -1) == 3
    assert exp2_q16(0) == 65536 and exp2_q16(65536) == 131072 and exp2_q16(-65536) == 32768
    print("fixed_oracle selftest ok")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--emit-c-tables":
        emit_c_tables(sys.argv[2])
    elif len(sys.argv) == 2 and sys.argv[1] == "--selftest":
        selftest()
    elif len(sys.argv) == 2 and sys.argv[1] == "--accuracy":
        accuracy()
    else:
        sys.exit(__doc__)
