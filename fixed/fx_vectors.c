/* fx_vectors.c — the dispatcher of the fixed-point kernel vectors (fx_vectors.h). */
#include <string.h>

#include "fixed_kernels.h"
#include "fx_vectors.h"

static int dtype_size(int t) { return t == FX_I8 ? 1 : t == FX_I16 ? 2 : t == FX_I32 ? 4 : 8; }

static int64_t get(const fx_array *a, int32_t i)
{
    switch (a->dtype) {
    case FX_I8: return ((const int8_t *)a->data)[i];
    case FX_I16: return ((const int16_t *)a->data)[i];
    case FX_I32: return ((const int32_t *)a->data)[i];
    default: return ((const int64_t *)a->data)[i];
    }
}

/* The work buffer is carved into 8-byte aligned pieces. */
typedef struct {
    uint8_t *base;
    size_t used, cap;
} arena;
static void *take(arena *a, size_t bytes)
{
    const size_t at = (a->used + 7u) & ~(size_t)7u;
    if (at > a->cap || bytes > a->cap - at) return NULL;
    a->used = at + bytes;
    return a->base + at;
}

#define BAD(msg)                                                                                   \
    do {                                                                                           \
        r->why = (msg);                                                                            \
        return FX_BAD;                                                                             \
    } while (0)
#define NEED(cond, msg)                                                                            \
    do {                                                                                           \
        if (!(cond)) BAD(msg);                                                                     \
    } while (0)
/* in[i] must be of dtype t with n elements */
#define INPUT(i, t, count)                                                                         \
    do {                                                                                           \
        if (c->n_in <= (i) || c->in[i].dtype != (t) || (int64_t)c->in[i].n != (int64_t)(count))    \
            BAD("input size or dtype does not match the parameters");                              \
    } while (0)
#define OPTIONAL(i, t, count)                                                                      \
    do {                                                                                           \
        if (c->n_in <= (i) || c->in[i].dtype != (t) ||                                             \
            (c->in[i].n != 0 && (int64_t)c->in[i].n != (int64_t)(count)))                          \
            BAD("optional input size or dtype does not match the parameters");                     \
    } while (0)
#define IN(i, type) ((const type *)c->in[i].data)
#define OPT(i, type) (c->in[i].n ? (const type *)c->in[i].data : NULL)
#define OUTPUT(type, count)                                                                        \
    do {                                                                                           \
        if (!count_is(c->out.n, (int64_t)(count)) ||                        \
            dtype_size(c->out.dtype) != (int)sizeof(type))                                         \
            BAD("output size or dtype does not match");                                            \
        out_bytes = (size_t)(count) * sizeof(type);                                                \
        out = take(&ar, out_bytes);                                                                \
        if (!out) goto nowork;                                                                     \
    } while (0)
#define SCRATCH(ptr, bytes)                                                                        \
    do {                                                                                           \
        ptr = take(&ar, (bytes));                                                                  \
        if (!ptr) goto nowork;                                                                     \
    } while (0)

static int count_is(int32_t n, int64_t count) { return count <= INT32_MAX && (int64_t)n == count; }
static int shift_ok(int64_t e) { return e >= -31 && e <= 30; }
static int shifts_ok(const int32_t *e, int32_t n)
{
    for (int32_t i = 0; i < n; i++)
        if (!shift_ok(e[i])) return 0;
    return 1;
}
static int mults_ok(const int32_t *m, int32_t n)
{
    for (int32_t i = 0; i < n; i++)
        if (m[i] < 0) return 0;
    return 1;
}
static int s8(int64_t v) { return v >= -128 && v <= 127; }
static int s16(int64_t v) { return v >= -32768 && v <= 32767; }

int fx_vector_run(const fx_case *c, int variant, void *work, size_t work_bytes, fx_result *r)
{
    arena ar = {(uint8_t *)work, 0, work_bytes};
    void *out = NULL;
    size_t out_bytes = 0;
    r->n_out = 0;
    r->index = -1;
    r->got = r->want = 0;
    r->hash = 0;
    r->why = "";
    if (c->params.dtype != FX_I32 || c->params.n < 2) BAD("params: not an int32 array of at least 2");
    const int32_t *p = (const int32_t *)c->params.data;
    if (p[0] != MOLA_FIXED_VECTOR_VERSION) BAD("params[0]: unknown vector format version");
    if (p[1] != MOLA_FIXED_ROUNDING_ID) BAD("params[1]: vector made with another rounding mode");
    const int np = c->params.n - 2;
    const int32_t *q = p + 2; // the kernel's parameters
    const char *k = c->kernel;
    for (int i = 0; i < c->n_in; i++)
        if (c->in[i].n < 0 || c->in[i].dtype < FX_I8 || c->in[i].dtype > FX_I64) BAD("bad input array");

    if (!strcmp(k, "conv1d_s8")) {
        NEED(np == 12, "conv1d_s8: 12 parameters");
        const int Cin = q[0], T = q[1], Cout = q[2], K = q[3], st = q[4], pad = q[5], dil = q[6];
        NEED(Cin >= 1 && T >= 1 && Cout >= 1 && K >= 1 && st >= 1 && pad >= 0 && dil >= 1, "conv1d_s8: sizes");
        NEED((int64_t)Cin * K <= 65536 && (int64_t)Cin * T <= (1 << 24) && pad <= 4096 && dil <= 4096 && K <= 4096,
             "conv1d_s8: sizes out of range");
        NEED(s8(q[7]) && s8(q[8]) && s8(q[9]) && s8(q[10]) && q[9] <= q[10], "conv1d_s8: zero points / clamp");
        const int Tout = fx_conv1d_out_len(T, K, st, pad, dil);
        NEED(Tout >= 1, "conv1d_s8: empty output");
        INPUT(0, FX_I8, (int64_t)Cin * T);
        INPUT(1, FX_I8, (int64_t)Cout * Cin * K);
        OPTIONAL(2, FX_I32, Cout);
        INPUT(3, FX_I32, Cout);
        INPUT(4, FX_I32, Cout);
        NEED(mults_ok(IN(3, int32_t), Cout) && shifts_ok(IN(4, int32_t), Cout), "conv1d_s8: multipliers");
        OUTPUT(int8_t, (int64_t)Cout * Tout);
        if (variant == 1) {
            conv1d_s8_ref(out, IN(0, int8_t), IN(1, int8_t), OPT(2, int32_t), IN(3, int32_t), IN(4, int32_t), Cin, T,
                          Cout, K, st, pad, dil, q[7], q[8], q[9], q[10]);
        } else {
            void *scr;
            SCRATCH(scr, conv1d_s8_buffer_size(Cin, K));
            conv1d_s8(out, IN(0, int8_t), IN(1, int8_t), OPT(2, int32_t), IN(3, int32_t), IN(4, int32_t), Cin, T,
                      Cout, K, st, pad, dil, q[7], q[8], q[9], q[10], scr);
        }
    } else if (!strcmp(k, "linear_s8")) {
        NEED(np == 7, "linear_s8: 7 parameters");
        const int N = q[0], Din = q[1], Dout = q[2];
        NEED(N >= 1 && Din >= 1 && Din <= 32768 && Dout >= 1 && (int64_t)N * Din <= (1 << 24), "linear_s8: sizes");
        NEED(s8(q[3]) && s8(q[4]) && s8(q[5]) && s8(q[6]) && q[5] <= q[6], "linear_s8: zero points / clamp");
        INPUT(0, FX_I8, (int64_t)N * Din);
        INPUT(1, FX_I8, (int64_t)Dout * Din);
        OPTIONAL(2, FX_I32, Dout);
        INPUT(3, FX_I32, Dout);
        INPUT(4, FX_I32, Dout);
        NEED(mults_ok(IN(3, int32_t), Dout) && shifts_ok(IN(4, int32_t), Dout), "linear_s8: multipliers");
        OUTPUT(int8_t, (int64_t)N * Dout);
        if (variant == 1) {
            linear_s8_ref(out, IN(0, int8_t), IN(1, int8_t), OPT(2, int32_t), IN(3, int32_t), IN(4, int32_t), N, Din,
                          Dout, q[3], q[4], q[5], q[6]);
        } else {
            void *scr;
            SCRATCH(scr, linear_s8_buffer_size(Dout));
            linear_s8(out, IN(0, int8_t), IN(1, int8_t), OPT(2, int32_t), IN(3, int32_t), IN(4, int32_t), N, Din, Dout,
                      q[3], q[4], q[5], q[6], scr);
        }
    } else if (!strcmp(k, "linear_s8_s16")) {
        NEED(np == 6, "linear_s8_s16: 6 parameters");
        const int N = q[0], Din = q[1], Dout = q[2];
        NEED(N >= 1 && Din >= 1 && Din <= 32768 && Dout >= 1 && (int64_t)N * Din <= (1 << 24), "linear_s8_s16: sizes");
        NEED(s8(q[3]) && s16(q[4]) && s16(q[5]) && q[4] <= q[5], "linear_s8_s16: zero point / clamp");
        INPUT(0, FX_I8, (int64_t)N * Din);
        INPUT(1, FX_I8, (int64_t)Dout * Din);
        OPTIONAL(2, FX_I32, Dout);
        INPUT(3, FX_I32, Dout);
        INPUT(4, FX_I32, Dout);
        NEED(mults_ok(IN(3, int32_t), Dout) && shifts_ok(IN(4, int32_t), Dout), "linear_s8_s16: multipliers");
        OUTPUT(int16_t, (int64_t)N * Dout);
        if (variant == 1) {
            linear_s8_s16_ref(out, IN(0, int8_t), IN(1, int8_t), OPT(2, int32_t), IN(3, int32_t), IN(4, int32_t), N,
                              Din, Dout, q[3], q[4], q[5]);
        } else {
            void *scr;
            SCRATCH(scr, linear_s8_buffer_size(Dout));
            linear_s8_s16(out, IN(0, int8_t), IN(1, int8_t), OPT(2, int32_t), IN(3, int32_t), IN(4, int32_t), N, Din,
                          Dout, q[3], q[4], q[5], scr);
        }
    } else if (!strcmp(k, "linear_s16")) {
        NEED(np == 5, "linear_s16: 5 parameters");
        const int N = q[0], Din = q[1], Dout = q[2];
        NEED(N >= 1 && Din >= 1 && Dout >= 1 && (int64_t)N * Din <= (1 << 24), "linear_s16: sizes");
        NEED(s16(q[3]) && s16(q[4]) && q[3] <= q[4], "linear_s16: clamp");
        INPUT(0, FX_I16, (int64_t)N * Din);
        INPUT(1, FX_I8, (int64_t)Dout * Din);
        OPTIONAL(2, FX_I64, Dout);
        INPUT(3, FX_I32, Dout);
        INPUT(4, FX_I32, Dout);
        NEED(mults_ok(IN(3, int32_t), Dout) && shifts_ok(IN(4, int32_t), Dout), "linear_s16: multipliers");
        OUTPUT(int16_t, (int64_t)N * Dout);
        linear_s16(out, IN(0, int16_t), IN(1, int8_t), OPT(2, int64_t), IN(3, int32_t), IN(4, int32_t), N, Din, Dout,
                   q[3], q[4]);
    } else if (!strcmp(k, "relu_s8")) {
        NEED(np == 2 && q[0] >= 1 && s8(q[1]), "relu_s8: parameters");
        INPUT(0, FX_I8, q[0]);
        OUTPUT(int8_t, q[0]);
        relu_s8(out, IN(0, int8_t), (size_t)q[0], q[1]);
    } else if (!strcmp(k, "leaky_relu_s8")) {
        NEED(np == 7 && q[0] >= 1 && s8(q[1]) && s8(q[2]), "leaky_relu_s8: parameters");
        NEED(q[3] >= 0 && shift_ok(q[4]) && q[5] >= 0 && shift_ok(q[6]), "leaky_relu_s8: multipliers");
        INPUT(0, FX_I8, q[0]);
        OUTPUT(int8_t, q[0]);
        leaky_relu_s8(out, IN(0, int8_t), (size_t)q[0], q[1], q[2], q[3], q[4], q[5], q[6]);
    } else if (!strcmp(k, "upsample2_s8")) {
        NEED(np == 2 && q[0] >= 1 && q[1] >= 1 && (int64_t)q[0] * q[1] <= (1 << 24), "upsample2_s8: parameters");
        INPUT(0, FX_I8, (int64_t)q[0] * q[1]);
        OUTPUT(int8_t, (int64_t)q[0] * q[1] * 2);
        upsample2_s8(out, IN(0, int8_t), q[0], q[1]);
    } else if (!strcmp(k, "lut_s8")) {
        NEED(np == 1 && q[0] >= 1, "lut_s8: parameters");
        INPUT(0, FX_I8, q[0]);
        INPUT(1, FX_I8, 256);
        OUTPUT(int8_t, q[0]);
        lut_s8(out, IN(0, int8_t), (size_t)q[0], IN(1, int8_t));
    } else if (!strcmp(k, "swiglu_s8")) {
        NEED(np == 7 && q[0] >= 1 && q[1] >= 1 && (int64_t)q[0] * q[1] <= (1 << 23), "swiglu_s8: sizes");
        NEED(s8(q[2]) && s8(q[3]) && q[4] >= 0 && shift_ok(q[5]) && s8(q[6]), "swiglu_s8: parameters");
        INPUT(0, FX_I8, (int64_t)q[0] * q[1] * 2);
        INPUT(1, FX_I8, 256);
        OUTPUT(int8_t, (int64_t)q[0] * q[1]);
        swiglu_s8(out, IN(0, int8_t), IN(1, int8_t), q[0], q[1], q[2], q[3], q[4], q[5], q[6]);
    } else if (!strcmp(k, "add_s8")) {
        NEED(np == 13 && q[0] >= 1, "add_s8: parameters");
        NEED(s8(q[1]) && s8(q[4]) && s8(q[8]) && s8(q[11]) && s8(q[12]) && q[11] <= q[12], "add_s8: zero points");
        NEED(q[2] >= 0 && q[5] >= 0 && q[9] >= 0 && shift_ok(q[3]) && shift_ok(q[6]) && shift_ok(q[10]),
             "add_s8: multipliers");
        NEED(q[7] >= 0 && q[7] <= 20, "add_s8: left shift");
        INPUT(0, FX_I8, q[0]);
        INPUT(1, FX_I8, q[0]);
        OUTPUT(int8_t, q[0]);
        add_s8(out, IN(0, int8_t), IN(1, int8_t), (size_t)q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8], q[9],
               q[10], q[11], q[12]);
    } else if (!strcmp(k, "add_s16")) {
        NEED(np == 10 && q[0] >= 1 && s16(q[8]) && s16(q[9]) && q[8] <= q[9], "add_s16: parameters");
        NEED(q[1] >= 0 && q[3] >= 0 && q[6] >= 0 && shift_ok(q[2]) && shift_ok(q[4]) && shift_ok(q[7]),
             "add_s16: multipliers");
        NEED(q[5] >= 0 && q[5] <= 20, "add_s16: left shift");
        INPUT(0, FX_I16, q[0]);
        INPUT(1, FX_I16, q[0]);
        OUTPUT(int16_t, q[0]);
        add_s16(out, IN(0, int16_t), IN(1, int16_t), (size_t)q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8],
                q[9]);
    } else if (!strcmp(k, "requantize_s8")) {
        NEED(np == 6 && q[0] >= 1 && q[1] >= 0 && shift_ok(q[2]) && s8(q[3]) && s8(q[4]) && s8(q[5]) && q[4] <= q[5],
             "requantize_s8: parameters");
        INPUT(0, FX_I32, q[0]);
        OUTPUT(int8_t, q[0]);
        requantize_s8(out, IN(0, int32_t), (size_t)q[0], q[1], q[2], q[3], q[4], q[5]);
    } else if (!strcmp(k, "requantize_s16")) {
        NEED(np == 5 && q[0] >= 1 && q[1] >= 0 && shift_ok(q[2]) && s16(q[3]) && s16(q[4]) && q[3] <= q[4],
             "requantize_s16: parameters");
        INPUT(0, FX_I32, q[0]);
        OUTPUT(int16_t, q[0]);
        requantize_s16(out, IN(0, int32_t), (size_t)q[0], q[1], q[2], q[3], q[4]);
    } else if (!strcmp(k, "layernorm_s16_s8") || !strcmp(k, "layernorm_s16")) {
        const int to8 = !strcmp(k, "layernorm_s16_s8");
        NEED(np == (to8 ? 6 : 5), "layernorm: parameters");
        const int N = q[0], D = q[1];
        NEED(N >= 1 && D >= 1 && D <= 4096 && (int64_t)N * D <= (1 << 24), "layernorm: sizes");
        NEED(q[2] >= 0 && q[2] <= (1 << 20) && q[3] >= 0 && shift_ok(q[4]) && (!to8 || s8(q[5])),
             "layernorm: parameters");
        INPUT(0, FX_I16, (int64_t)N * D);
        INPUT(1, FX_I16, D);
        OPTIONAL(2, FX_I64, D);
        if (to8) {
            OUTPUT(int8_t, (int64_t)N * D);
            layernorm_s16_s8(out, IN(0, int16_t), IN(1, int16_t), OPT(2, int64_t), N, D, q[2], q[3], q[4], q[5]);
        } else {
            OUTPUT(int16_t, (int64_t)N * D);
            layernorm_s16(out, IN(0, int16_t), IN(1, int16_t), OPT(2, int64_t), N, D, q[2], q[3], q[4]);
        }
    } else if (!strcmp(k, "softmax_q15")) {
        NEED(np == 4 && q[0] >= 1 && q[1] >= 1 && q[1] <= 65536 && (int64_t)q[0] * q[1] <= (1 << 24),
             "softmax_q15: sizes");
        NEED(q[2] > 0 && shift_ok(q[3]), "softmax_q15: multiplier");
        INPUT(0, FX_I32, (int64_t)q[0] * q[1]);
        OUTPUT(int16_t, (int64_t)q[0] * q[1]);
        softmax_q15(out, IN(0, int32_t), q[0], q[1], q[2], q[3]);
    } else if (!strcmp(k, "rotary_s8")) {
        NEED(np == 4, "rotary_s8: parameters");
        const int N = q[0], H = q[1], hd = q[2], R = q[3];
        NEED(N >= 1 && H >= 1 && hd >= 1 && R >= 2 && R % 2 == 0 && R <= hd && (int64_t)N * H * hd <= (1 << 24),
             "rotary_s8: sizes");
        INPUT(0, FX_I8, (int64_t)N * H * hd);
        INPUT(1, FX_I16, (int64_t)N * (R / 2));
        INPUT(2, FX_I16, (int64_t)N * (R / 2));
        OUTPUT(int8_t, (int64_t)N * H * hd);
        memcpy(out, c->in[0].data, out_bytes);
        rotary_s8(out, H * hd, IN(1, int16_t), IN(2, int16_t), N, H, hd, R);
    } else if (!strcmp(k, "attention_s8")) {
        NEED(np == 9, "attention_s8: parameters");
        const int N = q[0], D = q[1], H = q[2], R = q[3];
        NEED(N >= 1 && N <= 4096 && D >= 1 && H >= 1 && D % H == 0 && D / H <= 65536 && (int64_t)N * D <= (1 << 22),
             "attention_s8: sizes");
        NEED(R >= 0 && R % 2 == 0 && R <= D / H, "attention_s8: rotary width");
        NEED(q[4] > 0 && shift_ok(q[5]) && q[6] >= 0 && shift_ok(q[7]) && s8(q[8]), "attention_s8: multipliers");
        INPUT(0, FX_I8, (int64_t)N * 3 * D);
        INPUT(1, FX_I16, (int64_t)N * (R / 2));
        INPUT(2, FX_I16, (int64_t)N * (R / 2));
        OUTPUT(int8_t, (int64_t)N * D);
        int8_t *qkv;
        void *scr;
        SCRATCH(qkv, (size_t)N * 3 * D);
        SCRATCH(scr, attention_s8_buffer_size(N));
        memcpy(qkv, c->in[0].data, (size_t)N * 3 * D);
        attention_s8(out, qkv, IN(1, int16_t), IN(2, int16_t), N, D, H, R, q[4], q[5], q[6], q[7], q[8], scr);
    } else if (!strcmp(k, "fourier_q15")) {
        NEED(np == 2 && q[0] >= 1 && q[0] <= 65536 && q[1] >= 0 && q[1] <= 999, "fourier_q15: parameters");
        INPUT(0, FX_I32, q[0]);
        OUTPUT(int16_t, (int64_t)2 * q[0]);
        fourier_q15(out, q[1], IN(0, int32_t), q[0]);
    } else if (!strcmp(k, "rotary_tables_q15")) {
        NEED(np == 2 && q[0] >= 1 && q[1] >= 2 && q[1] % 2 == 0 && (int64_t)q[0] * q[1] <= (1 << 22),
             "rotary_tables_q15: parameters");
        const int32_t half = (int32_t)((int64_t)q[0] * (q[1] / 2));
        INPUT(0, FX_I32, q[1] / 2);
        OUTPUT(int16_t, (int64_t)2 * half);
        rotary_tables_q15(out, (int16_t *)out + half, (const uint32_t *)c->in[0].data, q[0], q[1]);
    } else if (!strcmp(k, "sincos_q15")) {
        NEED(np == 1 && q[0] >= 1 && q[0] <= (1 << 22), "sincos_q15: parameters");
        INPUT(0, FX_I32, q[0]);
        OUTPUT(int16_t, (int64_t)2 * q[0]);
        for (int32_t i = 0; i < q[0]; i++) {
            const uint32_t ph = (uint32_t)IN(0, int32_t)[i];
            ((int16_t *)out)[i] = fx_sin_q15(ph);
            ((int16_t *)out)[q[0] + i] = fx_cos_q15(ph);
        }
    } else if (!strcmp(k, "isqrt32")) {
        NEED(np == 1 && q[0] >= 1, "isqrt32: parameters");
        INPUT(0, FX_I64, q[0]);
        OUTPUT(int32_t, q[0]);
        for (int32_t i = 0; i < q[0]; i++) {
            const int64_t v = IN(0, int64_t)[i];
            NEED(v >= 0 && v <= (int64_t)UINT32_MAX, "isqrt32: input out of range");
            ((int32_t *)out)[i] = fx_isqrt32((uint32_t)v);
        }
    } else if (!strcmp(k, "isqrt64")) {
        NEED(np == 1 && q[0] >= 1, "isqrt64: parameters");
        INPUT(0, FX_I64, q[0]);
        OUTPUT(int64_t, q[0]);
        for (int32_t i = 0; i < q[0]; i++) ((int64_t *)out)[i] = fx_isqrt64((uint64_t)IN(0, int64_t)[i]);
    } else if (!strcmp(k, "inv_sqrt_q31")) {
        NEED(np == 1 && q[0] >= 1, "inv_sqrt_q31: parameters");
        INPUT(0, FX_I64, q[0]);
        OUTPUT(int32_t, (int64_t)2 * q[0]);
        for (int32_t i = 0; i < q[0]; i++) {
            const int64_t v = IN(0, int64_t)[i];
            NEED(v >= 1, "inv_sqrt_q31: input must be >= 1");
            int32_t m;
            ((int32_t *)out)[q[0] + i] = fx_inv_sqrt_q31((uint64_t)v, &m);
            ((int32_t *)out)[i] = m;
        }
    } else if (!strcmp(k, "exp2_neg_q30")) {
        NEED(np == 1 && q[0] >= 1, "exp2_neg_q30: parameters");
        INPUT(0, FX_I32, q[0]);
        OUTPUT(int32_t, q[0]);
        for (int32_t i = 0; i < q[0]; i++) {
            const int32_t f = IN(0, int32_t)[i];
            NEED(f >= 0 && f < 65536, "exp2_neg_q30: input out of range");
            ((int32_t *)out)[i] = fx_exp2_neg_q30(f);
        }
    } else if (!strcmp(k, "exp2_q16")) {
        NEED(np == 1 && q[0] >= 1, "exp2_q16: parameters");
        INPUT(0, FX_I32, q[0]);
        OUTPUT(int32_t, q[0]);
        for (int32_t i = 0; i < q[0]; i++) ((int32_t *)out)[i] = fx_exp2_q16(IN(0, int32_t)[i]);
    } else if (!strcmp(k, "vae_sample_q16")) {
        NEED(np == 1 && q[0] >= 1, "vae_sample_q16: parameters");
        INPUT(0, FX_I32, q[0]);
        INPUT(1, FX_I32, q[0]);
        INPUT(2, FX_I32, q[0]);
        OUTPUT(int32_t, q[0]);
        vae_sample_q16(out, IN(0, int32_t), IN(1, int32_t), IN(2, int32_t), (size_t)q[0]);
    } else if (!strcmp(k, "table_exp2")) {
        NEED(np == 0, "table_exp2: no parameters");
        OUTPUT(int32_t, 65);
        memcpy(out, fx_exp2_table, sizeof fx_exp2_table);
    } else if (!strcmp(k, "table_sin")) {
        NEED(np == 0, "table_sin: no parameters");
        OUTPUT(int16_t, 257);
        memcpy(out, fx_sin_table, sizeof fx_sin_table);
    } else if (!strcmp(k, "srdhm") || !strcmp(k, "rdbpot") || !strcmp(k, "mbqm") || !strcmp(k, "mbqm64")) {
        NEED(np == 1 && q[0] >= 1, "requant primitive: parameters");
        const int32_t n = q[0];
        const int is64 = !strcmp(k, "mbqm64");
        INPUT(0, is64 ? FX_I64 : FX_I32, n);
        INPUT(1, FX_I32, n);
        if (k[0] == 'm') INPUT(2, FX_I32, n);
        OUTPUT(int32_t, n);
        int32_t *o = (int32_t *)out;
        for (int32_t i = 0; i < n; i++) {
            const int32_t b = IN(1, int32_t)[i];
            if (!strcmp(k, "srdhm")) {
                o[i] = srdhm(IN(0, int32_t)[i], b);
            } else if (!strcmp(k, "rdbpot")) {
                NEED(b >= 0 && b <= 31, "rdbpot: exponent out of range");
                o[i] = rdbpot(IN(0, int32_t)[i], b);
            } else {
                const int32_t e = IN(2, int32_t)[i];
                NEED(b >= 0 && shift_ok(e), "mbqm: multiplier out of range");
                o[i] = is64 ? mbqm64(IN(0, int64_t)[i], b, e) : mbqm(IN(0, int32_t)[i], b, e);
            }
        }
    } else if (!strcmp(k, "cfg_q16")) {
        NEED(np == 2 && q[0] >= 1, "cfg_q16: parameters");
        INPUT(0, FX_I32, q[0]);
        INPUT(1, FX_I32, q[0]);
        OUTPUT(int32_t, q[0]);
        cfg_q16(out, IN(0, int32_t), IN(1, int32_t), (size_t)q[0], q[1]);
    } else if (!strcmp(k, "axpby_q30")) {
        NEED(np == 3 && q[0] >= 1, "axpby_q30: parameters");
        INPUT(0, FX_I32, q[0]);
        INPUT(1, FX_I32, q[0]);
        OUTPUT(int32_t, q[0]);
        axpby_q30(out, q[1], IN(0, int32_t), q[2], IN(1, int32_t), (size_t)q[0]);
    } else if (!strcmp(k, "ddim_step_q16")) {
        NEED(np == 5 && q[0] >= 1, "ddim_step_q16: parameters");
        INPUT(0, FX_I32, q[0]);
        INPUT(1, FX_I32, q[0]);
        OUTPUT(int32_t, (int64_t)2 * q[0]);
        ddim_step_q16(out, (int32_t *)out + q[0], IN(0, int32_t), IN(1, int32_t), (size_t)q[0], q[1], q[2], q[3],
                      q[4]);
    } else {
        r->why = "unknown kernel";
        return FX_UNKNOWN;
    }

    // compare, integer by integer
    const fx_array got = {c->out.dtype, c->out.n, out};
    (void)out_bytes;
    r->n_out = c->out.n;
    uint32_t h = 2166136261u;
    for (int32_t i = 0; i < c->out.n; i++) {
        const uint64_t u = (uint64_t)get(&got, i);
        for (int b = 0; b < 64; b += 8) h = (h ^ (uint32_t)((u >> b) & 0xffu)) * 16777619u;
    }
    r->hash = h;
    for (int32_t i = 0; i < c->out.n; i++) {
        const int64_t g = get(&got, i), w = get(&c->out, i);
        if (g != w) {
            r->index = i;
            r->got = g;
            r->want = w;
            return FX_DIFFER;
        }
    }
    return FX_OK;
nowork:
    r->why = "work buffer too small";
    return FX_NOWORK;
}
