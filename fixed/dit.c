/* dit.c — the integer stage-2 denoiser (the integer twin of ref/dit.c; spec
 * mola-v2.md "Stage 2" items 1-8 and "Classifier-free guidance").
 *
 * Read it beside ref/dit.c: the same steps in the same order, one sequence
 * (B = 1) at a time, the conditional and the unconditional pass one after the
 * other in the same arena (RAM over speed).  Number formats
 * (doc/fixed-point.md "The integer denoiser"):
 *   z_t, eps                int32 Q16 (Z, L), the sampler's format
 *   text_emb                int32 Q16 (D), -> s16 at S_text
 *   every activation        s16 (zp 0), one scale per tensor (q, k, v and the
 *                           SwiGLU value / gate halves each their own scale,
 *                           given by the per-channel multipliers of the linear)
 *   weights                 w8 per output channel, int64 biases, int64 accumulators
 *   Fourier features        Q15 (fourier_q15), rotary tables Q15, P Q15
 * Why s16 and not the s8 of the first plan: measured (doc/fixed-point.md).
 * Steps 4 and 8 fold the 1x1 convs into the projections (the quantiser
 * multiplies project_in (I + W_pre) and (I + W_post) project_out in double):
 * one requantisation instead of three, the same real function.
 * No allocation, no floating point, C99.
 */
#include <string.h>

#include "fixed_kernels.h"
#include "model.h"
#include "requant.h"

/* ---- the s16 pieces that have no kernel in fixed_kernels.h ------------------ */

/* sigmoid(x) in Q15 [0, 32768] of an s16 x: e = 2^(t/2^16) = exp(-x) in Q16 with
 * t = mbqm(-x, t_m, t_e) = -x S_x log2(e) in Q16 (fx_exp2_q16 saturates at
 * INT32_MAX, i.e. sigmoid -> 0), sigmoid = 2^31 / (2^16 + e) rounded half up
 * (one unsigned 64-bit division). */
static int32_t sigmoid_q15(int32_t x, int32_t t_m, int32_t t_e)
{
    const int32_t t = mbqm(-x, t_m, (int)t_e);
    const uint64_t den = (uint64_t)65536 + (uint32_t)fx_exp2_q16(t); // >= 2^16
    return (int32_t)((((uint64_t)1 << 31) + den / 2) / den);
}

/* out (n) s16 = silu(inp) = x sigmoid(x) at S_y: mbqm(x * sigmoid_q15, y_m, y_e),
 * (y_m, y_e) = S_x / (2^15 S_y); |x * sigmoid| <= 2^30.  out may alias inp. */
static void silu_s16(int16_t *out, const int16_t *inp, size_t n, const fxq_silu *s)
{
    for (size_t i = 0; i < n; i++) {
        const int32_t x = inp[i];
        out[i] = sat_s16(mbqm(x * sigmoid_q15(x, s->t_m, s->t_e), s->y_m, (int)s->y_e));
    }
}

/* SwiGLU (spec item 7 FF): inp (N, 2H) s16 = [a | g] (a at S_a, g at S_g);
 * out (N, H) s16 = a * silu(g) = mbqm64(RDBPOT(a g sigmoid(g), 15), y_m, y_e),
 * (y_m, y_e) = S_a S_g / S_out; |a g| <= 2^30, |a g sigmoid| <= 2^45. */
static void swiglu_s16(int16_t *out, const int16_t *inp, int N, int H, const fxq_silu *s)
{
    for (int n = 0; n < N; n++) {
        const int16_t *a = inp + (size_t)n * 2 * H, *g = a + H; // (H), (H)
        for (int i = 0; i < H; i++) {
            const int64_t ag = (int64_t)((int32_t)a[i] * (int32_t)g[i]) * sigmoid_q15(g[i], s->t_m, s->t_e);
            out[(size_t)n * H + i] = sat_s16(mbqm64(rdbpot64(ag, 15), s->y_m, (int)s->y_e));
        }
    }
}

/* Rotary in place on s16 rows (rotary_s8's formula, int64 products):
 * x[i] = sat16(RDBPOT(a c - b s, 15)), x[i + R/2] = sat16(RDBPOT(b c + a s, 15)). */
static void rotary_s16(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
                       int head_dim, int R)
{
    const int h = R / 2;
    for (int p = 0; p < N; p++) {
        const int16_t *c = cos_t + (size_t)p * h, *s = sin_t + (size_t)p * h; // (R/2) Q15
        for (int hd = 0; hd < heads; hd++) {
            int16_t *v = x + (size_t)p * stride + (size_t)hd * head_dim; // (head_dim)
            for (int i = 0; i < h; i++) {
                const int64_t a = v[i], b = v[i + h];
                v[i] = sat_s16((int32_t)rdbpot64(a * c[i] - b * s[i], 15));     // |.| < 2^31: fits
                v[i + h] = sat_s16((int32_t)rdbpot64(b * c[i] + a * s[i], 15));
            }
        }
    }
}

/* Multi-head self-attention without mask on s16 (attention_s8's structure):
 * qkv (N, 3D) s16 = [q | k | v] (q, k get rotary in place); logits
 * s_ij = sat32(RDBPOT(sum_d q_id k_jd, FXQ_SCORE_SHIFT)) (int64 sum),
 * P = softmax_q15(s, sm_m, sm_e); out (N, D) s16 = mbqm64(sum_j P_ij v_jd, av_m, av_e).
 * scratch: attention_s8_buffer_size(N) bytes. */
static void attention_s16(int16_t *out, int16_t *qkv, const int16_t *cos_t, const int16_t *sin_t, int N, int D,
                          int heads, int R, const fxq_dit_block *b, void *scratch)
{
    const int hd = D / heads;
    const size_t row = (size_t)3 * D;
    int32_t *score = (int32_t *)scratch;    // (N)
    int16_t *prob = (int16_t *)(score + N); // (N) Q15
    rotary_s16(qkv, 3 * D, cos_t, sin_t, N, heads, hd, R);     // q
    rotary_s16(qkv + D, 3 * D, cos_t, sin_t, N, heads, hd, R); // k
    for (int h = 0; h < heads; h++) {
        for (int i = 0; i < N; i++) {
            const int16_t *q = qkv + (size_t)i * row + (size_t)h * hd; // (hd)
            for (int j = 0; j < N; j++) {
                const int16_t *k = qkv + (size_t)j * row + D + (size_t)h * hd;
                int64_t s = 0; // each product <= 2^30
                for (int d = 0; d < hd; d++) s += (int32_t)q[d] * (int32_t)k[d];
                score[j] = sat_s32(rdbpot64(s, FXQ_SCORE_SHIFT));
            }
            softmax_q15(prob, score, 1, N, b->sm_m, b->sm_e);
            for (int d = 0; d < hd; d++) {
                int64_t acc = 0; // sum_j P_j <= 2^15 + N
                for (int j = 0; j < N; j++)
                    acc += (int32_t)prob[j] * (int32_t)qkv[(size_t)j * row + 2 * D + (size_t)h * hd + d];
                out[(size_t)i * D + (size_t)h * hd + d] = sat_s16(mbqm64(acc, b->av_m, (int)b->av_e));
            }
        }
    }
}

/* The linears are linear_s16 (int64 accumulators; 77 % of a generation's host time:
 * fixed/ is built with -mgeneral-regs-only, so no SIMD on x86-64 either). */
static void lin(int16_t *out, const int16_t *inp, const fxq_linear *l, int N, int Din, int Dout)
{
    linear_s16(out, inp, l->w, l->bias, l->mult, l->shift, N, Din, Dout, -32768, 32767);
}

static void ln(int16_t *out, const int16_t *inp, const fxq_ln *l, int N, int D)
{
    layernorm_s16(out, inp, l->gamma, l->beta, N, D, l->eps_q, l->mult, l->shift);
}

static void add(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fxq_add *p)
{
    add_s16(out, a, b, n, p->a_m, p->a_e, p->b_m, p->b_e, 15, p->out_m, p->out_e, -32768, 32767);
}

/* ---- arena ------------------------------------------------------------------- */

static size_t up16(size_t n) { return (n + 15) / 16 * 16; }
static size_t mx(size_t a, size_t b) { return a > b ? a : b; }

typedef struct {
    int16_t *x, *h, *qkv, *ff, *cos_t, *sin_t, *four, *v1, *v2, *temb, *zs;
    void *scratch;
    int32_t *eps_u;
} dit_bufs;

/* The buffers of one pass, in order, and the bytes they take (eps_u last). */
static size_t carve(dit_bufs *b, const mola_config *c, int L, uint8_t *p)
{
    const size_t N = (size_t)L + 1, D = c->dit_dim, H = c->ff_hidden, Z = c->latent_dim;
    const size_t R2 = (size_t)mola_rotary_dim(c) / 2, s2 = sizeof(int16_t);
    const size_t sz[13] = { N * D * s2, N * D * s2, N * mx(3 * D, H) * s2, N * mx(2 * H, D) * s2, N * R2 * s2,
                            N * R2 * s2, 2 * (size_t)c->n_fourier * s2, D * s2, D * s2, D * s2, (size_t)L * Z * s2,
                            attention_s8_buffer_size((int)N), Z * (size_t)L * sizeof(int32_t) };
    size_t off = 0, at[13];
    for (int i = 0; i < 13; i++) {
        at[i] = off;
        off += up16(sz[i]);
    }
    if (b && p) {
        b->x = (int16_t *)(void *)(p + at[0]);   // (N, D) the residual stream
        b->h = (int16_t *)(void *)(p + at[1]);   // (N, D)
        b->qkv = (int16_t *)(void *)(p + at[2]); // (N, 3D); the SwiGLU output (N, H)
        b->ff = (int16_t *)(void *)(p + at[3]);  // (N, 2H); to_out's output (N, D)
        b->cos_t = (int16_t *)(void *)(p + at[4]);
        b->sin_t = (int16_t *)(void *)(p + at[5]);
        b->four = (int16_t *)(void *)(p + at[6]);
        b->v1 = (int16_t *)(void *)(p + at[7]);
        b->v2 = (int16_t *)(void *)(p + at[8]);
        b->temb = (int16_t *)(void *)(p + at[9]);
        b->zs = (int16_t *)(void *)(p + at[10]);
        b->scratch = p + at[11];
        b->eps_u = (int32_t *)(void *)(p + at[12]);
    }
    return off;
}

size_t fxq_dit_arena_size(const fxq_model *m, int L) { return carve(NULL, &m->cfg, L, NULL); }

/* ---- the forward pass ---------------------------------------------------------- */

int fxq_dit_forward(const fxq_model *m, int32_t *eps_q16, const int32_t *z_q16, int t, const int32_t *text_q16,
                    int L, void *arena, size_t arena_bytes)
{
    const mola_config *c = &m->cfg;
    const fxq_dit *w = &m->dit;
    if (!(m->parts & MOLA_PART_DENOISER) || L < 1 || L > 4095 || t < 0 || t >= MOLA_T_TRAIN) return -1;
    if (!arena || ((uintptr_t)arena % 16) != 0 || arena_bytes < fxq_dit_arena_size(m, L)) return -1;
    dit_bufs b;
    carve(&b, c, L, arena);
    const int D = c->dit_dim, H = c->ff_hidden, Z = c->latent_dim, F = c->n_fourier, N = L + 1;
    const int R = mola_rotary_dim(c);

    /* 1. timestep embedding: [cos 2 pi t w, sin 2 pi t w] Q15 (2F) -> Linear -> SiLU
     *    -> Linear: temb (D) */
    fourier_q15(b.four, t, w->fourier_q26, F);
    lin(b.v1, b.four, &w->t1, 1, 2 * F, D);
    silu_s16(b.v1, b.v1, (size_t)D, &w->t_silu);
    lin(b.temb, b.v1, &w->t2, 1, D, D);

    /* 2-3. text MLP (no biases) and the global token g = text + temb (D) into
     *      x[0].  NULL text (the unconditional pass) gives g = 0 exactly, as
     *      the zero embedding does (no bias, silu(0) = 0). */
    if (text_q16) {
        for (int i = 0; i < D; i++) b.v2[i] = sat_s16(mbqm(text_q16[i], w->text_m, (int)w->text_e));
        lin(b.v1, b.v2, &w->g1, 1, D, D);
        silu_s16(b.v1, b.v1, (size_t)D, &w->g_silu);
        lin(b.v2, b.v1, &w->g2, 1, D, D);
    } else {
        memset(b.v2, 0, sizeof(int16_t) * D);
    }
    add(b.x, b.v2, b.temb, (size_t)D, &w->glob_add);

    /* 4-5. x[1..L] = project_in (I + preprocess_conv) z: z (Z, L) Q16 -> zs (L, Z) s16 */
    for (int i = 0; i < Z; i++)
        for (int l = 0; l < L; l++) b.zs[(size_t)l * Z + i] = sat_s16(mbqm(z_q16[(size_t)i * L + l], w->z_m, (int)w->z_e));
    lin(b.x + D, b.zs, &w->proj_in, L, Z, D); /* x (N, D) at S_x0 */

    /* 6. rotary tables for positions 0..L (the global token is position 0) */
    rotary_tables_q15(b.cos_t, b.sin_t, w->rot_inc, N, R);

    /* 7. the blocks: x += to_out(attn(LN1(x))); x += FF(LN2(x)) */
    for (int k = 0; k < c->dit_depth; k++) {
        const fxq_dit_block *blk = &w->blocks[k];
        ln(b.h, b.x, &blk->ln1, N, D);                                                   /* h (N, D) */
        lin(b.qkv, b.h, &blk->qkv, N, D, 3 * D);                                         /* qkv (N, 3D) */
        attention_s16(b.h, b.qkv, b.cos_t, b.sin_t, N, D, c->dit_heads, R, blk, b.scratch); /* h (N, D) */
        lin(b.ff, b.h, &blk->out, N, D, D);                                              /* ff (N, D) */
        add(b.x, b.x, b.ff, (size_t)N * D, &blk->add1);

        ln(b.h, b.x, &blk->ln2, N, D);
        lin(b.ff, b.h, &blk->ff_in, N, D, 2 * H);   /* ff (N, 2H) = [value | gate] */
        swiglu_s16(b.qkv, b.ff, N, H, &blk->sw);    /* qkv (N, H) */
        lin(b.h, b.qkv, &blk->ff_out, N, H, D);     /* h (N, D) */
        add(b.x, b.x, b.h, (size_t)N * D, &blk->add2);
    }

    /* 8. eps (Z, L) Q16 = (I + postprocess_conv) project_out x, the global token dropped
     *    (int64 accumulators, the multiplier S_x S_w[o] 2^16 writes Q16) */
    const fxq_linear *po = &w->proj_out;
    for (int o = 0; o < Z; o++) {
        const int8_t *wo = po->w + (size_t)o * D; // (D)
        for (int l = 0; l < L; l++) {
            const int16_t *x = b.x + (size_t)(l + 1) * D;
            int64_t acc = 0;
            for (int i = 0; i < D; i++) acc += (int32_t)x[i] * (int32_t)wo[i];
            eps_q16[(size_t)o * L + l] = mbqm64(acc, po->mult[o], (int)po->shift[o]);
        }
    }
    return 0;
}

int fxq_dit_guided(const fxq_model *m, int32_t *eps_q16, const int32_t *z_q16, int t, const int32_t *text_q16,
                   int32_t cfg_scale_q16, int L, void *arena, size_t arena_bytes)
{
    /* the official code skips guidance when the scale is 1 */
    if (cfg_scale_q16 == 65536) return fxq_dit_forward(m, eps_q16, z_q16, t, text_q16, L, arena, arena_bytes);
    if (!arena || ((uintptr_t)arena % 16) != 0 || arena_bytes < fxq_dit_arena_size(m, L)) return -1;
    dit_bufs b;
    carve(&b, &m->cfg, L, arena);
    /* eps_c into eps, eps_u into the arena's last buffer (the pass uses only the part before it) */
    if (fxq_dit_forward(m, eps_q16, z_q16, t, text_q16, L, arena, arena_bytes)) return -1;
    if (fxq_dit_forward(m, b.eps_u, z_q16, t, NULL, L, arena, arena_bytes)) return -1;
    /* eps = eps_u + s (eps_c - eps_u) (spec Eq. 17, the official order) */
    cfg_q16(eps_q16, eps_q16, b.eps_u, (size_t)m->cfg.latent_dim * L, cfg_scale_q16);
    return 0;
}
