/* fx_vectors.c — the runner of the fixed-point kernel vectors (fx_vectors.h): one
 * function per kernel, found by name in one table.  Each validates every size and
 * range of its vector before it calls the kernel (variant 0: the dispatcher of
 * fixed_kernels.h, i.e. the fast implementation of this build; variant 1: the _ref). */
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

/* One run: the case, its kernel parameters q[0..np), the variant, the work buffer carved
 * into 8-byte aligned pieces, the output. */
typedef struct {
    const fx_case *c;
    const int32_t *q;
    int np, variant;
    uint8_t *base;
    size_t used, cap;
    void *out;
    fx_result *r;
} run;

static void *take(run *x, size_t bytes)
{
    const size_t at = (x->used + 7u) & ~(size_t)7u;
    if (at > x->cap || bytes > x->cap - at) return NULL;
    x->used = at + bytes;
    return x->base + at;
}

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
static int s16(int64_t v) { return v >= -32768 && v <= 32767; }
static int act_ok(int64_t a) { return a == FX_ACT_NONE || a == FX_ACT_RELU || a == FX_ACT_LEAKY; }

#define BAD(msg)                                                                                   \
    do {                                                                                           \
        x->r->why = (msg);                                                                         \
        return FX_BAD;                                                                             \
    } while (0)
#define NEED(cond, msg)                                                                            \
    do {                                                                                           \
        if (!(cond)) BAD(msg);                                                                     \
    } while (0)
/* in[i] must be of dtype t with count elements (OPTIONAL: or empty) */
#define INPUT(i, t, count)                                                                         \
    do {                                                                                           \
        if (x->c->n_in <= (i) || x->c->in[i].dtype != (t) || (int64_t)x->c->in[i].n != (int64_t)(count)) \
            BAD("input size or dtype does not match the parameters");                              \
    } while (0)
#define OPTIONAL(i, t, count)                                                                      \
    do {                                                                                           \
        if (x->c->n_in <= (i) || x->c->in[i].dtype != (t) ||                                       \
            (x->c->in[i].n != 0 && (int64_t)x->c->in[i].n != (int64_t)(count)))                    \
            BAD("optional input size or dtype does not match the parameters");                     \
    } while (0)
#define IN(i, type) ((const type *)x->c->in[i].data)
#define OPT(i, type) (x->c->in[i].n ? (const type *)x->c->in[i].data : NULL)
#define OUTPUT(type, count)                                                                        \
    do {                                                                                           \
        if (!count_is(x->c->out.n, (int64_t)(count)) || dtype_size(x->c->out.dtype) != (int)sizeof(type)) \
            BAD("output size or dtype does not match");                                            \
        x->out = take(x, (size_t)(count) * sizeof(type));                                          \
        if (!x->out) return FX_NOWORK;                                                             \
    } while (0)
#define SCRATCH(ptr, bytes)                                                                        \
    do {                                                                                           \
        ptr = take(x, (bytes));                                                                    \
        if (!ptr) return FX_NOWORK;                                                                \
    } while (0)
#define OUT(type) ((type *)x->out)
#define Q x->q
#define REF (x->variant == 1)

/* ---- linear, conv -------------------------------------------------------------- */

/* params [N, Din, Dout, act_min, act_max]; in x (N, Din) s16, w (Dout, Din), bias (Dout) i64 or
 * empty, mult, shift (Dout). */
static int linear_common(run *x, fx_linear_params *p, int *N, int *Din, int *Dout, int wide)
{
    NEED(x->np == 5, "linear: 5 parameters");
    *N = Q[0], *Din = Q[1], *Dout = Q[2];
    NEED(*N >= 1 && *Din >= 1 && *Din <= 65536 && *Dout >= 1 && (int64_t)*N * *Din <= (1 << 24) &&
             (int64_t)*Dout * *Din <= (1 << 24),
         "linear: sizes");
    NEED((wide || (s16(Q[3]) && s16(Q[4]))) && Q[3] <= Q[4], "linear: clamp");
    INPUT(0, FX_I16, (int64_t)*N * *Din);
    INPUT(1, FX_I8, (int64_t)*Dout * *Din);
    OPTIONAL(2, FX_I64, *Dout);
    INPUT(3, FX_I32, *Dout);
    INPUT(4, FX_I32, *Dout);
    NEED(mults_ok(IN(3, int32_t), *Dout) && shifts_ok(IN(4, int32_t), *Dout), "linear: multipliers");
    const fx_linear_params lp = {IN(1, int8_t), OPT(2, int64_t), IN(3, int32_t), IN(4, int32_t), Q[3], Q[4]};
    *p = lp;
    return FX_OK;
}

static int run_linear_s16(run *x)
{
    fx_linear_params p;
    int N, Din, Dout, st = linear_common(x, &p, &N, &Din, &Dout, 0);
    if (st) return st;
    OUTPUT(int16_t, (int64_t)N * Dout);
    void *scr;
    SCRATCH(scr, linear_s16_buffer_size(N, Din, Dout));
    if (REF) linear_s16_ref(OUT(int16_t), IN(0, int16_t), &p, N, Din, Dout);
    else linear_s16(OUT(int16_t), IN(0, int16_t), &p, N, Din, Dout, scr);
    return FX_OK;
}

static int run_linear_s16_s32(run *x)
{
    fx_linear_params p;
    int N, Din, Dout, st = linear_common(x, &p, &N, &Din, &Dout, 1);
    if (st) return st;
    OUTPUT(int32_t, (int64_t)N * Dout);
    void *scr;
    SCRATCH(scr, linear_s16_buffer_size(N, Din, Dout));
    if (REF) linear_s16_s32_ref(OUT(int32_t), IN(0, int16_t), &p, N, Din, Dout);
    else linear_s16_s32(OUT(int32_t), IN(0, int16_t), &p, N, Din, Dout, scr);
    return FX_OK;
}

/* params [H, sig_m, sig_e, tanh_m, tanh_e]; in h (H) s16 Q15, gi (3H) s16 Q11, w (3H, H), bias (3H)
 * i64 or empty, mult, shift (3H); out h' (H) (fixed/kernels_gru.c). */
static int run_gru_step_s16(run *x)
{
    NEED(x->np == 5 && Q[0] >= 1 && Q[0] <= 4096 && Q[1] >= 0 && shift_ok(Q[2]) && Q[3] >= 0 && shift_ok(Q[4]),
         "gru_step_s16: parameters");
    const int H = Q[0];
    INPUT(0, FX_I16, H);
    INPUT(1, FX_I16, 3 * H);
    INPUT(2, FX_I8, (int64_t)3 * H * H);
    OPTIONAL(3, FX_I64, 3 * H);
    INPUT(4, FX_I32, 3 * H);
    INPUT(5, FX_I32, 3 * H);
    NEED(mults_ok(IN(4, int32_t), 3 * H) && shifts_ok(IN(5, int32_t), 3 * H), "gru_step_s16: multipliers");
    const fx_gru_params p = {{IN(2, int8_t), OPT(3, int64_t), IN(4, int32_t), IN(5, int32_t), -32768, 32767},
                             Q[1], Q[2], Q[3], Q[4]};
    OUTPUT(int16_t, H);
    void *scr;
    SCRATCH(scr, gru_step_s16_buffer_size(H));
    (REF ? gru_step_s16_ref : gru_step_s16)(OUT(int16_t), IN(0, int16_t), IN(1, int16_t), &p, H, scr);
    return FX_OK;
}

/* params [Cin, T, Cout, K, stride, pad, dilation, act_min, act_max, act, leaky_m, leaky_e, layout]
 * (layout 0: dense (Cout, Tout), 1: transposed (Tout, Cout), i.e. out_cs 1, out_ts Cout);
 * in x (Cin, T) s16, w (Cout, Cin, K), bias (Cout) i64 or empty, mult, shift (Cout). */
static int conv_common(run *x, fx_conv1d_params *p, int *Cin, int *T, int *Cout, int *Tout, int wide)
{
    NEED(x->np == 13, "conv1d: 13 parameters");
    *Cin = Q[0], *T = Q[1], *Cout = Q[2];
    const int K = Q[3], st = Q[4], pad = Q[5], dil = Q[6];
    NEED(*Cin >= 1 && *T >= 1 && *Cout >= 1 && K >= 1 && st >= 1 && pad >= 0 && dil >= 1, "conv1d: sizes");
    NEED((int64_t)*Cin * K <= 65536 && (int64_t)*Cin * *T <= (1 << 24) && (int64_t)*Cout * *Cin * K <= (1 << 24) &&
             pad <= 4096 && dil <= 4096 && K <= 4096,
         "conv1d: sizes out of range");
    NEED((wide || (s16(Q[7]) && s16(Q[8]))) && Q[7] <= Q[8], "conv1d: clamp");
    NEED(act_ok(Q[9]) && (!wide || Q[9] == FX_ACT_NONE) && Q[10] >= 0 && shift_ok(Q[11]), "conv1d: activation");
    NEED(Q[12] == 0 || Q[12] == 1, "conv1d: layout");
    *Tout = fx_conv1d_out_len(*T, K, st, pad, dil);
    NEED(*Tout >= 1 && (int64_t)*Cout * *Tout <= (1 << 24), "conv1d: empty or huge output");
    INPUT(0, FX_I16, (int64_t)*Cin * *T);
    INPUT(1, FX_I8, (int64_t)*Cout * *Cin * K);
    OPTIONAL(2, FX_I64, *Cout);
    INPUT(3, FX_I32, *Cout);
    INPUT(4, FX_I32, *Cout);
    NEED(mults_ok(IN(3, int32_t), *Cout) && shifts_ok(IN(4, int32_t), *Cout), "conv1d: multipliers");
    memset(p, 0, sizeof *p);
    p->w = IN(1, int8_t);
    p->bias = OPT(2, int64_t);
    p->mult = IN(3, int32_t);
    p->shift = IN(4, int32_t);
    p->act_min = Q[7];
    p->act_max = Q[8];
    p->K = K, p->stride = st, p->pad = pad, p->dilation = dil;
    p->act = Q[9], p->leaky_m = Q[10], p->leaky_e = Q[11];
    if (Q[12] == 1) p->out_cs = 1, p->out_ts = *Cout;
    return FX_OK;
}

static int run_conv1d_s16(run *x)
{
    fx_conv1d_params p;
    int Cin, T, Cout, Tout, st = conv_common(x, &p, &Cin, &T, &Cout, &Tout, 0);
    if (st) return st;
    OUTPUT(int16_t, (int64_t)Cout * Tout);
    void *scr;
    SCRATCH(scr, conv1d_s16_buffer_size(Cin, T, Cout, &p));
    if (REF) conv1d_s16_ref(OUT(int16_t), IN(0, int16_t), &p, Cin, T, Cout);
    else conv1d_s16(OUT(int16_t), IN(0, int16_t), &p, Cin, T, Cout, scr);
    return FX_OK;
}

static int run_conv1d_s16_s32(run *x)
{
    fx_conv1d_params p;
    int Cin, T, Cout, Tout, st = conv_common(x, &p, &Cin, &T, &Cout, &Tout, 1);
    if (st) return st;
    OUTPUT(int32_t, (int64_t)Cout * Tout);
    void *scr;
    SCRATCH(scr, conv1d_s16_buffer_size(Cin, T, Cout, &p));
    if (REF) conv1d_s16_s32_ref(OUT(int32_t), IN(0, int16_t), &p, Cin, T, Cout);
    else conv1d_s16_s32(OUT(int32_t), IN(0, int16_t), &p, Cin, T, Cout, scr);
    return FX_OK;
}

/* ---- elementwise and rows ------------------------------------------------------------ */

/* [n, act, leaky_m, leaky_e]; in x (n) */
static int run_act_s16(run *x)
{
    NEED(x->np == 4 && Q[0] >= 1 && act_ok(Q[1]) && Q[2] >= 0 && shift_ok(Q[3]), "act_s16: parameters");
    INPUT(0, FX_I16, Q[0]);
    OUTPUT(int16_t, Q[0]);
    (REF ? act_s16_ref : act_s16)(OUT(int16_t), IN(0, int16_t), (size_t)Q[0], Q[1], Q[2], Q[3]);
    return FX_OK;
}

/* [C, T]; in x (C, T) */
static int run_upsample2_s16(run *x)
{
    NEED(x->np == 2 && Q[0] >= 1 && Q[1] >= 1 && (int64_t)Q[0] * Q[1] <= (1 << 23), "upsample2_s16: parameters");
    INPUT(0, FX_I16, (int64_t)Q[0] * Q[1]);
    OUTPUT(int16_t, (int64_t)Q[0] * Q[1] * 2);
    (REF ? upsample2_s16_ref : upsample2_s16)(OUT(int16_t), IN(0, int16_t), Q[0], Q[1]);
    return FX_OK;
}

/* [n, a_m, a_e, b_m, b_e, left_shift, out_m, out_e, act_min, act_max]; in a, b (n) */
static int run_add_s16(run *x)
{
    NEED(x->np == 10 && Q[0] >= 1 && s16(Q[8]) && s16(Q[9]) && Q[8] <= Q[9], "add_s16: parameters");
    NEED(Q[1] >= 0 && Q[3] >= 0 && Q[6] >= 0 && shift_ok(Q[2]) && shift_ok(Q[4]) && shift_ok(Q[7]),
         "add_s16: multipliers");
    NEED(Q[5] >= 0 && Q[5] <= 20, "add_s16: left shift");
    INPUT(0, FX_I16, Q[0]);
    INPUT(1, FX_I16, Q[0]);
    OUTPUT(int16_t, Q[0]);
    const fx_add_params p = {Q[1], Q[2], Q[3], Q[4], Q[5], Q[6], Q[7], Q[8], Q[9]};
    (REF ? add_s16_ref : add_s16)(OUT(int16_t), IN(0, int16_t), IN(1, int16_t), (size_t)Q[0], &p);
    return FX_OK;
}

/* [n, mult, shift, act_min, act_max]; in x (n) int32 */
static int run_requantize_s16(run *x)
{
    NEED(x->np == 5 && Q[0] >= 1 && Q[1] >= 0 && shift_ok(Q[2]) && s16(Q[3]) && s16(Q[4]) && Q[3] <= Q[4],
         "requantize_s16: parameters");
    INPUT(0, FX_I32, Q[0]);
    OUTPUT(int16_t, Q[0]);
    (REF ? requantize_s16_ref : requantize_s16)(OUT(int16_t), IN(0, int32_t), (size_t)Q[0], Q[1], Q[2], Q[3], Q[4]);
    return FX_OK;
}

/* [N, D, eps_q, mult, shift]; in x (N, D), gamma (D), beta (D) i64 or empty */
static int run_layernorm_s16(run *x)
{
    NEED(x->np == 5, "layernorm: parameters");
    const int N = Q[0], D = Q[1];
    NEED(N >= 1 && D >= 1 && D <= 4096 && (int64_t)N * D <= (1 << 24), "layernorm: sizes");
    NEED(Q[2] >= 0 && Q[2] <= (1 << 20) && Q[3] >= 0 && shift_ok(Q[4]), "layernorm: parameters");
    INPUT(0, FX_I16, (int64_t)N * D);
    INPUT(1, FX_I16, D);
    OPTIONAL(2, FX_I64, D);
    OUTPUT(int16_t, (int64_t)N * D);
    const fx_layernorm_params p = {IN(1, int16_t), OPT(2, int64_t), Q[2], Q[3], Q[4]};
    (REF ? layernorm_s16_ref : layernorm_s16)(OUT(int16_t), IN(0, int16_t), &p, N, D);
    return FX_OK;
}

static int silu_params_ok(const int32_t *q) { return q[0] >= 0 && shift_ok(q[1]) && q[2] >= 0 && shift_ok(q[3]); }

/* [n, t_m, t_e, y_m, y_e]; in x (n) */
static int run_silu_s16(run *x)
{
    NEED(x->np == 5 && Q[0] >= 1 && silu_params_ok(Q + 1), "silu_s16: parameters");
    INPUT(0, FX_I16, Q[0]);
    OUTPUT(int16_t, Q[0]);
    const fx_silu_params p = {Q[1], Q[2], Q[3], Q[4]};
    (REF ? silu_s16_ref : silu_s16)(OUT(int16_t), IN(0, int16_t), (size_t)Q[0], &p);
    return FX_OK;
}

/* [N, H, t_m, t_e, y_m, y_e]; in x (N, 2H) */
static int run_swiglu_s16(run *x)
{
    NEED(x->np == 6 && Q[0] >= 1 && Q[1] >= 1 && (int64_t)Q[0] * Q[1] <= (1 << 23) && silu_params_ok(Q + 2),
         "swiglu_s16: parameters");
    INPUT(0, FX_I16, (int64_t)Q[0] * Q[1] * 2);
    OUTPUT(int16_t, (int64_t)Q[0] * Q[1]);
    const fx_silu_params p = {Q[2], Q[3], Q[4], Q[5]};
    (REF ? swiglu_s16_ref : swiglu_s16)(OUT(int16_t), IN(0, int16_t), Q[0], Q[1], &p);
    return FX_OK;
}

/* ---- softmax, rotary, attention ------------------------------------------------------------ */

/* [rows, n, mult, shift]; in x (rows, n) int32 */
static int run_softmax_q15(run *x)
{
    NEED(x->np == 4 && Q[0] >= 1 && Q[1] >= 1 && Q[1] <= 65536 && (int64_t)Q[0] * Q[1] <= (1 << 24),
         "softmax_q15: sizes");
    NEED(Q[2] > 0 && shift_ok(Q[3]), "softmax_q15: multiplier");
    INPUT(0, FX_I32, (int64_t)Q[0] * Q[1]);
    OUTPUT(int16_t, (int64_t)Q[0] * Q[1]);
    (REF ? softmax_q15_ref : softmax_q15)(OUT(int16_t), IN(0, int32_t), Q[0], Q[1], Q[2], Q[3]);
    return FX_OK;
}

/* [N, heads, head_dim, R]; in x (N, heads, head_dim), cos, sin (N, R/2) */
static int run_rotary_s16(run *x)
{
    NEED(x->np == 4, "rotary_s16: parameters");
    const int N = Q[0], H = Q[1], hd = Q[2], R = Q[3];
    NEED(N >= 1 && H >= 1 && hd >= 1 && R >= 0 && R % 2 == 0 && R <= hd && (int64_t)N * H * hd <= (1 << 23),
         "rotary_s16: sizes");
    INPUT(0, FX_I16, (int64_t)N * H * hd);
    INPUT(1, FX_I16, (int64_t)N * (R / 2));
    INPUT(2, FX_I16, (int64_t)N * (R / 2));
    OUTPUT(int16_t, (int64_t)N * H * hd);
    memcpy(x->out, x->c->in[0].data, (size_t)N * (size_t)H * (size_t)hd * sizeof(int16_t));
    (REF ? rotary_s16_ref : rotary_s16)(OUT(int16_t), H * hd, IN(1, int16_t), IN(2, int16_t), N, H, hd, R);
    return FX_OK;
}

/* [N, D, heads, R, score_shift, sm_m, sm_e, av_m, av_e]; in qkv (N, 3D), cos, sin (N, R/2) */
static int run_attention_s16(run *x)
{
    NEED(x->np == 9, "attention_s16: parameters");
    const int N = Q[0], D = Q[1], H = Q[2], R = Q[3];
    NEED(N >= 1 && N <= 4096 && D >= 1 && H >= 1 && D % H == 0 && (int64_t)N * D <= (1 << 22),
         "attention_s16: sizes");
    NEED(R >= 0 && R % 2 == 0 && R <= D / H && Q[4] >= 0 && Q[4] <= 62, "attention_s16: rotary width / shift");
    NEED(Q[5] > 0 && shift_ok(Q[6]) && Q[7] >= 0 && shift_ok(Q[8]), "attention_s16: multipliers");
    INPUT(0, FX_I16, (int64_t)N * 3 * D);
    INPUT(1, FX_I16, (int64_t)N * (R / 2));
    INPUT(2, FX_I16, (int64_t)N * (R / 2));
    OUTPUT(int16_t, (int64_t)N * D);
    int16_t *qkv;
    void *scr;
    SCRATCH(qkv, (size_t)N * 3 * (size_t)D * sizeof(int16_t));
    SCRATCH(scr, attention_s16_buffer_size(N, D, H));
    memcpy(qkv, x->c->in[0].data, (size_t)N * 3 * (size_t)D * sizeof(int16_t));
    const fx_attention_params p = {IN(1, int16_t), IN(2, int16_t), H, R, Q[4], Q[5], Q[6], Q[7], Q[8]};
    (REF ? attention_s16_ref : attention_s16)(OUT(int16_t), qkv, &p, N, D, scr);
    return FX_OK;
}

/* ---- the editing backward's block-floating kernels (outputs: the mantissas, then the exponent) ---- */

static int exp_ok(int64_t e) { return e >= -4096 && e <= 4096; }

/* [n, e]; in g (n) */
static int run_bf_renorm_s32(run *x)
{
    NEED(x->np == 2 && Q[0] >= 1 && exp_ok(Q[1]), "bf_renorm_s32: parameters");
    INPUT(0, FX_I32, Q[0]);
    OUTPUT(int32_t, (int64_t)Q[0] + 1);
    int e = Q[1];
    memcpy(x->out, x->c->in[0].data, (size_t)Q[0] * sizeof(int32_t));
    (REF ? bf_renorm_s32_ref : bf_renorm_s32)(OUT(int32_t), (size_t)Q[0], &e);
    OUT(int32_t)[Q[0]] = e;
    return FX_OK;
}

/* [C, T, e, per_ch1, per_ch2, extra_e]; in g (C, T), m1, x1 (C or 1), m2, x2 (C or 1, or empty) */
static int run_bf_scale_rows_s32(run *x)
{
    NEED(x->np == 6, "bf_scale_rows_s32: parameters");
    const int C = Q[0], T = Q[1];
    NEED(C >= 1 && T >= 1 && (int64_t)C * T <= (1 << 22) && exp_ok(Q[2]) && (Q[3] == 0 || Q[3] == 1) &&
             (Q[4] == 0 || Q[4] == 1) && Q[5] >= -64 && Q[5] <= 64,
         "bf_scale_rows_s32: parameters");
    const int n1 = Q[3] ? C : 1, n2 = Q[4] ? C : 1;
    INPUT(0, FX_I32, (int64_t)C * T);
    INPUT(1, FX_I32, n1);
    INPUT(2, FX_I32, n1);
    OPTIONAL(3, FX_I32, n2);
    OPTIONAL(4, FX_I32, n2);
    NEED((x->c->in[3].n == 0) == (x->c->in[4].n == 0), "bf_scale_rows_s32: m2 and x2 both or neither");
    NEED(mults_ok(IN(1, int32_t), n1) && shifts_ok(IN(2, int32_t), n1), "bf_scale_rows_s32: multipliers");
    NEED(!x->c->in[3].n || (mults_ok(IN(3, int32_t), n2) && shifts_ok(IN(4, int32_t), n2)),
         "bf_scale_rows_s32: multipliers");
    OUTPUT(int32_t, (int64_t)C * T + 1);
    const fx_chmul cm = {IN(1, int32_t), IN(2, int32_t), OPT(3, int32_t), OPT(4, int32_t), Q[3], Q[4], Q[5]};
    int e = Q[2];
    (REF ? bf_scale_rows_s32_ref : bf_scale_rows_s32)(OUT(int32_t), IN(0, int32_t), C, T, &cm, &e);
    OUT(int32_t)[(size_t)C * (size_t)T] = e;
    return FX_OK;
}

/* [Cin, T, Cout, K, pad, dilation, e]; in u (Cout, Tout), w (Cout, Cin, K) */
static int run_bf_conv1d_backward_s32(run *x)
{
    NEED(x->np == 7, "bf_conv1d_backward_s32: parameters");
    const int Cin = Q[0], T = Q[1], Cout = Q[2], K = Q[3], pad = Q[4], dil = Q[5];
    NEED(Cin >= 1 && T >= 1 && Cout >= 1 && K >= 1 && pad >= 0 && dil >= 1 && pad <= 4096 && dil <= 4096 &&
             K <= 4096 && (int64_t)Cout * K < (1 << 24) && (int64_t)Cout * Cin * K <= (1 << 24) &&
             (int64_t)Cin * T <= (1 << 22) && exp_ok(Q[6]),
         "bf_conv1d_backward_s32: sizes");
    const int Tout = fx_conv1d_out_len(T, K, 1, pad, dil);
    NEED(Tout >= 1 && (int64_t)Cout * Tout <= (1 << 22), "bf_conv1d_backward_s32: empty output");
    INPUT(0, FX_I32, (int64_t)Cout * Tout);
    INPUT(1, FX_I8, (int64_t)Cout * Cin * K);
    OUTPUT(int32_t, (int64_t)Cin * T + 1);
    fx_conv1d_params p;
    memset(&p, 0, sizeof p);
    p.w = IN(1, int8_t);
    p.K = K, p.stride = 1, p.pad = pad, p.dilation = dil;
    void *scr;
    SCRATCH(scr, bf_conv1d_backward_s32_buffer_size(T));
    int e = Q[6];
    (REF ? bf_conv1d_backward_s32_ref : bf_conv1d_backward_s32)(OUT(int32_t), IN(0, int32_t), &p, Cin, T, Cout, &e,
                                                                scr);
    OUT(int32_t)[(size_t)Cin * (size_t)T] = e;
    return FX_OK;
}

/* [n, act, leaky_m, leaky_e, at]; in g (n), mask (n) int8 0/1 (packed here at bit offset at) */
static int run_bf_act_backward_s32(run *x)
{
    NEED(x->np == 5 && Q[0] >= 1 && Q[0] <= (1 << 22) && act_ok(Q[1]) && Q[1] != FX_ACT_NONE && Q[2] >= 0 &&
             shift_ok(Q[3]) && Q[4] >= 0 && Q[4] < 8,
         "bf_act_backward_s32: parameters");
    const size_t n = (size_t)Q[0], at = (size_t)Q[4];
    INPUT(0, FX_I32, Q[0]);
    INPUT(1, FX_I8, Q[0]);
    OUTPUT(int32_t, Q[0]);
    uint8_t *mask;
    SCRATCH(mask, (n + at + 7) / 8);
    memset(mask, 0, (n + at + 7) / 8);
    for (size_t i = 0; i < n; i++) {
        const int8_t b = IN(1, int8_t)[i];
        NEED(b == 0 || b == 1, "bf_act_backward_s32: mask values must be 0 or 1");
        if (b) mask[(at + i) >> 3] = (uint8_t)(mask[(at + i) >> 3] | (1u << ((at + i) & 7)));
    }
    memcpy(x->out, x->c->in[0].data, n * sizeof(int32_t));
    (REF ? bf_act_backward_s32_ref : bf_act_backward_s32)(OUT(int32_t), n, Q[1], Q[2], Q[3], mask, at);
    return FX_OK;
}

/* [n, ea, eb]; in a, b (n) */
static int run_bf_add_s32(run *x)
{
    NEED(x->np == 3 && Q[0] >= 1 && exp_ok(Q[1]) && exp_ok(Q[2]), "bf_add_s32: parameters");
    INPUT(0, FX_I32, Q[0]);
    INPUT(1, FX_I32, Q[0]);
    OUTPUT(int32_t, (int64_t)Q[0] + 1);
    memcpy(x->out, x->c->in[0].data, (size_t)Q[0] * sizeof(int32_t));
    int e = Q[1];
    (REF ? bf_add_s32_ref : bf_add_s32)(OUT(int32_t), &e, IN(1, int32_t), Q[2], (size_t)Q[0]);
    OUT(int32_t)[Q[0]] = e;
    return FX_OK;
}

/* [C, T]; in g (C, 2T) */
static int run_bf_upsample2_backward_s32(run *x)
{
    NEED(x->np == 2 && Q[0] >= 1 && Q[1] >= 1 && (int64_t)Q[0] * Q[1] <= (1 << 22),
         "bf_upsample2_backward_s32: parameters");
    INPUT(0, FX_I32, (int64_t)Q[0] * Q[1] * 2);
    OUTPUT(int32_t, (int64_t)Q[0] * Q[1]);
    (REF ? bf_upsample2_backward_s32_ref : bf_upsample2_backward_s32)(OUT(int32_t), IN(0, int32_t), Q[0], Q[1]);
    return FX_OK;
}

/* ---- math, tables, sampler (one implementation each) ------------------------------------------------ */

static int run_fourier_q15(run *x)
{
    NEED(x->np == 2 && Q[0] >= 1 && Q[0] <= 65536 && Q[1] >= 0 && Q[1] <= 999, "fourier_q15: parameters");
    INPUT(0, FX_I32, Q[0]);
    OUTPUT(int16_t, (int64_t)2 * Q[0]);
    fourier_q15(OUT(int16_t), Q[1], IN(0, int32_t), Q[0]);
    return FX_OK;
}

static int run_rotary_tables_q15(run *x)
{
    NEED(x->np == 2 && Q[0] >= 1 && Q[1] >= 2 && Q[1] % 2 == 0 && (int64_t)Q[0] * Q[1] <= (1 << 22),
         "rotary_tables_q15: parameters");
    const int32_t half = (int32_t)((int64_t)Q[0] * (Q[1] / 2));
    INPUT(0, FX_I32, Q[1] / 2);
    OUTPUT(int16_t, (int64_t)2 * half);
    rotary_tables_q15(OUT(int16_t), OUT(int16_t) + half, (const uint32_t *)x->c->in[0].data, Q[0], Q[1]);
    return FX_OK;
}

static int run_sincos_q15(run *x)
{
    NEED(x->np == 1 && Q[0] >= 1 && Q[0] <= (1 << 22), "sincos_q15: parameters");
    INPUT(0, FX_I32, Q[0]);
    OUTPUT(int16_t, (int64_t)2 * Q[0]);
    for (int32_t i = 0; i < Q[0]; i++) {
        const uint32_t ph = (uint32_t)IN(0, int32_t)[i];
        OUT(int16_t)[i] = fx_sin_q15(ph);
        OUT(int16_t)[Q[0] + i] = fx_cos_q15(ph);
    }
    return FX_OK;
}

static int run_isqrt32(run *x)
{
    NEED(x->np == 1 && Q[0] >= 1, "isqrt32: parameters");
    INPUT(0, FX_I64, Q[0]);
    OUTPUT(int32_t, Q[0]);
    for (int32_t i = 0; i < Q[0]; i++) {
        const int64_t v = IN(0, int64_t)[i];
        NEED(v >= 0 && v <= (int64_t)UINT32_MAX, "isqrt32: input out of range");
        OUT(int32_t)[i] = fx_isqrt32((uint32_t)v);
    }
    return FX_OK;
}

static int run_isqrt64(run *x)
{
    NEED(x->np == 1 && Q[0] >= 1, "isqrt64: parameters");
    INPUT(0, FX_I64, Q[0]);
    OUTPUT(int64_t, Q[0]);
    for (int32_t i = 0; i < Q[0]; i++) OUT(int64_t)[i] = fx_isqrt64((uint64_t)IN(0, int64_t)[i]);
    return FX_OK;
}

static int run_inv_sqrt_q31(run *x)
{
    NEED(x->np == 1 && Q[0] >= 1, "inv_sqrt_q31: parameters");
    INPUT(0, FX_I64, Q[0]);
    OUTPUT(int32_t, (int64_t)2 * Q[0]);
    for (int32_t i = 0; i < Q[0]; i++) {
        const int64_t v = IN(0, int64_t)[i];
        NEED(v >= 1, "inv_sqrt_q31: input must be >= 1");
        int32_t m;
        OUT(int32_t)[Q[0] + i] = fx_inv_sqrt_q31((uint64_t)v, &m);
        OUT(int32_t)[i] = m;
    }
    return FX_OK;
}

static int run_exp2_neg_q30(run *x)
{
    NEED(x->np == 1 && Q[0] >= 1, "exp2_neg_q30: parameters");
    INPUT(0, FX_I32, Q[0]);
    OUTPUT(int32_t, Q[0]);
    for (int32_t i = 0; i < Q[0]; i++) {
        const int32_t f = IN(0, int32_t)[i];
        NEED(f >= 0 && f < 65536, "exp2_neg_q30: input out of range");
        OUT(int32_t)[i] = fx_exp2_neg_q30(f);
    }
    return FX_OK;
}

static int run_exp2_q16(run *x)
{
    NEED(x->np == 1 && Q[0] >= 1, "exp2_q16: parameters");
    INPUT(0, FX_I32, Q[0]);
    OUTPUT(int32_t, Q[0]);
    for (int32_t i = 0; i < Q[0]; i++) OUT(int32_t)[i] = fx_exp2_q16(IN(0, int32_t)[i]);
    return FX_OK;
}

static int run_vae_sample_q16(run *x)
{
    NEED(x->np == 1 && Q[0] >= 1, "vae_sample_q16: parameters");
    INPUT(0, FX_I32, Q[0]);
    INPUT(1, FX_I32, Q[0]);
    INPUT(2, FX_I32, Q[0]);
    OUTPUT(int32_t, Q[0]);
    vae_sample_q16(OUT(int32_t), IN(0, int32_t), IN(1, int32_t), IN(2, int32_t), (size_t)Q[0]);
    return FX_OK;
}

static int run_table_exp2(run *x)
{
    NEED(x->np == 0, "table_exp2: no parameters");
    OUTPUT(int32_t, 65);
    memcpy(x->out, fx_exp2_table, sizeof fx_exp2_table);
    return FX_OK;
}

static int run_table_sin(run *x)
{
    NEED(x->np == 0, "table_sin: no parameters");
    OUTPUT(int16_t, 257);
    memcpy(x->out, fx_sin_table, sizeof fx_sin_table);
    return FX_OK;
}

/* srdhm (a, b), rdbpot (x, e), mbqm (x, m, e), mbqm64 (x int64, m, e): elementwise, int32 out */
static int run_requant_primitive(run *x, int kind)
{
    NEED(x->np == 1 && Q[0] >= 1, "requant primitive: parameters");
    const int32_t n = Q[0];
    INPUT(0, kind == 3 ? FX_I64 : FX_I32, n);
    INPUT(1, FX_I32, n);
    if (kind >= 2) INPUT(2, FX_I32, n);
    OUTPUT(int32_t, n);
    int32_t *o = OUT(int32_t);
    for (int32_t i = 0; i < n; i++) {
        const int32_t b = IN(1, int32_t)[i];
        if (kind == 0) {
            o[i] = srdhm(IN(0, int32_t)[i], b);
        } else if (kind == 1) {
            NEED(b >= 0 && b <= 31, "rdbpot: exponent out of range");
            o[i] = rdbpot(IN(0, int32_t)[i], b);
        } else {
            const int32_t e = IN(2, int32_t)[i];
            NEED(b >= 0 && shift_ok(e), "mbqm: multiplier out of range");
            o[i] = kind == 3 ? mbqm64(IN(0, int64_t)[i], b, e) : mbqm(IN(0, int32_t)[i], b, e);
        }
    }
    return FX_OK;
}
static int run_srdhm(run *x) { return run_requant_primitive(x, 0); }
static int run_rdbpot(run *x) { return run_requant_primitive(x, 1); }
static int run_mbqm(run *x) { return run_requant_primitive(x, 2); }
static int run_mbqm64(run *x) { return run_requant_primitive(x, 3); }

static int run_cfg_q16(run *x)
{
    NEED(x->np == 2 && Q[0] >= 1, "cfg_q16: parameters");
    INPUT(0, FX_I32, Q[0]);
    INPUT(1, FX_I32, Q[0]);
    OUTPUT(int32_t, Q[0]);
    cfg_q16(OUT(int32_t), IN(0, int32_t), IN(1, int32_t), (size_t)Q[0], Q[1]);
    return FX_OK;
}

static int run_axpby_q30(run *x)
{
    NEED(x->np == 3 && Q[0] >= 1, "axpby_q30: parameters");
    INPUT(0, FX_I32, Q[0]);
    INPUT(1, FX_I32, Q[0]);
    OUTPUT(int32_t, Q[0]);
    axpby_q30(OUT(int32_t), Q[1], IN(0, int32_t), Q[2], IN(1, int32_t), (size_t)Q[0]);
    return FX_OK;
}

static int run_ddim_step_q16(run *x)
{
    NEED(x->np == 5 && Q[0] >= 1, "ddim_step_q16: parameters");
    INPUT(0, FX_I32, Q[0]);
    INPUT(1, FX_I32, Q[0]);
    OUTPUT(int32_t, (int64_t)2 * Q[0]);
    ddim_step_q16(OUT(int32_t), OUT(int32_t) + Q[0], IN(0, int32_t), IN(1, int32_t), (size_t)Q[0], Q[1], Q[2], Q[3],
                  Q[4]);
    return FX_OK;
}

/* ---- the table ---------------------------------------------------------------------------------------- */

static const struct {
    const char *kernel;
    int (*run)(run *x);
} kernels[] = {
    {"linear_s16", run_linear_s16},
    {"linear_s16_s32", run_linear_s16_s32},
    {"conv1d_s16", run_conv1d_s16},
    {"conv1d_s16_s32", run_conv1d_s16_s32},
    {"act_s16", run_act_s16},
    {"upsample2_s16", run_upsample2_s16},
    {"add_s16", run_add_s16},
    {"requantize_s16", run_requantize_s16},
    {"layernorm_s16", run_layernorm_s16},
    {"silu_s16", run_silu_s16},
    {"gru_step_s16", run_gru_step_s16},
    {"swiglu_s16", run_swiglu_s16},
    {"softmax_q15", run_softmax_q15},
    {"rotary_s16", run_rotary_s16},
    {"attention_s16", run_attention_s16},
    {"bf_renorm_s32", run_bf_renorm_s32},
    {"bf_scale_rows_s32", run_bf_scale_rows_s32},
    {"bf_conv1d_backward_s32", run_bf_conv1d_backward_s32},
    {"bf_act_backward_s32", run_bf_act_backward_s32},
    {"bf_add_s32", run_bf_add_s32},
    {"bf_upsample2_backward_s32", run_bf_upsample2_backward_s32},
    {"fourier_q15", run_fourier_q15},
    {"rotary_tables_q15", run_rotary_tables_q15},
    {"sincos_q15", run_sincos_q15},
    {"isqrt32", run_isqrt32},
    {"isqrt64", run_isqrt64},
    {"inv_sqrt_q31", run_inv_sqrt_q31},
    {"exp2_neg_q30", run_exp2_neg_q30},
    {"exp2_q16", run_exp2_q16},
    {"vae_sample_q16", run_vae_sample_q16},
    {"table_exp2", run_table_exp2},
    {"table_sin", run_table_sin},
    {"srdhm", run_srdhm},
    {"rdbpot", run_rdbpot},
    {"mbqm", run_mbqm},
    {"mbqm64", run_mbqm64},
    {"cfg_q16", run_cfg_q16},
    {"axpby_q30", run_axpby_q30},
    {"ddim_step_q16", run_ddim_step_q16},
};

int fx_vector_n_kernels(void) { return (int)(sizeof kernels / sizeof *kernels); }
const char *fx_vector_kernel(int i) { return i >= 0 && i < fx_vector_n_kernels() ? kernels[i].kernel : NULL; }

int fx_vector_run(const fx_case *c, int variant, void *work, size_t work_bytes, fx_result *r)
{
    run x;
    memset(&x, 0, sizeof x);
    x.c = c;
    x.variant = variant;
    x.base = (uint8_t *)work;
    x.cap = work_bytes;
    x.r = r;
    r->n_out = 0;
    r->index = -1;
    r->got = r->want = 0;
    r->hash = 0;
    r->why = "";
    if (c->params.dtype != FX_I32 || c->params.n < 2) {
        r->why = "params: not an int32 array of at least 2";
        return FX_BAD;
    }
    const int32_t *p = (const int32_t *)c->params.data;
    if (p[0] != MOLA_FIXED_VECTOR_VERSION) {
        r->why = "params[0]: unknown vector format version";
        return FX_BAD;
    }
    if (p[1] != MOLA_FIXED_ROUNDING_ID) {
        r->why = "params[1]: vector made with another rounding mode";
        return FX_BAD;
    }
    x.np = c->params.n - 2;
    x.q = p + 2; // the kernel's parameters
    for (int i = 0; i < c->n_in; i++)
        if (c->in[i].n < 0 || c->in[i].dtype < FX_I8 || c->in[i].dtype > FX_I64) {
            r->why = "bad input array";
            return FX_BAD;
        }
    int k = 0;
    while (k < fx_vector_n_kernels() && strcmp(kernels[k].kernel, c->kernel)) k++;
    if (k == fx_vector_n_kernels()) {
        r->why = "unknown kernel";
        return FX_UNKNOWN;
    }
    const int st = kernels[k].run(&x);
    if (st == FX_NOWORK) r->why = "work buffer too small";
    if (st != FX_OK) return st;

    // compare, integer by integer
    const fx_array got = {c->out.dtype, c->out.n, x.out};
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
}
