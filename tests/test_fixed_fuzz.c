/* test_fixed_fuzz.c — every kernel of fixed_kernels.h against its _ref twin on random
 * shapes and data: sizes 1 and odd sizes, stride / dilation / padding combinations,
 * both output layouts and the fused activations of the conv, saturating values
 * (-32768, 32767, weights -128 / 127, int64 biases at the ends), dot products past the
 * 256-product accumulator chunk, any multiplier and shift.  The dispatcher (the fast
 * kernel of this build: an ISA variant or the portable _c one) and, where it exists,
 * the portable _c function are both compared integer for integer with the _ref.
 * Deterministic (a fixed LCG seed per test); a failure names the kernel, the trial and
 * the shape.  Built with ASan/UBSan by `make test SANITIZE=1`, so the fast loops are also
 * checked for overflow and out-of-bounds access on every shape drawn. */
#include "testutil.h"

#include "fixed_kernels.h"
#include "kernels_isa.h"

static uint32_t rng_state;
static uint32_t rnd(void)
{
    rng_state = rng_state * 1664525u + 1013904223u;
    return rng_state ^ (rng_state >> 15);
}
static int urange(int lo, int hi) { return lo + (int)(rnd() % (uint32_t)(hi - lo + 1)); }

/* int16 data: full range, saturating extremes, small values, or constant */
static void fill16(int16_t *x, size_t n)
{
    const int mode = (int)(rnd() % 5);
    const int16_t c = (int16_t)rnd();
    for (size_t i = 0; i < n; i++) {
        switch (mode) {
        case 0: x[i] = (int16_t)rnd(); break;
        case 1: x[i] = (rnd() & 1) ? 32767 : -32768; break;
        case 2: x[i] = (int16_t)urange(-300, 300); break;
        case 3: x[i] = -32768; break;
        default: x[i] = (rnd() % 4) ? c : (int16_t)rnd(); break;
        }
    }
}
static void fill8(int8_t *w, size_t n)
{
    const int mode = (int)(rnd() % 4);
    for (size_t i = 0; i < n; i++)
        w[i] = mode == 0 ? (int8_t)rnd() : mode == 1 ? ((rnd() & 1) ? 127 : -128) : mode == 2 ? -128
                                                                                               : (int8_t)urange(-3, 3);
}
static void fill32(int32_t *x, size_t n, int32_t lo, int32_t hi)
{
    const uint64_t span = (uint64_t)((int64_t)hi - lo) + 1u; /* <= 2^32 */
    for (size_t i = 0; i < n; i++) x[i] = (int32_t)((int64_t)lo + (int64_t)((uint64_t)rnd() % span));
}
static int64_t rnd64(void)
{
    switch (rnd() % 6) {
    case 0: return INT64_MAX;
    case 1: return INT64_MIN;
    case 2: return 0;
    default: return (int64_t)(((uint64_t)rnd() << 32) | rnd()) >> (rnd() % 40);
    }
}
/* per-channel multipliers: Q31 mantissas (sometimes 0 or tiny) and shifts in [-31, 30] */
static void fill_mult(int32_t *m, int32_t *e, int n, int shift_hi)
{
    for (int i = 0; i < n; i++) {
        m[i] = (rnd() % 16) == 0 ? (int32_t)(rnd() % 4) : (int32_t)(0x40000000u | (rnd() & 0x3fffffffu));
        e[i] = urange(-31, shift_hi);
    }
}

#define MAXB (1 << 16)
static int16_t X[MAXB], Y1[MAXB], Y2[MAXB], Y3[MAXB], QKV[MAXB], QKV2[MAXB];
static int32_t Z1[MAXB], Z2[MAXB], Z3[MAXB], G[MAXB];
static int8_t W[MAXB];
static int64_t B[1024];
static int32_t M[1024], E[1024], M2[1024], E2[1024];
static uint64_t SCR[MAXB];
static uint8_t MASK[MAXB / 8 + 8];

#define SAME16(a, b, n, what)                                                                      \
    do {                                                                                           \
        for (size_t i_ = 0; i_ < (size_t)(n); i_++)                                                \
            if ((a)[i_] != (b)[i_])                                                                \
                fail_msg("%s: trial %d, element %zu: %d, ref %d", what, trial, i_, (int)(a)[i_], (int)(b)[i_]); \
    } while (0)

static void fuzz_linear(void **state)
{
    rng_state = 11;
    for (int trial = 0; trial < 2000; trial++) {
        const int N = urange(1, 7), Dout = urange(1, 9);
        const int Din = (rnd() % 8) == 0 ? urange(500, 1100) : urange(1, 70);
        if ((size_t)N * Din > MAXB || (size_t)Dout * Din > MAXB) continue;
        fill16(X, (size_t)N * Din);
        fill8(W, (size_t)Dout * Din);
        for (int o = 0; o < Dout; o++) B[o] = rnd64();
        fill_mult(M, E, Dout, (rnd() & 1) ? -10 : 30);
        int32_t lo = -32768, hi = 32767;
        if (rnd() % 4 == 0) lo = urange(-32768, 0), hi = urange(lo, 32767);
        const fx_linear_params p = {W, (rnd() % 3) ? B : NULL, M, E, lo, hi};
        char what[96];
        snprintf(what, sizeof what, "linear_s16 N %d Din %d Dout %d", N, Din, Dout);
        linear_s16_ref(Y2, X, &p, N, Din, Dout);
        assert_true(linear_s16_buffer_size(N, Din, Dout) <= sizeof SCR);
        linear_s16(Y1, X, &p, N, Din, Dout, SCR);
        SAME16(Y1, Y2, N * Dout, what);
        linear_s16_c(Y3, X, &p, N, Din, Dout, SCR);
        SAME16(Y3, Y2, N * Dout, what);
        /* int32 output, unclamped */
        const fx_linear_params q = {W, p.bias, M, E, INT32_MIN, INT32_MAX};
        snprintf(what, sizeof what, "linear_s16_s32 N %d Din %d Dout %d", N, Din, Dout);
        linear_s16_s32_ref(Z2, X, &q, N, Din, Dout);
        linear_s16_s32(Z1, X, &q, N, Din, Dout, SCR);
        SAME16(Z1, Z2, N * Dout, what);
        linear_s16_s32_c(Z3, X, &q, N, Din, Dout, SCR);
        SAME16(Z3, Z2, N * Dout, what);
    }
}

static void fuzz_conv1d(void **state)
{
    rng_state = 12;
    int ran = 0;
    for (int trial = 0; trial < 3000; trial++) {
        const int K = urange(1, 5), st = urange(1, 3), pad = urange(0, 5), dil = urange(1, 4);
        const int Cin = (rnd() % 8) == 0 ? urange(100, 220) : urange(1, 12);
        const int T = urange(1, 40), Cout = urange(1, 9);
        const int Tout = fx_conv1d_out_len(T, K, st, pad, dil);
        if (Tout < 1 || (size_t)Cin * T > MAXB || (size_t)Cout * Cin * K > MAXB || (size_t)Cout * Tout > MAXB) continue;
        fill16(X, (size_t)Cin * T);
        fill8(W, (size_t)Cout * Cin * K);
        for (int o = 0; o < Cout; o++) B[o] = rnd64();
        fill_mult(M, E, Cout, (rnd() & 1) ? -10 : 30);
        fx_conv1d_params p;
        memset(&p, 0, sizeof p);
        p.w = W, p.bias = (rnd() % 3) ? B : NULL, p.mult = M, p.shift = E;
        p.act_min = -32768, p.act_max = 32767;
        if (rnd() % 4 == 0) p.act_min = urange(-32768, 0), p.act_max = urange(p.act_min, 32767);
        p.K = K, p.stride = st, p.pad = pad, p.dilation = dil;
        p.act = urange(0, 2);
        p.leaky_m = (int32_t)(0x40000000u | (rnd() & 0x3fffffffu)), p.leaky_e = urange(-12, 0);
        if (rnd() & 1) p.out_cs = 1, p.out_ts = Cout; /* (Tout, Cout) */
        char what[128];
        snprintf(what, sizeof what, "conv1d_s16 Cin %d T %d Cout %d K %d stride %d pad %d dil %d act %d layout %d", Cin,
                 T, Cout, K, st, pad, dil, p.act, p.out_cs);
        assert_true(conv1d_s16_buffer_size(Cin, T, Cout, &p) <= sizeof SCR);
        conv1d_s16_ref(Y2, X, &p, Cin, T, Cout);
        conv1d_s16(Y1, X, &p, Cin, T, Cout, SCR);
        SAME16(Y1, Y2, Cout * Tout, what);
        conv1d_s16_c(Y3, X, &p, Cin, T, Cout, SCR);
        SAME16(Y3, Y2, Cout * Tout, what);
        p.act = FX_ACT_NONE, p.act_min = INT32_MIN, p.act_max = INT32_MAX;
        conv1d_s16_s32_ref(Z2, X, &p, Cin, T, Cout);
        conv1d_s16_s32(Z1, X, &p, Cin, T, Cout, SCR);
        SAME16(Z1, Z2, Cout * Tout, what);
        conv1d_s16_s32_c(Z3, X, &p, Cin, T, Cout, SCR);
        SAME16(Z3, Z2, Cout * Tout, what);
        ran++;
    }
    assert_true(ran > 1500);
}

static void fuzz_attention(void **state)
{
    rng_state = 13;
    for (int trial = 0; trial < 1000; trial++) {
        const int heads = urange(1, 4), hd = urange(1, 12), N = urange(1, 20), D = heads * hd;
        const int R = 2 * urange(0, hd / 2);
        int16_t *cs = Y3, *sn = Y3 + N * (R / 2); /* tables (N, R/2) */
        fill16(QKV, (size_t)N * 3 * D);
        if (rnd() % 3 == 0)
            for (int i = 0; i < N * 3 * D; i++) QKV[i] = (int16_t)(QKV[i] / 8);
        for (int i = 0; i < N * (R / 2); i++) {
            const uint32_t ph = rnd();
            cs[i] = fx_cos_q15(ph), sn[i] = fx_sin_q15(ph);
        }
        const size_t nq = (size_t)N * 3 * D;
        memcpy(X, QKV, sizeof(int16_t) * nq); /* the input, kept */
        const fx_attention_params p = {cs,
                                       sn,
                                       heads,
                                       R,
                                       urange(0, 12),
                                       (int32_t)(0x40000000u | (rnd() & 0x3fffffffu)),
                                       urange(-31, 0),
                                       (int32_t)(0x40000000u | (rnd() & 0x3fffffffu)),
                                       urange(-31, -5)};
        char what[96];
        snprintf(what, sizeof what, "attention_s16 N %d heads %d hd %d R %d", N, heads, hd, R);
        assert_true(attention_s16_buffer_size(N, D, heads) <= sizeof SCR);
        attention_s16_ref(Y2, QKV, &p, N, D, SCR); /* QKV: q, k rotated by the reference */
        memcpy(QKV2, X, sizeof(int16_t) * nq);
        attention_s16(Y1, QKV2, &p, N, D, SCR);
        SAME16(Y1, Y2, N * D, what);
        SAME16(QKV2, QKV, nq, what);
        memcpy(QKV2, X, sizeof(int16_t) * nq);
        attention_s16_c(Y1, QKV2, &p, N, D, SCR);
        SAME16(Y1, Y2, N * D, what);
        SAME16(QKV2, QKV, nq, what);
    }
}

static void fuzz_elementwise(void **state)
{
    rng_state = 14;
    for (int trial = 0; trial < 1000; trial++) {
        const size_t n = (size_t)urange(1, 300);
        fill16(X, n);
        fill16(Y3, n);
        char what[64];
        /* act */
        const int act = urange(0, 2);
        const int32_t lm = (int32_t)(0x40000000u | (rnd() & 0x3fffffffu)), le = urange(-12, 0);
        act_s16_ref(Y2, X, n, act, lm, le);
        act_s16(Y1, X, n, act, lm, le);
        SAME16(Y1, Y2, n, "act_s16");
        /* silu / swiglu */
        const fx_silu_params sp = {(int32_t)(0x40000000u | (rnd() & 0x3fffffffu)), urange(-31, 5),
                                   (int32_t)(0x40000000u | (rnd() & 0x3fffffffu)), urange(-31, 2)};
        silu_s16_ref(Y2, X, n, &sp);
        silu_s16(Y1, X, n, &sp);
        SAME16(Y1, Y2, n, "silu_s16");
        silu_s16_c(Y1, X, n, &sp);
        SAME16(Y1, Y2, n, "silu_s16_c");
        const int N = urange(1, 4), H = urange(1, 37);
        fill16(X, (size_t)N * 2 * H);
        snprintf(what, sizeof what, "swiglu_s16 N %d H %d", N, H);
        swiglu_s16_ref(Y2, X, N, H, &sp);
        swiglu_s16(Y1, X, N, H, &sp);
        SAME16(Y1, Y2, N * H, what);
        swiglu_s16_c(Y1, X, N, H, &sp);
        SAME16(Y1, Y2, N * H, what);
        /* add */
        fill16(X, n);
        const fx_add_params ap = {(int32_t)(rnd() & 0x7fffffffu), urange(-31, 0), (int32_t)(rnd() & 0x7fffffffu),
                                  urange(-31, 0),                 urange(0, 20), (int32_t)(rnd() & 0x7fffffffu),
                                  urange(-31, 4),                 -32768,        32767};
        add_s16_ref(Y2, X, Y3, n, &ap);
        add_s16(Y1, X, Y3, n, &ap);
        SAME16(Y1, Y2, n, "add_s16");
        /* requantize */
        fill32(Z1, n, INT32_MIN, INT32_MAX);
        const int32_t rm = (int32_t)(rnd() & 0x7fffffffu), re = urange(-31, 30);
        requantize_s16_ref(Y2, Z1, n, rm, re, -32768, 32767);
        requantize_s16(Y1, Z1, n, rm, re, -32768, 32767);
        SAME16(Y1, Y2, n, "requantize_s16");
        /* upsample */
        const int C = urange(1, 6), T = urange(1, 30);
        fill16(X, (size_t)C * T);
        upsample2_s16_ref(Y2, X, C, T);
        upsample2_s16(Y1, X, C, T);
        SAME16(Y1, Y2, 2 * C * T, "upsample2_s16");
        /* layer norm */
        const int LN = urange(1, 4), LD = urange(1, 200);
        fill16(X, (size_t)LN * LD);
        for (int i = 0; i < LD; i++) X[MAXB / 2 + i] = (int16_t)rnd(), B[i] = rnd64() >> 20;
        const fx_layernorm_params lp = {X + MAXB / 2, (rnd() & 1) ? B : NULL, urange(0, 1 << 20),
                                        (int32_t)(0x40000000u | (rnd() & 0x3fffffffu)), urange(-31, 0)};
        layernorm_s16_ref(Y2, X, &lp, LN, LD);
        layernorm_s16(Y1, X, &lp, LN, LD);
        SAME16(Y1, Y2, LN * LD, "layernorm_s16");
        /* softmax */
        const int rows = urange(1, 3), sn = urange(1, 80);
        fill32(Z1, (size_t)rows * sn, (rnd() & 1) ? INT32_MIN : -5000, (rnd() & 1) ? INT32_MAX : 5000);
        const int32_t smm = (int32_t)(0x40000000u | (rnd() & 0x3fffffffu)), sme = urange(-31, 8);
        softmax_q15_ref(Y2, Z1, rows, sn, smm, sme);
        softmax_q15(Y1, Z1, rows, sn, smm, sme);
        SAME16(Y1, Y2, rows * sn, "softmax_q15");
        /* rotary */
        const int RN = urange(1, 8), RH = urange(1, 3), hd = urange(1, 10), R = 2 * urange(0, hd / 2);
        fill16(X, (size_t)RN * RH * hd);
        memcpy(Y1, X, sizeof(int16_t) * (size_t)RN * RH * hd);
        for (int i = 0; i < RN * (R / 2); i++) {
            const uint32_t ph = rnd();
            Y3[i] = fx_cos_q15(ph), Y3[1000 + i] = (rnd() % 4) ? fx_sin_q15(ph) : -32768;
        }
        rotary_s16_ref(X, RH * hd, Y3, Y3 + 1000, RN, RH, hd, R);
        rotary_s16(Y1, RH * hd, Y3, Y3 + 1000, RN, RH, hd, R);
        SAME16(Y1, X, RN * RH * hd, "rotary_s16");
    }
}

/* The sigmoid with the 32-bit division is the 64-bit definition on every s16 input
 * (the proof in fixed_kernels.h: den < 2^32), for a spread of exponent multipliers. */
static void sigmoid_division_in_32_bits(void **state)
{
    rng_state = 15;
    for (int k = 0; k < 24; k++) {
        const int32_t tm = (int32_t)(0x40000000u | (rnd() & 0x3fffffffu)), te = urange(-31, 12);
        for (int32_t x = -32768; x <= 32767; x += 1 + (int32_t)(rnd() % 7)) {
            const int32_t t = mbqm(-x, tm, te);
            const uint64_t den = (uint64_t)65536 + (uint32_t)fx_exp2_q16(t);
            const int32_t want = (int32_t)((((uint64_t)1 << 31) + den / 2) / den);
            if (fx_sigmoid_q15(x, tm, te) != want) fail_msg("sigmoid x %d tm %d te %d", (int)x, (int)tm, (int)te);
        }
    }
}

static void fuzz_bf(void **state)
{
    rng_state = 16;
    for (int trial = 0; trial < 1000; trial++) {
        const int C = urange(1, 6), T = urange(1, 30), K = urange(1, 4), pad = urange(0, 4), dil = urange(1, 3);
        const int Cout = urange(1, 5), Tout = fx_conv1d_out_len(T, K, 1, pad, dil);
        if (Tout < 1) continue;
        /* renorm, scale rows, add */
        const size_t n = (size_t)C * T;
        fill32(G, n, (rnd() & 1) ? INT32_MIN : -4000, (rnd() & 1) ? INT32_MAX : 4000);
        memcpy(Z1, G, n * sizeof(int32_t));
        memcpy(Z2, G, n * sizeof(int32_t));
        int e1 = -20, e2 = -20;
        bf_renorm_s32(Z1, n, &e1);
        bf_renorm_s32_ref(Z2, n, &e2);
        SAME16(Z1, Z2, n, "bf_renorm_s32");
        assert_int_equal(e1, e2);
        fill_mult(M, E, C, 10);
        fill_mult(M2, E2, C, 10);
        const fx_chmul cm = {M, E, (rnd() & 1) ? M2 : NULL, E2, (int)(rnd() & 1), (int)(rnd() & 1), urange(-20, 20)};
        bf_scale_rows_s32(Z3, Z1, C, T, &cm, &e1);
        bf_scale_rows_s32_ref(G, Z2, C, T, &cm, &e2);
        SAME16(Z3, G, n, "bf_scale_rows_s32");
        assert_int_equal(e1, e2);
        fill32(Z1, n, -(1 << 28), 1 << 28);
        memcpy(Z2, Z1, n * sizeof(int32_t));
        fill32(G, n, -(1 << 28), 1 << 28);
        int ea = urange(-60, 0), eb = urange(-60, 0), ea2 = ea;
        bf_add_s32(Z1, &ea, G, eb, n);
        bf_add_s32_ref(Z2, &ea2, G, eb, n);
        SAME16(Z1, Z2, n, "bf_add_s32");
        assert_int_equal(ea, ea2);
        /* conv backward */
        fx_conv1d_params p;
        memset(&p, 0, sizeof p);
        p.w = W, p.K = K, p.stride = 1, p.pad = pad, p.dilation = dil;
        fill8(W, (size_t)Cout * C * K);
        fill32(G, (size_t)Cout * Tout, (rnd() & 1) ? INT32_MIN : -(1 << 27), (rnd() & 1) ? INT32_MAX : 1 << 27);
        e1 = e2 = 0;
        bf_conv1d_backward_s32(Z1, G, &p, C, T, Cout, &e1, SCR);
        bf_conv1d_backward_s32_ref(Z2, G, &p, C, T, Cout, &e2, SCR);
        SAME16(Z1, Z2, n, "bf_conv1d_backward_s32");
        assert_int_equal(e1, e2);
        /* act backward, upsample backward */
        for (size_t i = 0; i < sizeof MASK; i++) MASK[i] = (uint8_t)rnd();
        fill32(Z1, n, INT32_MIN, INT32_MAX);
        memcpy(Z2, Z1, n * sizeof(int32_t));
        const int act = urange(1, 2);
        const int32_t lm = (int32_t)(0x40000000u | (rnd() & 0x3fffffffu)), le = urange(-12, 0);
        const size_t at = (size_t)urange(0, 17);
        bf_act_backward_s32(Z1, n, act, lm, le, MASK, at);
        bf_act_backward_s32_ref(Z2, n, act, lm, le, MASK, at);
        SAME16(Z1, Z2, n, "bf_act_backward_s32");
        fill32(G, 2 * n, INT32_MIN, INT32_MAX);
        bf_upsample2_backward_s32(Z1, G, C, T);
        bf_upsample2_backward_s32_ref(Z2, G, C, T);
        SAME16(Z1, Z2, n, "bf_upsample2_backward_s32");
    }
}

int main(void)
{
    printf("fixed kernel fuzz: the dispatchers call the '%s' implementation\n", FX_KERNELS_NAME);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(fuzz_linear),      cmocka_unit_test(fuzz_conv1d),
        cmocka_unit_test(fuzz_attention),   cmocka_unit_test(fuzz_elementwise),
        cmocka_unit_test(sigmoid_division_in_32_bits), cmocka_unit_test(fuzz_bf),
    };
    /* every SIMD level of the x86-64 kernels the CPU has, highest first (fixed/kernels_x86.c:
     * 2 AVX-512 VNNI, 1 AVX2, 0 the portable C; elsewhere fx_x86_set_level is 0: one run) */
    int rc = 0;
    const int top = fx_x86_set_level(2); /* -1: no x86 kernels in this build */
    for (int lv = top > 0 ? top : 0; lv >= 0; lv--) {
        char name[48];
        snprintf(name, sizeof name, "fixed_fuzz x86 level %d", top >= 0 ? fx_x86_set_level(lv) : -1);
        rc |= cmocka_run_group_tests_name(name, tests, NULL, NULL);
    }
    fx_x86_set_level(2);
    return rc;
}
