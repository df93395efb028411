/* dit.c — the integer stage-2 denoiser (the integer twin of ref/infer/dit.c;
 * doc/model.md "Forward", "Classifier-free guidance").
 *
 * Read it beside ref/infer/dit.c: the same steps in the same order, one sequence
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

/* ---- the model's parameters as kernel parameters (fixed_kernels.h) ------------- */

/* The linears are linear_s16 (int64-exact sums: the bulk of a generation's work). */
static void lin(int16_t *out, const int16_t *inp, const fxq_linear *l, int N, int Din, int Dout, void *scratch)
{
    const fx_linear_params p = {l->w, l->bias, l->mult, l->shift, -32768, 32767};
    linear_s16(out, inp, &p, N, Din, Dout, scratch);
}

static void ln(int16_t *out, const int16_t *inp, const fxq_ln *l, int N, int D)
{
    const fx_layernorm_params p = {l->gamma, l->beta, l->eps_q, l->mult, l->shift};
    layernorm_s16(out, inp, &p, N, D);
}

static void add(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fxq_add *q)
{
    const fx_add_params p = {q->a_m, q->a_e, q->b_m, q->b_e, 15, q->out_m, q->out_e, -32768, 32767};
    add_s16(out, a, b, n, &p);
}

static fx_silu_params silu_of(const fxq_silu *s)
{
    const fx_silu_params p = {s->t_m, s->t_e, s->y_m, s->y_e};
    return p;
}

/* ---- arena ------------------------------------------------------------------- */

static size_t up16(size_t n) { return (n + 15) / 16 * 16; }
static size_t mx(size_t a, size_t b) { return a > b ? a : b; }

/* The kernels' scratch: attention and the largest any linear of the pass asks for. */
static size_t scratch_bytes(const mola_config *c, int L)
{
    const int N = L + 1, D = c->dit_dim, H = c->ff_hidden, Z = c->latent_dim, F = c->n_fourier;
    size_t s = attention_s16_buffer_size(N, D, c->dit_heads);
    s = mx(s, linear_s16_buffer_size(1, 2 * F, D));
    s = mx(s, linear_s16_buffer_size(1, D, D));
    s = mx(s, linear_s16_buffer_size(L, Z, D));
    s = mx(s, linear_s16_buffer_size(N, D, 3 * D));
    s = mx(s, linear_s16_buffer_size(N, D, D));
    s = mx(s, linear_s16_buffer_size(N, D, 2 * H));
    s = mx(s, linear_s16_buffer_size(N, H, D));
    s = mx(s, linear_s16_buffer_size(L, D, Z));
    return s;
}

typedef struct {
    int16_t *x, *h, *qkv, *ff, *cos_t, *sin_t, *four, *v1, *v2, *temb, *zs;
    void *scratch;
    int32_t *eps_u;
} dit_bufs;

/* The buffers of one pass, in order, and the bytes they take (eps_u last). */
static size_t carve(dit_bufs *b, const mola_config *c, int L, uint8_t *p)
{
    const size_t N = (size_t)L + 1, D = (size_t)c->dit_dim, H = (size_t)c->ff_hidden, Z = (size_t)c->latent_dim;
    const size_t R2 = (size_t)mola_rotary_dim(c) / 2, s2 = sizeof(int16_t);
    /* qkv also holds project_out's (L, Z) int32 output before its transpose into eps */
    const size_t sz[13] = { N * D * s2, N * D * s2, mx(N * mx(3 * D, H) * s2, (size_t)L * Z * sizeof(int32_t)),
                            N * mx(2 * H, D) * s2, N * R2 * s2, N * R2 * s2, 2 * (size_t)c->n_fourier * s2, D * s2,
                            D * s2, D * s2, (size_t)L * Z * s2, scratch_bytes(c, L), Z * (size_t)L * sizeof(int32_t) };
    size_t off = 0, at[13];
    for (int i = 0; i < 13; i++) {
        at[i] = off;
        off += up16(sz[i]);
    }
    if (b && p) {
        b->x = (int16_t *)(void *)(p + at[0]);   // (N, D) the residual stream
        b->h = (int16_t *)(void *)(p + at[1]);   // (N, D)
        b->qkv = (int16_t *)(void *)(p + at[2]); // (N, 3D); the SwiGLU output (N, H); (L, Z) int32 at the end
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
    const fx_silu_params t_silu = silu_of(&w->t_silu), g_silu = silu_of(&w->g_silu);
    fourier_q15(b.four, t, w->fourier_q26, F);
    lin(b.v1, b.four, &w->t1, 1, 2 * F, D, b.scratch);
    silu_s16(b.v1, b.v1, (size_t)D, &t_silu);
    lin(b.temb, b.v1, &w->t2, 1, D, D, b.scratch);

    /* 2-3. text MLP (no biases) and the global token g = text + temb (D) into
     *      x[0].  NULL text (the unconditional pass) gives g = 0 exactly, as
     *      the zero embedding does (no bias, silu(0) = 0). */
    if (text_q16) {
        requantize_s16(b.v2, text_q16, (size_t)D, w->text_m, w->text_e, -32768, 32767);
        lin(b.v1, b.v2, &w->g1, 1, D, D, b.scratch);
        silu_s16(b.v1, b.v1, (size_t)D, &g_silu);
        lin(b.v2, b.v1, &w->g2, 1, D, D, b.scratch);
    } else {
        memset(b.v2, 0, sizeof(int16_t) * (size_t)D);
    }
    add(b.x, b.v2, b.temb, (size_t)D, &w->glob_add);

    /* 4-5. x[1..L] = project_in (I + preprocess_conv) z: z (Z, L) Q16 -> zs (L, Z) s16 */
    for (int i = 0; i < Z; i++)
        for (int l = 0; l < L; l++) b.zs[(size_t)l * (size_t)Z + (size_t)i] = sat_s16(mbqm(z_q16[(size_t)i * (size_t)L + (size_t)l], w->z_m, (int)w->z_e));
    lin(b.x + D, b.zs, &w->proj_in, L, Z, D, b.scratch); /* x (N, D) at S_x0 */

    /* 6. rotary tables for positions 0..L (the global token is position 0) */
    rotary_tables_q15(b.cos_t, b.sin_t, w->rot_inc, N, R);

    /* 7. the blocks: x += to_out(attn(LN1(x))); x += FF(LN2(x)) */
    for (int k = 0; k < c->dit_depth; k++) {
        const fxq_dit_block *blk = &w->blocks[k];
        const fx_attention_params ap = {b.cos_t, b.sin_t, c->dit_heads, R, FXQ_SCORE_SHIFT,
                                        blk->sm_m,   blk->sm_e, blk->av_m,     blk->av_e};
        const fx_silu_params sw = silu_of(&blk->sw);
        ln(b.h, b.x, &blk->ln1, N, D);                       /* h (N, D) */
        lin(b.qkv, b.h, &blk->qkv, N, D, 3 * D, b.scratch);  /* qkv (N, 3D) */
        attention_s16(b.h, b.qkv, &ap, N, D, b.scratch);     /* h (N, D) */
        lin(b.ff, b.h, &blk->out, N, D, D, b.scratch);       /* ff (N, D) */
        add(b.x, b.x, b.ff, (size_t)N * (size_t)D, &blk->add1);

        ln(b.h, b.x, &blk->ln2, N, D);
        lin(b.ff, b.h, &blk->ff_in, N, D, 2 * H, b.scratch); /* ff (N, 2H) = [value | gate] */
        swiglu_s16(b.qkv, b.ff, N, H, &sw);                  /* qkv (N, H) */
        lin(b.h, b.qkv, &blk->ff_out, N, H, D, b.scratch);   /* h (N, D) */
        add(b.x, b.x, b.h, (size_t)N * (size_t)D, &blk->add2);
    }

    /* 8. eps (Z, L) Q16 = (I + postprocess_conv) project_out x, the global token dropped
     *    (int64 accumulators, the multiplier S_x S_w[o] 2^16 writes Q16) */
    const fxq_linear *po = &w->proj_out;
    const fx_linear_params pp = {po->w, NULL, po->mult, po->shift, INT32_MIN, INT32_MAX};
    int32_t *eo = (int32_t *)(void *)b.qkv; /* (L, Z) */
    linear_s16_s32(eo, b.x + D, &pp, L, D, Z, b.scratch);
    for (int o = 0; o < Z; o++)
        for (int l = 0; l < L; l++) eps_q16[(size_t)o * (size_t)L + (size_t)l] = eo[(size_t)l * (size_t)Z + (size_t)o];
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
    cfg_q16(eps_q16, eps_q16, b.eps_u, (size_t)m->cfg.latent_dim * (size_t)L, cfg_scale_q16);
    return 0;
}
