/* fuzz_main.c — the s16 kernels of this build (the ISA variant the dispatchers of
 * fixed_kernels.h call: DSP on M4 / M7 / M33, MVE on M55, portable C on M0+) against their
 * _ref twins on drawn shapes, parameters and data, on the device (qemu; output and counter: cortexm/platform.h).
 * The host's tests/test_fixed_fuzz.c cannot run the Arm variants; this is their fuzz.
 *
 * Each case draws sizes that are not multiples of 2, 4 or 8, length 1, the accumulator
 * chunk boundary (FX_ACC_CHUNK products), data at the extremes (-32768, -128), biases
 * beyond int32, multipliers at and below 2^30 and shifts of either sign (the fast
 * requantisation's edges), and both output types.  One line per kernel:
 *   fuzz KERNEL: N cases ok        or   FAIL fuzz KERNEL case K (sizes): element I is X, want Y
 * then "fuzz: N cases, M failed", then, under qemu -icount shift=0, the cost of each kernel at
 * the bundled model's shapes, the build's variant against the _ref (tools/kernel_cost.sh
 * tabulates these lines for doc/fixed-point-measured.md "Cost"):
 *   bench KERNEL (shape): fast F, ref R instructions/UNIT
 * Exit status 0 when none failed (main returns it to plat_exit: cortexm/startup.c).  FUZZ_CASES
 * cases a kernel (default 150; cortexm/targets.sh builds it with its own).  C99. */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fixed_kernels.h"
#include "platform.h"

#ifndef FUZZ_CASES
#define FUZZ_CASES 150
#endif

static uint32_t lcg = 0x2545F491u;
static uint32_t rnd(void)
{
    lcg = lcg * 1664525u + 1013904223u;
    return lcg ^ (lcg >> 15);
}
static int uni(int lo, int hi) { return lo + (int)(rnd() % (uint32_t)(hi - lo + 1)); }

/* a size: small, odd, around multiples of 4 and 8, or around the chunk boundary */
static int size_of(int lo, int hi)
{
    switch (rnd() % 6) {
    case 0: return lo;
    case 1: return uni(lo, lo + 9 < hi ? lo + 9 : hi);
    case 2: {
        const int s = uni(lo, hi) & ~7;
        const int v = s + uni(-1, 1);
        return v < lo ? lo : v > hi ? hi : v;
    }
    case 3: {
        const int v = FX_ACC_CHUNK + uni(-4, 4);
        return v < lo ? lo : v > hi ? hi : v;
    }
    default: return uni(lo, hi);
    }
}

/* s16 data of one of five kinds: full range, small, one extreme, mixed extremes, sparse */
static void fill16(int16_t *x, size_t n)
{
    const int kind = (int)(rnd() % 5);
    for (size_t i = 0; i < n; i++) {
        int32_t v = (int32_t)(int16_t)rnd();
        if (kind == 1) v >>= 8;
        if (kind == 2) v = -32768;
        if (kind == 3) v = (rnd() & 1) ? -32768 : 32767;
        if (kind == 4 && rnd() % 4) v = 0;
        x[i] = (int16_t)v;
    }
}
static void fill8(int8_t *w, size_t n)
{
    const int kind = (int)(rnd() % 4);
    for (size_t i = 0; i < n; i++) w[i] = (int8_t)(kind == 2 ? -128 : kind == 3 ? ((rnd() & 1) ? -128 : 127) : (int8_t)rnd());
}
/* a requantisation multiplier: usually [2^30, 2^31), sometimes exactly 2^30 or below */
static int32_t mult_of(void)
{
    switch (rnd() % 8) {
    case 0: return 1 << 30;
    case 1: return (int32_t)(rnd() >> 2);
    case 2: return INT32_MAX;
    default: return (int32_t)((1u << 30) | (rnd() >> 2));
    }
}
static int32_t shift_of(int lo, int hi) { return (int32_t)uni(lo, hi); }
static int64_t bias_of(void)
{
    switch (rnd() % 4) {
    case 0: return 0;
    case 1: return (int64_t)(int32_t)rnd() >> uni(0, 20);
    case 2: return (int64_t)(int32_t)rnd() * (int64_t)(int32_t)rnd();
    default: return (int64_t)(int32_t)rnd() >> 4;
    }
}

#define MAXN 24
#define MAXD 600
#define MAXW (128 * 384) /* the benches' largest weight matrix */
static int16_t X[MAXN * MAXD * 3], X2[MAXN * MAXD * 3], A[MAXN * MAXD], B[MAXN * MAXD];
static int16_t Y1[MAXN * MAXD * 2], Y2[MAXN * MAXD * 2];
static int32_t Z1[MAXN * MAXD], Z2[MAXN * MAXD];
static int8_t W[MAXW];
static int64_t BIAS[MAXD];
static int32_t MULT[MAXD], SHIFT[MAXD], S32[MAXN * MAXD];
static int16_t COS[MAXN * 64], SIN[MAXN * 64], GAMMA[MAXD];
static uint64_t scratch[8192];

static int n_fail, n_cases;

static int cmp16(const char *k, int cs, const int16_t *got, const int16_t *want, size_t n, const char *shape)
{
    for (size_t i = 0; i < n; i++)
        if (got[i] != want[i]) {
            plat_printf("FAIL fuzz %s case %d (%s): element %lu is %d, want %d\n", k, cs, shape, (unsigned long)i, got[i],
                   want[i]);
            n_fail++;
            return 1;
        }
    return 0;
}
static int cmp32(const char *k, int cs, const int32_t *got, const int32_t *want, size_t n, const char *shape)
{
    for (size_t i = 0; i < n; i++)
        if (got[i] != want[i]) {
            plat_printf("FAIL fuzz %s case %d (%s): element %lu is %ld, want %ld\n", k, cs, shape, (unsigned long)i,
                   (long)got[i], (long)want[i]);
            n_fail++;
            return 1;
        }
    return 0;
}

static void per_channel(int n, int smin, int smax)
{
    for (int o = 0; o < n; o++) {
        BIAS[o] = bias_of();
        MULT[o] = mult_of();
        SHIFT[o] = shift_of(smin, smax);
    }
}

static int fuzz_linear(int cs)
{
    const int N = size_of(1, MAXN), Din = size_of(1, MAXD), Dout = size_of(1, MAXW / Din < 40 ? MAXW / Din : 40);
    char shape[64];
    snprintf(shape, sizeof shape, "N %d, Din %d, Dout %d", N, Din, Dout);
    fill16(X, (size_t)N * Din);
    fill8(W, (size_t)Dout * Din);
    per_channel(Dout, -31, 8);
    fx_linear_params p = { W, (rnd() & 3) ? BIAS : NULL, MULT, SHIFT, -32768, 32767 };
    if (rnd() % 3 == 0) p.act_min = uni(-32768, 0), p.act_max = uni(0, 32767);
    if (linear_s16_buffer_size(N, Din, Dout) > sizeof scratch) return 0;
    if (rnd() & 1) {
        linear_s16(Y1, X, &p, N, Din, Dout, scratch);
        linear_s16_ref(Y2, X, &p, N, Din, Dout);
        return cmp16("linear_s16", cs, Y1, Y2, (size_t)N * Dout, shape);
    }
    p.act_min = INT32_MIN, p.act_max = INT32_MAX;
    linear_s16_s32(Z1, X, &p, N, Din, Dout, scratch);
    linear_s16_s32_ref(Z2, X, &p, N, Din, Dout);
    return cmp32("linear_s16_s32", cs, Z1, Z2, (size_t)N * Dout, shape);
}

static int fuzz_conv(int cs)
{
    fx_conv1d_params p;
    memset(&p, 0, sizeof p);
    p.K = uni(1, 5), p.stride = uni(1, 3), p.dilation = uni(1, 9), p.pad = uni(0, 10);
    const int Cin = size_of(1, 80), T = size_of(1, 60), Cout = size_of(1, 24);
    const int Tout = fx_conv1d_out_len(T, p.K, p.stride, p.pad, p.dilation);
    if (Tout < 1 || (size_t)Cin * T > sizeof X / 2 || (size_t)Cout * Tout > sizeof Y1 / 2 ||
        Cout * Cin * p.K > MAXW)
        return 0;
    char shape[96];
    snprintf(shape, sizeof shape, "Cin %d, T %d, Cout %d, K %d, stride %d, pad %d, dil %d", Cin, T, Cout, p.K,
             p.stride, p.pad, p.dilation);
    fill16(X, (size_t)Cin * T);
    fill8(W, (size_t)Cout * Cin * p.K);
    per_channel(Cout, -31, 8);
    p.w = W, p.bias = (rnd() & 3) ? BIAS : NULL, p.mult = MULT, p.shift = SHIFT;
    p.act_min = -32768, p.act_max = 32767;
    if (rnd() % 3 == 0) p.act_min = uni(-32768, 0), p.act_max = uni(0, 32767);
    p.act = uni(0, 2), p.leaky_m = mult_of(), p.leaky_e = shift_of(-12, 2);
    if (rnd() % 4 == 0) p.out_cs = 1, p.out_ts = Cout; /* the decoder's (T, C) output */
    if (conv1d_s16_buffer_size(Cin, T, Cout, &p) > sizeof scratch) return 0;
    if (rnd() % 4) {
        conv1d_s16(Y1, X, &p, Cin, T, Cout, scratch);
        conv1d_s16_ref(Y2, X, &p, Cin, T, Cout);
        return cmp16("conv1d_s16", cs, Y1, Y2, (size_t)Cout * Tout, shape);
    }
    p.act = FX_ACT_NONE, p.act_min = INT32_MIN, p.act_max = INT32_MAX;
    conv1d_s16_s32(Z1, X, &p, Cin, T, Cout, scratch);
    conv1d_s16_s32_ref(Z2, X, &p, Cin, T, Cout);
    return cmp32("conv1d_s16_s32", cs, Z1, Z2, (size_t)Cout * Tout, shape);
}

static int fuzz_attention(int cs)
{
    const int heads = uni(1, 4), hd = (rnd() & 1) ? 4 * uni(1, 12) : uni(1, 20), D = heads * hd, N = size_of(1, MAXN);
    const int R = 2 * uni(0, hd / 2);
    char shape[80];
    snprintf(shape, sizeof shape, "N %d, D %d, heads %d, R %d", N, D, heads, R);
    fill16(X, (size_t)N * 3 * D);
    if (rnd() & 1)
        for (int i = 0; i < N * 3 * D; i++) X[i] = (int16_t)(X[i] >> uni(0, 8));
    for (int i = 0; i < N * (R / 2); i++) COS[i] = (int16_t)uni(-32767, 32767), SIN[i] = (int16_t)uni(-32767, 32767);
    memcpy(X2, X, sizeof(int16_t) * (size_t)N * 3 * D);
    fx_attention_params p = { COS, SIN, heads, R, uni(0, 14), (int32_t)((1u << 30) | (rnd() >> 2)), shift_of(-20, 4),
                              mult_of(), shift_of(-20, 2) };
    if (rnd() % 4 == 0) p.sm_m = (int32_t)(rnd() >> 1) | 1;
    if (attention_s16_buffer_size(N, D, heads) > sizeof scratch) return 0;
    attention_s16(Y1, X, &p, N, D, scratch);
    attention_s16_ref(Y2, X2, &p, N, D, scratch);
    if (cmp16("attention_s16", cs, Y1, Y2, (size_t)N * D, shape)) return 1;
    return cmp16("attention_s16 (rotated qkv)", cs, X, X2, (size_t)N * 3 * D, shape);
}

static int fuzz_softmax(int cs)
{
    const int rows = uni(1, 4), n = size_of(1, 200);
    char shape[48];
    snprintf(shape, sizeof shape, "rows %d, n %d", rows, n);
    for (int i = 0; i < rows * n; i++) S32[i] = (rnd() % 3 == 0) ? (int32_t)rnd() : (int32_t)rnd() >> uni(8, 24);
    const int32_t m = (rnd() & 1) ? (int32_t)((1u << 30) | (rnd() >> 2)) : (int32_t)(rnd() >> 1) | 1;
    const int32_t e = shift_of(-24, 6);
    softmax_q15(Y1, S32, rows, n, m, e);
    softmax_q15_ref(Y2, S32, rows, n, m, e);
    return cmp16("softmax_q15", cs, Y1, Y2, (size_t)rows * n, shape);
}

static int fuzz_layernorm(int cs)
{
    const int N = size_of(1, 8), D = size_of(1, MAXD);
    char shape[40];
    snprintf(shape, sizeof shape, "N %d, D %d", N, D);
    fill16(X, (size_t)N * D);
    fill16(GAMMA, (size_t)D);
    for (int i = 0; i < D; i++) BIAS[i] = bias_of() >> uni(0, 16);
    fx_layernorm_params p = { GAMMA, (rnd() & 1) ? BIAS : NULL, uni(0, 1 << 20), mult_of(), shift_of(-31, 4) };
    if (rnd() % 4 == 0) p.eps_q = 0;
    layernorm_s16(Y1, X, &p, N, D);
    layernorm_s16_ref(Y2, X, &p, N, D);
    return cmp16("layernorm_s16", cs, Y1, Y2, (size_t)N * D, shape);
}

static int fuzz_add(int cs)
{
    const size_t n = (size_t)size_of(1, MAXN * 40);
    char shape[24];
    snprintf(shape, sizeof shape, "n %lu", (unsigned long)n);
    fill16(A, n);
    fill16(B, n);
    fx_add_params p = { mult_of(), shift_of(-31, 2), mult_of(), shift_of(-31, 2), uni(0, 20), mult_of(),
                        shift_of(-31, 6), -32768, 32767 };
    if (rnd() % 3 == 0) p.left_shift = 15;
    if (rnd() % 3 == 0) p.act_min = uni(-32768, 0), p.act_max = uni(0, 32767);
    add_s16(Y1, A, B, n, &p);
    add_s16_ref(Y2, A, B, n, &p);
    return cmp16("add_s16", cs, Y1, Y2, n, shape);
}

static int fuzz_silu(int cs)
{
    const int N = size_of(1, 6), H = size_of(1, 300);
    char shape[40];
    snprintf(shape, sizeof shape, "N %d, H %d", N, H);
    fill16(X, (size_t)N * 2 * H);
    fx_silu_params p = { mult_of(), shift_of(-24, 6), mult_of(), shift_of(-31, 4) };
    if (rnd() & 1) {
        swiglu_s16(Y1, X, N, H, &p);
        swiglu_s16_ref(Y2, X, N, H, &p);
        return cmp16("swiglu_s16", cs, Y1, Y2, (size_t)N * H, shape);
    }
    silu_s16(Y1, X, (size_t)N * H, &p);
    silu_s16_ref(Y2, X, (size_t)N * H, &p);
    return cmp16("silu_s16", cs, Y1, Y2, (size_t)N * H, shape);
}

static int fuzz_rotary(int cs)
{
    const int heads = uni(1, 4), hd = uni(1, 40), N = size_of(1, MAXN), R = 2 * uni(0, hd / 2);
    const int stride = heads * hd + uni(0, 9);
    char shape[64];
    snprintf(shape, sizeof shape, "N %d, heads %d, hd %d, R %d", N, heads, hd, R);
    fill16(X, (size_t)N * stride);
    memcpy(X2, X, sizeof(int16_t) * (size_t)N * stride);
    for (int i = 0; i < N * (R / 2); i++) COS[i] = (int16_t)uni(-32767, 32767), SIN[i] = (int16_t)uni(-32767, 32767);
    rotary_s16(X, stride, COS, SIN, N, heads, hd, R);
    rotary_s16_ref(X2, stride, COS, SIN, N, heads, hd, R);
    return cmp16("rotary_s16", cs, X, X2, (size_t)N * stride, shape);
}

/* ---- cost: instructions per MAC / element (qemu -icount shift=0) ------------------------
 * The platform counter (cortexm/platform.h: SysTick on Cortex-M, minstret on RISC-V) counts
 * instructions under -icount shift=0; an interval's count comes from plat_instructions. */
/* instructions x 100 per unit */
static uint32_t per_unit_x100(uint64_t instr, uint32_t units)
{
    return (uint32_t)((instr * 100u + units / 2u) / units);
}
static void bench_line(const char *name, uint64_t tf, uint64_t tr, uint32_t units, const char *unit)
{
    const uint32_t f = per_unit_x100(tf, units), r = per_unit_x100(tr, units);
    plat_printf("bench %s: fast %lu.%02lu, ref %lu.%02lu instructions/%s\n", name, (unsigned long)(f / 100u),
                (unsigned long)(f % 100u), (unsigned long)(r / 100u), (unsigned long)(r % 100u), unit);
}
#define TIMED(t, call)                                                                                             \
    do {                                                                                                           \
        const uint64_t t0_ = plat_now();                                                                           \
        call;                                                                                                      \
        t = plat_instructions(t0_);                                                                                \
    } while (0)

/* the bundled model's shapes (models/configs/bundled.json: D 128, 4 heads, FF 256, width 64,
 * L 50: 51 tokens), moderate data, multipliers of the quantiser's form */
static void bench(void)
{
    if (plat_counter_start()) {
        plat_printf("bench: the instruction counter does not count here (run qemu with -icount shift=0)\n");
        return;
    }
    uint64_t tf, tr;
    for (size_t i = 0; i < sizeof X / sizeof X[0]; i++) X[i] = (int16_t)((int32_t)(int16_t)rnd() >> 3);
    for (size_t i = 0; i < sizeof W; i++) W[i] = (int8_t)rnd();
    for (int i = 0; i < MAXD; i++) {
        BIAS[i] = (int64_t)(int32_t)rnd() >> 10;
        MULT[i] = (int32_t)((1u << 30) | (rnd() >> 2));
        SHIFT[i] = -12 - (int32_t)(rnd() % 4);
        GAMMA[i] = (int16_t)((int16_t)rnd() >> 2);
    }
    {
        static const int sh[2][3] = { { 51, 128, 384 }, { 51, 256, 128 } };
        for (int k = 0; k < 2; k++) {
            const int N = sh[k][0], Din = sh[k][1], Dout = sh[k][2];
            const fx_linear_params p = { W, BIAS, MULT, SHIFT, -32768, 32767 };
            char name[48];
            TIMED(tf, linear_s16(Y1, X, &p, N, Din, Dout, scratch));
            TIMED(tr, linear_s16_ref(Y2, X, &p, N, Din, Dout));
            snprintf(name, sizeof name, "linear_s16 (%d x %d -> %d)", N, Din, Dout);
            bench_line(name, tf, tr, (uint32_t)(N * Din * Dout), "MAC");
        }
    }
    {
        fx_conv1d_params p;
        memset(&p, 0, sizeof p);
        p.w = W, p.bias = BIAS, p.mult = MULT, p.shift = SHIFT, p.act_min = -32768, p.act_max = 32767;
        p.K = 3, p.stride = 1, p.pad = 3, p.dilation = 3, p.act = FX_ACT_LEAKY, p.leaky_m = 1374389535, p.leaky_e = -6;
        TIMED(tf, conv1d_s16(Y1, X, &p, 64, 50, 64, scratch));
        TIMED(tr, conv1d_s16_ref(Y2, X, &p, 64, 50, 64));
        bench_line("conv1d_s16 (64 x 50, k3 dil3, LeakyReLU -> 64)", tf, tr, 64u * 3u * 50u * 64u, "MAC");
    }
    {
        const int N = 51, D = 128, R = 16;
        for (int i = 0; i < N * R / 2; i++) COS[i] = (int16_t)uni(-32767, 32767), SIN[i] = (int16_t)uni(-32767, 32767);
        const fx_attention_params p = { COS, SIN, 4, R, 8, 1500000000, -8, 1400000000, -16 };
        memcpy(X2, X, sizeof(int16_t) * (size_t)N * 3 * D);
        TIMED(tf, attention_s16(Y1, X, &p, N, D, scratch));
        TIMED(tr, attention_s16_ref(Y2, X2, &p, N, D, scratch));
        bench_line("attention_s16 (51 tokens, D 128, 4 heads, rotary 16)", tf, tr, 2u * N * N * D, "MAC");
        TIMED(tf, rotary_s16(X, 3 * D, COS, SIN, N, 4, D / 4, R));
        TIMED(tr, rotary_s16_ref(X2, 3 * D, COS, SIN, N, 4, D / 4, R));
        bench_line("rotary_s16 (51 tokens, 4 heads of 32, rotary 16)", tf, tr, (uint32_t)(N * 4 * R), "element");
        for (int i = 0; i < N * N; i++) S32[i] = (int32_t)rnd() >> 14;
        TIMED(tf, softmax_q15(Y1, S32, N, N, 1500000000, -10));
        TIMED(tr, softmax_q15_ref(Y2, S32, N, N, 1500000000, -10));
        bench_line("softmax_q15 (51 rows of 51)", tf, tr, (uint32_t)(N * N), "element");
    }
    {
        const fx_layernorm_params p = { GAMMA, BIAS, 20, 1500000000, -15 };
        TIMED(tf, layernorm_s16(Y1, X, &p, 51, 128));
        TIMED(tr, layernorm_s16_ref(Y2, X, &p, 51, 128));
        bench_line("layernorm_s16 (51 x 128)", tf, tr, 51u * 128u, "element");
        const fx_add_params a = { 1 << 30, 0, 1500000000, -2, 15, 1300000000, -13, -32768, 32767 };
        TIMED(tf, add_s16(Y1, X, X + 51 * 128, 51 * 128, &a));
        TIMED(tr, add_s16_ref(Y2, X, X + 51 * 128, 51 * 128, &a));
        bench_line("add_s16 (51 x 128)", tf, tr, 51u * 128u, "element");
        const fx_silu_params sw = { 1500000000, 6, 1400000000, -12 };
        TIMED(tf, swiglu_s16(Y1, X, 51, 256, &sw));
        TIMED(tr, swiglu_s16_ref(Y2, X, 51, 256, &sw));
        bench_line("swiglu_s16 (51 x 256)", tf, tr, 51u * 256u, "element");
    }
}

typedef struct {
    const char *name;
    int (*run)(int);
} kernel;

int main(void)
{
    static const kernel ks[] = { { "linear_s16", fuzz_linear }, { "conv1d_s16", fuzz_conv },
                                 { "attention_s16", fuzz_attention }, { "softmax_q15", fuzz_softmax },
                                 { "layernorm_s16", fuzz_layernorm }, { "add_s16", fuzz_add },
                                 { "silu_s16 / swiglu_s16", fuzz_silu }, { "rotary_s16", fuzz_rotary } };
    for (size_t k = 0; k < sizeof ks / sizeof ks[0]; k++) {
        int bad = 0;
        for (int c = 0; c < FUZZ_CASES; c++) {
            bad += ks[k].run(c);
            n_cases++;
        }
        if (!bad) plat_printf("fuzz %s: %d cases ok\n", ks[k].name, FUZZ_CASES);
    }
    plat_printf("fuzz: %d cases, %d failed\n", n_cases, n_fail);
    bench();
    return n_fail ? 1 : 0;
}
