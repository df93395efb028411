/* edit.c — the control loss of editing and its gradient in integers (the
 * twin of ref/infer/edit.c:mola_edit_loss_grad; doc/model.md "Editing",
 * appendix B, Algorithm 1; doc/fixed-point.md "Editing in integers").
 *
 * Forward (bit-exact with fxq_vae_decode + fxq_denormalize +
 * fxq_recover_from_ric on the frames and channels it computes):
 *   x0  = mbqm(z0_q16, dec_in)                       s16 (Z, L)
 *   the decoder's ops on s16, keeping one bit per activation input
 *   (x > 0): the only non-linearity of the decoder, so the only thing
 *   the backward needs besides the weights
 *   motion = last conv, only its first NR = 4 + 3 (J - 1) channels (the
 *   root and ric positions: the only features recover_from_ric reads) and
 *   the first N frames                               s16 (N, NR)
 *   feats  = motion * S_out[c] * std + mean          Q16 (per frame, on the fly)
 *   joints = recover_from_ric(feats)                 Q16 metres (per frame)
 *   loss   = sum_{n,j} || (J - y) (.) m ||_2         Q16 metres, int64
 * Backward:
 *   dL/dJ = r / ||r||      a unit vector, Q30 (0 where r = 0, as torch.norm)
 *   recover_from_ric backward: the reverse sweep of ref/infer/motion.c (running
 *   sums of the root and the yaw), int64 Q30 gradients, the yaw's sin/cos
 *   from the forward's Q15 tables
 *   dL/dnorm = dL/dfeat * std                         int64 Q30
 *   the decoder backward in block floating point: every gradient tensor is
 *   int32 mantissas g (|g| < 2^28) and one exponent e (real = g 2^e), in
 *   the units of the quantised activation (dL/dx_q, x = x_q S_x), so a conv
 *   y_q = M[o] (sum w_q x_q + b) has dL/dx_q = sum_o M[o] w_q dL/dy_q:
 *   the forward's int8 weights and multipliers, nothing else.  Exponents
 *   come from the integer data alone (deterministic, bit-exact): before a
 *   per-channel scaling the mantissas are renormalised to [2^27, 2^28);
 *   after a transposed conv the int64 sums are shifted by the a-priori
 *   bound max_i sum_{o,k} |w[o,i,k]| * max|u| (one pass, no overflow).
 *   dL/dz0 = dL/dx0_q * M_in, written as Q16 of dL/dz0 (saturating).
 * No allocation, no floating point, C99. */
#include <string.h>

#include "edit.h"
#include "fixed_kernels.h"
#include "model.h"
#include "motion_frame.h"
#include "requant.h"

#define EDIT_MAX_J 32                    /* joints a control may have (T2M 22, KIT 21) */
#define EDIT_MAX_NR (4 + 3 * (EDIT_MAX_J - 1))

/* ---- small integer helpers ------------------------------------------------ */

static size_t up16(size_t n) { return (n + 15) / 16 * 16; }

/* round(x * a / 2^sh), ties toward +inf, 1 <= sh <= 32, saturated to int64;
 * x any int64 (split in 32-bit halves: no 128-bit type needed). */
static int64_t mul_shr(int64_t x, int32_t a, int sh)
{
    const int64_t xh = floor_shr_s64(x, 32);
    const int64_t xl = (int64_t)((uint64_t)x & 0xffffffffu); /* x = xh 2^32 + xl */
    const int64_t hi = sat_shl_s64(xh * a, 32 - sh);         /* |xh a| < 2^62 */
    const int64_t lo = floor_shr_s64(xl * a + ((int64_t)1 << (sh - 1)), sh); /* |xl a| < 2^63 - 2^32 */
    return sat_add_s64(hi, lo);
}

/* The s16 decoder output of channel c as Q16 of the normalised real value:
 * round(q * scale_m * 2^(scale_e - 31 + 16)). */
static int32_t out_q16(int16_t q, int32_t sm, int32_t se) { return sat_s32(shift_s64((int64_t)q * sm, (int)se - 15)); }

/* Record the mask bit (x > 0) of every input of an activation at bit offset `at`, from
 * its output y (n): ReLU and LeakyReLU keep the sign (a negative x gives y <= 0), so
 * y > 0 exactly when x > 0. */
static void record_mask(const int16_t *y, size_t n, uint8_t *mask, size_t at)
{
    for (size_t i = 0; i < n; i++) {
        const size_t b = at + i;
        if (y[i] > 0)
            mask[b >> 3] = (uint8_t)(mask[b >> 3] | (1u << (b & 7)));
        else
            mask[b >> 3] = (uint8_t)(mask[b >> 3] & ~(1u << (b & 7)));
    }
}

/* ---- recover_from_ric, forward per frame and backward (the forward's
 * per-frame steps are fixed/motion.c's, from fixed/motion_frame.h; the
 * backward is ref/infer/motion.c's sweep) --------- */

typedef struct {
    const fxq_model *m;
    int L, N, T, NR, J, W; /* W: the largest channel count of a work buffer */
    size_t work;           /* int32 elements of one work buffer */
    uint8_t *mask;
    int64_t *mot;          /* (N, NR): the s16 decoder output, then dL/dnorm Q30 */
    int32_t *ang, *rx, *rz; /* (N) the yaw a_t and the root x, z of every frame, Q16 */
    int32_t *w0, *w1, *w2; /* work buffers */
    void *scratch;         /* the kernels' scratch: conv1d_s16's, bf_conv1d_backward_s32's */
    size_t mo[MOLA_MAX_OPS], mo2[MOLA_MAX_OPS];
    int Ts[MOLA_MAX_OPS];  /* T at the input of dec op i */
} edit_ws;

static size_t mask_bits(const fxq_model *m, int L, size_t *work)
{
    const mola_config *c = &m->cfg;
    size_t bits = 0, w = (size_t)c->latent_dim * (size_t)L;
    int C = c->latent_dim, T = L;
    for (int i = 0; i < m->n_dec; i++) {
        const mola_op *o = &m->dec[i].op;
        if (o->kind == MOLA_OP_CONV1D) {
            T = fx_conv1d_out_len(T, o->kernel, o->stride, o->pad, o->dilation);
            C = o->out_ch;
        } else if (o->kind == MOLA_OP_UPSAMPLE) {
            T *= 2;
        } else if (o->kind == MOLA_OP_ACT) {
            bits += (size_t)C * (size_t)T;
        } else if (o->kind == MOLA_OP_RESBLOCK) {
            bits += 2 * (size_t)C * (size_t)T;
        }
        if ((size_t)C * (size_t)T > w) w = (size_t)C * (size_t)T;
    }
    const int NR = 4 + 3 * (c->n_joints - 1);
    if ((size_t)NR * (size_t)T > w) w = (size_t)NR * (size_t)T;
    *work = w;
    return bits;
}

/* The largest scratch the decoder's convs (forward conv1d_s16, backward
 * bf_conv1d_backward_s32 on T frames) ask for. */
static size_t scratch_bytes(const fxq_model *m, int L)
{
    const mola_config *c = &m->cfg;
    int C = c->latent_dim, T = L;
    size_t s = 0, v;
    for (int i = 0; i < m->n_dec; i++) {
        const mola_op *o = &m->dec[i].op;
        const fxq_layer *l = &m->dec[i];
        if (o->kind == MOLA_OP_CONV1D) {
            const fx_conv1d_params p = fxq_conv_params(&l->conv, o->kernel, 1, o->pad, o->dilation, NULL);
            v = conv1d_s16_buffer_size(o->in_ch, T, o->out_ch, &p);
            if (v > s) s = v;
            C = o->out_ch;
            T = fx_conv1d_out_len(T, o->kernel, 1, o->pad, o->dilation);
        } else if (o->kind == MOLA_OP_RESBLOCK) {
            const fx_conv1d_params p1 = fxq_conv_params(&l->conv, 3, 1, o->pad, o->dilation, NULL);
            const fx_conv1d_params p2 = fxq_conv_params(&l->conv2, 1, 1, 0, 1, NULL);
            v = conv1d_s16_buffer_size(C, T, C, &p1);
            if (v > s) s = v;
            v = conv1d_s16_buffer_size(C, T, C, &p2);
            if (v > s) s = v;
        } else if (o->kind == MOLA_OP_UPSAMPLE) {
            T *= 2;
        }
    }
    const mola_op *o = &m->dec_out.l.op;
    const fx_conv1d_params p = fxq_conv_params(&m->dec_out.l.conv, o->kernel, 1, o->pad, o->dilation, NULL);
    v = conv1d_s16_buffer_size(C, T, 4 + 3 * (c->n_joints - 1), &p);
    if (v > s) s = v;
    v = bf_conv1d_backward_s32_buffer_size(T); /* T: the largest (the output's) frame count */
    return v > s ? v : s;
}

static int sizes_ok(const fxq_model *m, int L, int N)
{
    const mola_config *c = &m->cfg;
    const int f = mola_latent_factor(c);
    if (L < 1 || L > 4096 / f || N < 1 || N > L * f) return 0;
    if (c->n_joints < 2 || c->n_joints > EDIT_MAX_J || c->n_feats < 4 + 3 * (c->n_joints - 1)) return 0;
    if (m->n_dec < 1 || m->n_dec > MOLA_MAX_OPS) return 0;
    for (int i = 0; i < m->n_dec; i++) {
        const mola_op *o = &m->dec[i].op;
        if (o->kind == MOLA_OP_CONV1D && o->stride != 1) return 0;
    }
    return m->dec_out.l.op.stride == 1;
}

size_t fxq_edit_grad_arena_size(const fxq_model *m, int L, int N)
{
    if (!sizes_ok(m, L, N)) return 0;
    size_t work;
    const size_t bits = mask_bits(m, L, &work);
    const int NR = 4 + 3 * (m->cfg.n_joints - 1);
    return up16((bits + 7) / 8) + up16(sizeof(int64_t) * (size_t)N * (size_t)NR) + 3 * up16(sizeof(int32_t) * (size_t)N) +
           3 * up16(sizeof(int32_t) * work) + up16(scratch_bytes(m, L));
}

static void carve(edit_ws *w, const fxq_model *m, int L, int N, void *arena)
{
    uint8_t *p = arena;
    const size_t bits = mask_bits(m, L, &w->work);
    w->m = m;
    w->L = L;
    w->N = N;
    w->T = L * mola_latent_factor(&m->cfg);
    w->J = m->cfg.n_joints;
    w->NR = 4 + 3 * (w->J - 1);
    w->mask = p;
    p += up16((bits + 7) / 8);
    w->mot = (int64_t *)(void *)p;
    p += up16(sizeof(int64_t) * (size_t)N * (size_t)w->NR);
    w->ang = (int32_t *)(void *)p;
    p += up16(sizeof(int32_t) * (size_t)N);
    w->rx = (int32_t *)(void *)p;
    p += up16(sizeof(int32_t) * (size_t)N);
    w->rz = (int32_t *)(void *)p;
    p += up16(sizeof(int32_t) * (size_t)N);
    w->w0 = (int32_t *)(void *)p;
    p += up16(sizeof(int32_t) * w->work);
    w->w1 = (int32_t *)(void *)p;
    p += up16(sizeof(int32_t) * w->work);
    w->w2 = (int32_t *)(void *)p;
    p += up16(sizeof(int32_t) * w->work);
    w->scratch = p;
}

static void swap16(int16_t **a, int16_t **b)
{
    int16_t *t = *a;
    *a = *b;
    *b = t;
}

/* Decoder forward on s16 with masks (fixed/vae.c's run_layers with the same kernels, the
 * ACT after a conv fused on its output as there); mot (N, NR) receives the first NR
 * channels of the first N output frames (as int64 holding the s16 value). */
static void decoder_forward(edit_ws *w, const int32_t *z0_q16)
{
    const fxq_model *m = w->m;
    int16_t *cur = (int16_t *)(void *)w->w0, *t1 = (int16_t *)(void *)w->w1, *t2 = (int16_t *)(void *)w->w2;
    int C = m->cfg.latent_dim, T = w->L;
    size_t bit = 0;
    requantize_s16(cur, z0_q16, (size_t)C * (size_t)T, m->dec_in_m, m->dec_in_e, -32768, 32767);
    for (int i = 0; i < m->n_dec; i++) {
        const fxq_layer *l = &m->dec[i];
        const mola_op *o = &l->op;
        const size_t nel = (size_t)C * (size_t)T;
        w->Ts[i] = T;
        switch (o->kind) {
        case MOLA_OP_CONV1D: {
            const fxq_act *a = fxq_fused_act(m->dec, m->n_dec, i);
            const fx_conv1d_params p = fxq_conv_params(&l->conv, o->kernel, 1, o->pad, o->dilation, a);
            conv1d_s16(t1, cur, &p, o->in_ch, T, o->out_ch, w->scratch); /* t1 (out_ch, To) */
            swap16(&cur, &t1);
            C = o->out_ch;
            T = fx_conv1d_out_len(T, o->kernel, 1, o->pad, o->dilation);
            if (a) { /* the ACT op i + 1 ran fused: its mask from the output */
                i++;
                w->Ts[i] = T;
                w->mo[i] = bit;
                record_mask(cur, (size_t)C * (size_t)T, w->mask, bit);
                bit += (size_t)C * (size_t)T;
            }
            break;
        }
        case MOLA_OP_ACT:
            w->mo[i] = bit;
            act_s16(cur, cur, nel, fxq_act_kind(&l->act), l->act.m_neg, l->act.e_neg);
            record_mask(cur, nel, w->mask, bit);
            bit += nel;
            break;
        case MOLA_OP_RESBLOCK: {
            /* y = x + conv2(act2(conv1(act(x)))) as fixed/vae.c */
            const fx_conv1d_params p1 = fxq_conv_params(&l->conv, 3, 1, o->pad, o->dilation, &l->act2);
            const fx_conv1d_params p2 = fxq_conv_params(&l->conv2, 1, 1, 0, 1, NULL);
            const fx_add_params pa = {l->add.a_m, l->add.a_e, l->add.b_m, l->add.b_e, 15, l->add.out_m,
                                      l->add.out_e, -32768, 32767};
            w->mo[i] = bit;
            act_s16(t1, cur, nel, fxq_act_kind(&l->act), l->act.m_neg, l->act.e_neg); /* t1 (C, T) */
            record_mask(t1, nel, w->mask, bit);
            bit += nel;
            conv1d_s16(t2, t1, &p1, C, T, C, w->scratch); /* t2 (C, T) = act2(conv1(t1)) */
            w->mo2[i] = bit;
            record_mask(t2, nel, w->mask, bit);
            bit += nel;
            conv1d_s16(t1, t2, &p2, C, T, C, w->scratch); /* t1 (C, T) */
            add_s16(cur, cur, t1, nel, &pa);
            break;
        }
        case MOLA_OP_UPSAMPLE:
            upsample2_s16(t1, cur, C, T); /* t1 (C, 2T) */
            swap16(&cur, &t1);
            T *= 2;
            break;
        case MOLA_OP_SANCONV:
            break;
        }
    }
    /* the last conv, channels [0, NR): t1 (NR, T) */
    const fxq_layer *l = &m->dec_out.l;
    const mola_op *o = &l->op;
    const fx_conv1d_params p = fxq_conv_params(&l->conv, o->kernel, 1, o->pad, o->dilation, NULL);
    conv1d_s16(t1, cur, &p, C, T, w->NR, w->scratch);
    for (int t = 0; t < w->N; t++)
        for (int ch = 0; ch < w->NR; ch++) w->mot[(size_t)t * (size_t)w->NR + (size_t)ch] = t1[(size_t)ch * (size_t)T + (size_t)t];
}

/* feats row f (NR) Q16 of frame t from the s16 decoder output in mot. */
static void feats_row(int32_t *f, const edit_ws *w, int t)
{
    const fxq_model *m = w->m;
    for (int i = 0; i < w->NR; i++) {
        const int32_t nq = out_q16((int16_t)w->mot[(size_t)t * (size_t)w->NR + (size_t)i], m->dec_out.scale_m[i], m->dec_out.scale_e[i]);
        f[i] = sat_s32(rdbpot64((int64_t)nq * m->std_q16[i], 16) + m->mean_q16[i]);
    }
}

/* The masked residual of one (frame, joint) entry: its norm (Q16, rounded)
 * and, when d is not NULL, the unit vector r / ||r|| in Q30 (0 at r = 0). */
static int64_t entry_norm(int64_t *d, const int32_t *p, const int32_t *y)
{
    int64_t r[3];
    uint64_t n2 = 0;
    for (int k = 0; k < 3; k++) {
        int64_t v = y[k] != 0 ? (int64_t)p[k] - y[k] : 0;
        if (v > ((int64_t)1 << 30)) v = (int64_t)1 << 30; /* 16384 m: saturate, n2 < 2^62 */
        if (v < -((int64_t)1 << 30)) v = -((int64_t)1 << 30);
        r[k] = v;
        n2 += (uint64_t)(v * v);
    }
    if (d) d[0] = d[1] = d[2] = 0;
    if (!n2) return 0;
    int k = 0; /* n2 4^k in [2^60, 2^62): s = sqrt(n2) 2^k in [2^30, 2^31) */
    while (n2 < ((uint64_t)1 << 60)) {
        n2 <<= 2;
        k++;
    }
    const int64_t s = (int64_t)fx_isqrt64(n2);
    if (d)
        for (int i = 0; i < 3; i++) {
            const int64_t num = (r[i] * ((int64_t)1 << k)) * ((int64_t)1 << 30); /* |r 2^k| <= s < 2^31 */
            d[i] = (num >= 0 ? num + s / 2 : num - s / 2) / s;
        }
    return k ? rdbpot64(s, k) : s;
}

/* Forward sweep of recover_from_ric and the loss (Q16, int64). */
static int64_t ric_loss(edit_ws *w, const int32_t *control)
{
    int32_t f[EDIT_MAX_NR], fp[EDIT_MAX_NR], row[3 * EDIT_MAX_J];
    int32_t a = 0, rx = 0, rz = 0;
    int64_t loss = 0;
    const int J = w->J;
    for (int t = 0; t < w->N; t++) {
        feats_row(f, w, t);
        if (t > 0) fx_ric_root_step(&a, &rx, &rz, fp);
        w->ang[t] = a;
        w->rx[t] = rx;
        w->rz[t] = rz;
        fx_ric_joints_row(row, f, a, rx, rz, J);
        for (int j = 0; j < J; j++)
            loss = sat_add_s64(loss, entry_norm(NULL, row + 3 * j, control + ((size_t)t * (size_t)J + (size_t)j) * 3));
        memcpy(fp, f, sizeof f);
    }
    return loss;
}

/* Reverse sweep (ref/infer/motion.c ric_backward): mot (N, NR) <- dL/dnorm Q30. */
static void ric_backward(edit_ws *w, const int32_t *control)
{
    const fxq_model *m = w->m;
    const int J = w->J, NR = w->NR, N = w->N;
    int32_t f[EDIT_MAX_NR], fp[EDIT_MAX_NR], row[3 * EDIT_MAX_J];
    int64_t g[3 * EDIT_MAX_J], d[EDIT_MAX_NR];
    int64_t grx = 0, grz = 0, gsum = 0, pend1 = 0, pend2 = 0; /* Q30 */
    for (int t = N - 1; t >= 0; t--) {
        feats_row(f, w, t);
        const int32_t a = w->ang[t];
        fx_ric_joints_row(row, f, a, w->rx[t], w->rz[t], J);
        for (int j = 0; j < J; j++) entry_norm(g + 3 * j, row + 3 * j, control + ((size_t)t * (size_t)J + (size_t)j) * 3);
        const uint32_t ph = fx_phase_of(a);
        const int64_t c = fx_cos_q15(ph), s = fx_sin_q15(ph);
        const int32_t cs2 = (int32_t)(2 * c * s), ss2 = (int32_t)(2 * s * s); /* Q30, |.| <= 2^31 - 2^17 */
        const int32_t one_m = (int32_t)(((int64_t)1 << 30) - ss2);        /* 1 - 2s^2 = cos 2a */
        /* d(2cs)/da = 2(c^2 - s^2) (Q30); d(2s^2)/da = 4cs: used as 2 * (2cs Q30)
         * (4cs in Q30 can exceed int32) */
        const int32_t dcs2 = (int32_t)(2 * (c * c - s * s));
        int64_t da = 0;
        d[0] = gsum;
        d[3] = g[1];
        grx = sat_add_s64(grx, g[0]);
        grz = sat_add_s64(grz, g[2]);
        for (int j = 1; j < J; j++) {
            const int32_t *p = f + 4 + 3 * (j - 1);
            const int64_t *gj = g + 3 * j;
            int64_t *dp = d + 4 + 3 * (j - 1);
            dp[0] = sat_add_s64(mul_shr(gj[0], one_m, 30), mul_shr(gj[2], cs2, 30));
            dp[1] = gj[1];
            dp[2] = sat_add_s64(-mul_shr(gj[0], cs2, 30), mul_shr(gj[2], one_m, 30));
            /* d x'/da = -dcs2 vz - 4cs vx, d z'/da = dcs2 vx - 4cs vz (Q16 metres) */
            const int32_t ex = sat_s32(-(mul_shr(p[2], dcs2, 30) + 2 * mul_shr(p[0], cs2, 30)));
            const int32_t ez = sat_s32(mul_shr(p[0], dcs2, 30) - 2 * mul_shr(p[2], cs2, 30));
            da = sat_add_s64(da, sat_add_s64(mul_shr(gj[0], ex, 16), mul_shr(gj[2], ez, 16)));
            grx = sat_add_s64(grx, gj[0]);
            grz = sat_add_s64(grz, gj[2]);
        }
        if (t > 0) {
            feats_row(fp, w, t - 1);
            const int32_t ex = sat_s32(-(mul_shr(fp[2], dcs2, 30) + 2 * mul_shr(fp[1], cs2, 30)));
            const int32_t ez = sat_s32(mul_shr(fp[1], dcs2, 30) - 2 * mul_shr(fp[2], cs2, 30));
            da = sat_add_s64(da, sat_add_s64(mul_shr(grx, ex, 16), mul_shr(grz, ez, 16)));
        }
        d[1] = t == N - 1 ? 0 : pend1;
        d[2] = t == N - 1 ? 0 : pend2;
        if (t > 0) { /* transpose of the root increment's rotation, into f_{t-1}[1:3] */
            pend1 = sat_add_s64(mul_shr(grx, one_m, 30), mul_shr(grz, cs2, 30));
            pend2 = sat_add_s64(-mul_shr(grx, cs2, 30), mul_shr(grz, one_m, 30));
        }
        /* dL/dnorm = dL/dfeat * std (Q30) */
        for (int i = 0; i < NR; i++) w->mot[(size_t)t * (size_t)NR + (size_t)i] = mul_shr(d[i], m->std_q16[i], 16);
        gsum = sat_add_s64(gsum, da);
    }
}

/* The decoder backward from dL/dnorm in mot to grad (Z, L) Q16. */
static void decoder_backward(edit_ws *w, int32_t *grad_q16)
{
    const fxq_model *m = w->m;
    const int NR = w->NR, N = w->N, T = w->T;
    int32_t *g = w->w0, *f1 = w->w1, *f2 = w->w2;
    /* u (NR, T) = dL/dnorm transposed, zero for frames >= N; int64 Q30 -> block floating */
    uint64_t mx = 0;
    for (size_t i = 0; i < (size_t)N * (size_t)NR; i++) {
        const uint64_t a = abs_u64(w->mot[i]);
        if (a > mx) mx = a;
    }
    int sh = bitlen_u64(mx) - FX_BF_BITS;
    int e = -30 + sh;
    for (int ch = 0; ch < NR; ch++)
        for (int t = 0; t < T; t++)
            f1[(size_t)ch * (size_t)T + (size_t)t] = t < N ? (int32_t)shift_s64(w->mot[(size_t)t * (size_t)NR + (size_t)ch], -sh) : 0;
    /* dL/dmotion_q = dL/dnorm S_out[c]; times the last conv's M[c] */
    const fxq_layer *lo = &m->dec_out.l;
    const fx_chmul cm = {m->dec_out.scale_m, m->dec_out.scale_e, lo->conv.mult, lo->conv.shift, 1, 1, 0};
    bf_renorm_s32(f1, (size_t)NR * (size_t)T, &e);
    bf_scale_rows_s32(f1, f1, NR, T, &cm, &e);
    int C = lo->op.in_ch, Tc = T;
    const fx_conv1d_params po = fxq_conv_params(&lo->conv, lo->op.kernel, 1, lo->op.pad, lo->op.dilation, NULL);
    bf_conv1d_backward_s32(g, f1, &po, C, Tc, NR, &e, w->scratch);
    for (int i = m->n_dec - 1; i >= 0; i--) {
        const fxq_layer *l = &m->dec[i];
        const mola_op *o = &l->op;
        Tc = w->Ts[i];
        switch (o->kind) {
        case MOLA_OP_CONV1D: {
            const size_t n_out = (size_t)o->out_ch * (size_t)(fx_conv1d_out_len(Tc, o->kernel, 1, o->pad, o->dilation));
            const fx_chmul c1 = {l->conv.mult, l->conv.shift, NULL, NULL, 1, 0, 0};
            const fx_conv1d_params p = fxq_conv_params(&l->conv, o->kernel, 1, o->pad, o->dilation, NULL);
            bf_renorm_s32(g, n_out, &e);
            bf_scale_rows_s32(f1, g, o->out_ch, (int)(n_out / (size_t)o->out_ch), &c1, &e);
            bf_conv1d_backward_s32(f2, f1, &p, o->in_ch, Tc, o->out_ch, &e, w->scratch);
            int32_t *tmp = g;
            g = f2;
            f2 = tmp;
            C = o->in_ch;
            break;
        }
        case MOLA_OP_ACT:
            bf_act_backward_s32(g, (size_t)C * (size_t)Tc, fxq_act_kind(&l->act), l->act.m_neg, l->act.e_neg, w->mask, w->mo[i]);
            break;
        case MOLA_OP_UPSAMPLE:
            bf_upsample2_backward_s32(f1, g, C, Tc); /* f1 (C, Tc) from g (C, 2 Tc) */
            {
                int32_t *tmp = g;
                g = f1;
                f1 = tmp;
            }
            bf_renorm_s32(g, (size_t)C * (size_t)Tc, &e);
            break;
        case MOLA_OP_RESBLOCK: {
            const size_t n = (size_t)C * (size_t)Tc;
            /* out_q = Mo (Ma 2^15 a_q + Mb 2^15 b_q): d/da = 2^15 Ma Mo, d/db = 2^15 Mb Mo */
            const int32_t am = l->add.a_m, ae = l->add.a_e, bm = l->add.b_m, be = l->add.b_e;
            const int32_t om = l->add.out_m, oe = l->add.out_e;
            const fx_conv1d_params p1 = fxq_conv_params(&l->conv, 3, 1, o->pad, o->dilation, NULL);
            const fx_conv1d_params p2 = fxq_conv_params(&l->conv2, 1, 1, 0, 1, NULL);
            bf_renorm_s32(g, n, &e);
            int eb = e; /* the branch's exponent */
            /* branch: conv2 (k1) <- d/db * M2[o] */
            const fx_chmul c2 = {l->conv2.mult, l->conv2.shift, &bm, &be, 1, 0, 15};
            const fx_chmul c2o = {&om, &oe, NULL, NULL, 0, 0, 0};
            bf_scale_rows_s32(f1, g, C, Tc, &c2o, &eb); /* times Mo */
            bf_renorm_s32(f1, n, &eb);
            bf_scale_rows_s32(f1, f1, C, Tc, &c2, &eb); /* times 2^15 Mb M2[o] */
            bf_conv1d_backward_s32(f2, f1, &p2, C, Tc, C, &eb, w->scratch);
            bf_act_backward_s32(f2, n, fxq_act_kind(&l->act2), l->act2.m_neg, l->act2.e_neg, w->mask, w->mo2[i]);
            const fx_chmul c1 = {l->conv.mult, l->conv.shift, NULL, NULL, 1, 0, 0};
            bf_renorm_s32(f2, n, &eb);
            bf_scale_rows_s32(f1, f2, C, Tc, &c1, &eb);
            bf_conv1d_backward_s32(f2, f1, &p1, C, Tc, C, &eb, w->scratch);
            bf_act_backward_s32(f2, n, fxq_act_kind(&l->act), l->act.m_neg, l->act.e_neg, w->mask, w->mo[i]);
            /* skip: g * 2^15 Ma Mo */
            const fx_chmul ca = {&am, &ae, &om, &oe, 0, 0, 15};
            bf_scale_rows_s32(g, g, C, Tc, &ca, &e);
            bf_add_s32(g, &e, f2, eb, n);
            break;
        }
        case MOLA_OP_SANCONV:
            break;
        }
    }
    /* x0_q = mbqm(z_q16, M_in): dL/dz = 2^16 M_in dL/dx0_q; grad Q16 = 2^16 dL/dz
     * = g M_in 2^(e + 32) = g m_in 2^(e + 32 + e_in - 31) */
    const size_t nz = (size_t)m->cfg.latent_dim * (size_t)w->L;
    for (size_t i = 0; i < nz; i++)
        grad_q16[i] = sat_s32(shift_s64((int64_t)g[i] * m->dec_in_m, e + 1 + (int)m->dec_in_e));
}

int fxq_edit_loss_grad(const fxq_model *m, int32_t *grad_q16, int64_t *loss_q16, const int32_t *z0_q16,
                       const int32_t *control_q16, int L, int N, void *arena, size_t arena_bytes)
{
    if (!m || !z0_q16 || !control_q16 || !arena || ((uintptr_t)arena % 16) != 0) return -1;
    if (!sizes_ok(m, L, N) || arena_bytes < fxq_edit_grad_arena_size(m, L, N)) return -1;
    edit_ws w;
    memset(&w, 0, sizeof w);
    carve(&w, m, L, N, arena);
    decoder_forward(&w, z0_q16);
    const int64_t loss = ric_loss(&w, control_q16);
    if (loss_q16) *loss_q16 = loss;
    if (!grad_q16) return 0;
    ric_backward(&w, control_q16);
    decoder_backward(&w, grad_q16);
    return 0;
}

int fxq_edit_trace(const fxq_model *m, const uint8_t **masks, const int64_t **dnorm, const int32_t *z0_q16,
                   const int32_t *control_q16, int L, int N, void *arena, size_t arena_bytes)
{
    if (!m || !z0_q16 || !control_q16 || !arena || ((uintptr_t)arena % 16) != 0) return -1;
    if (!sizes_ok(m, L, N) || arena_bytes < fxq_edit_grad_arena_size(m, L, N)) return -1;
    edit_ws w;
    memset(&w, 0, sizeof w);
    carve(&w, m, L, N, arena);
    decoder_forward(&w, z0_q16);
    ric_loss(&w, control_q16);
    ric_backward(&w, control_q16);
    *masks = w.mask;
    *dnorm = w.mot;
    return 0;
}
