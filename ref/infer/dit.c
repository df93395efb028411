/* dit.c — the stage-2 diffusion transformer of MoLA v2 (spec mola-v2.md
 * "Stage 2", items 1-8, and "Classifier-free guidance").
 *
 * A batch of B sequences is processed at once: every linear layer runs on the
 * B*(L+1) tokens of the whole batch as one GEMM (the weights are streamed
 * once per layer, not once per sequence), and only the attention itself is
 * done sequence by sequence.  Classifier-free guidance runs the conditional
 * and the unconditional pass as one batch of 2B for the same reason.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kernels/kernels.h"
#include "model.h"
#include "io/util.h"

#define LN_EPS 1e-5f /* spec item 7: LayerNorm eps 1e-5 */

/* ---- workspace --------------------------------------------------------------- */

typedef struct {
    size_t x, h, qkv, ff, ffh, att, rot, four, vec, zt, zt2, seq_out, conv;
} dit_sizes;

static dit_sizes sizes(const mola_config *c, int B, int L)
{
    size_t N = (size_t)B * (L + 1), D = c->dit_dim, H = c->ff_hidden, Z = c->latent_dim;
    dit_sizes s;
    s.x = N * D;
    s.h = N * D;
    s.qkv = N * 3 * D;
    s.ff = N * 2 * H > N * D ? N * 2 * H : N * D;
    s.ffh = N * H;
    s.att = attention_buffer_size(L + 1, (int)D, c->dit_heads);
    s.rot = (size_t)(L + 1) * (mola_rotary_dim(c) / 2);
    s.four = (size_t)B * 2 * c->n_fourier;
    s.vec = (size_t)B * D;
    s.zt = Z * L;
    s.zt2 = (size_t)(L + 1) * Z;
    s.seq_out = N * Z;
    s.conv = conv1d_buffer_size((int)Z, L, 1, 1, 0, 1);
    return s;
}

static size_t up16(size_t n) { return (n + 15) / 16 * 16; }

size_t mola_dit_ws_floats(const mola_config *c, int B, int L)
{
    dit_sizes s = sizes(c, B, L);
    return up16(s.x) + up16(s.h) + up16(s.qkv) + up16(s.ff) + up16(s.ffh) + up16(s.att) + 2 * up16(s.rot) +
           up16(s.four) + 3 * up16(s.vec) + up16(s.zt) + up16(s.zt2) + up16(s.seq_out) + up16(s.conv);
}

int mola_dit_ws_alloc(mola_dit_ws *ws, const mola_config *c, int B, int L)
{
    memset(ws, 0, sizeof *ws);
    dit_sizes s = sizes(c, B, L);
    size_t total = mola_dit_ws_floats(c, B, L);
    float *p = aligned_alloc(64, total * sizeof(float));
    if (!p) {
        mola_error("out of memory for the denoiser workspace (%zu MB)", total * sizeof(float) >> 20);
        return -1;
    }
    ws->buf = p;
    ws->B = B;
    ws->L = L;
#define TAKE(field, n) ws->field = p, p += up16(n)
    TAKE(x, s.x);
    TAKE(h, s.h);
    TAKE(qkv, s.qkv);
    TAKE(ff, s.ff);
    TAKE(ffh, s.ffh);
    TAKE(att_scratch, s.att);
    TAKE(cos_t, s.rot);
    TAKE(sin_t, s.rot);
    TAKE(four, s.four);
    TAKE(cond, s.vec);
    TAKE(glob, s.vec);
    TAKE(temb, s.vec);
    TAKE(zt, s.zt);
    TAKE(zt2, s.zt2);
    TAKE(seq_out, s.seq_out);
    TAKE(conv_scratch, s.conv);
#undef TAKE
    return 0;
}

void mola_dit_ws_free(mola_dit_ws *ws)
{
    free(ws->buf);
    memset(ws, 0, sizeof *ws);
}

static void add_inplace(float *x, const float *y, size_t n)
{
    for (size_t i = 0; i < n; i++) x[i] += y[i];
}

/* ---- the forward pass --------------------------------------------------------- */

int mola_dit_forward(const mola_model *m, float *eps, const float *z, const int *t, const float *text, int B, int L,
                     mola_dit_ws *ws)
{
    const mola_config *c = &m->cfg;
    const mola_dit_weights *w = &m->dit;
    if (!(m->parts & MOLA_PART_DENOISER)) {
        mola_error("%s: the model has no denoiser (no denoiser.* tensors)", m->path);
        return -1;
    }
    if (L < 1 || L > MOLA_MAX_MOTION_FRAMES / mola_latent_factor(c) || B < 1) {
        mola_error("latent length %d out of range [1, %d]", L, MOLA_MAX_MOTION_FRAMES / mola_latent_factor(c));
        return -1;
    }
    for (int b = 0; b < B; b++)
        if (t[b] < 0 || t[b] >= MOLA_T_TRAIN) {
            mola_error("timestep %d out of range [0, %d]", t[b], MOLA_T_TRAIN - 1);
            return -1;
        }
    mola_dit_ws own;
    int owned = 0;
    if (!ws || ws->B < B || ws->L < L) {
        if (mola_dit_ws_alloc(&own, c, B, L)) return -1;
        ws = &own;
        owned = 1;
    }
    const int D = c->dit_dim, H = c->ff_hidden, Z = c->latent_dim, F = c->n_fourier;
    const int N1 = L + 1, N = B * N1, R = mola_rotary_dim(c);

    /* 1. timestep embedding: [cos 2 pi t W_f, sin 2 pi t W_f] (B, 2F) ->
     *    Linear -> SiLU -> Linear: temb (B, D) */
    for (int b = 0; b < B; b++) fourier_features(ws->four + (size_t)b * 2 * F, (float)t[b], w->fourier_w, F);
    linear(ws->cond, ws->four, w->t_w1, w->t_b1, B, 2 * F, D);
    silu(ws->cond, ws->cond, (size_t)B * D);
    linear(ws->temb, ws->cond, w->t_w2, w->t_b2, B, D, D);

    /* 2-3. text MLP (no biases) and the global token g = text + timestep (B, D).
     *      Zero text (the unconditional pass) gives exactly zero here. */
    if (text) {
        linear(ws->cond, text, w->g_w1, NULL, B, D, D);
        silu(ws->cond, ws->cond, (size_t)B * D);
        linear(ws->glob, ws->cond, w->g_w2, NULL, B, D, D);
        add_inplace(ws->glob, ws->temb, (size_t)B * D);
    } else {
        memcpy(ws->glob, ws->temb, sizeof(float) * (size_t)B * D);
    }

    /* 4-5. x = z + conv1x1(z), transposed (L, Z), project_in (L, D); the
     *      sequence of each batch element is [g, x_1 .. x_L]: x (N, D). */
    for (int b = 0; b < B; b++) {
        const float *zb = z + (size_t)b * Z * L;                 /* (Z, L) */
        conv1d(ws->zt, zb, w->pre_conv_w, NULL, Z, L, Z, 1, 1, 0, 1, ws->conv_scratch); /* zt (Z, L) */
        for (int i = 0; i < Z; i++)
            for (int l = 0; l < L; l++)
                ws->zt2[(size_t)l * Z + i] = ws->zt[(size_t)i * L + l] + zb[(size_t)i * L + l]; /* zt2 (L, Z) */
        float *xb = ws->x + (size_t)b * N1 * D;                  /* (L+1, D) */
        memcpy(xb, ws->glob + (size_t)b * D, sizeof(float) * D);
        linear(xb + D, ws->zt2, w->proj_in_w, NULL, L, Z, D);
    }

    /* 6. rotary tables for positions 0..L (the global token is position 0) */
    rotary_tables(ws->cos_t, ws->sin_t, w->inv_freq, N1, R);

    /* 7. the blocks: x += to_out(attn(LN1(x))); x += FF(LN2(x)) */
    for (int k = 0; k < c->dit_depth; k++) {
        const mola_dit_block *blk = &w->blocks[k];
        layernorm(ws->h, ws->x, blk->attn_gamma, blk->attn_beta, N, D, LN_EPS); /* h (N, D) */
        linear(ws->qkv, ws->h, blk->qkv_w, NULL, N, D, 3 * D);                   /* qkv (N, 3D) */
        for (int b = 0; b < B; b++)                                               /* h (N, D) */
            attention(ws->h + (size_t)b * N1 * D, ws->qkv + (size_t)b * N1 * 3 * D, ws->cos_t, ws->sin_t, N1, D,
                      c->dit_heads, R, ws->att_scratch);
        linear(ws->ff, ws->h, blk->out_w, NULL, N, D, D); /* ff (N, D) */
        add_inplace(ws->x, ws->ff, (size_t)N * D);

        layernorm(ws->h, ws->x, blk->ff_gamma, blk->ff_beta, N, D, LN_EPS);
        linear(ws->ff, ws->h, blk->ff_in_w, blk->ff_in_b, N, D, 2 * H); /* ff (N, 2H) = [value | gate] */
        swiglu(ws->ffh, ws->ff, N, H);                                  /* ffh (N, H) */
        linear(ws->h, ws->ffh, blk->ff_out_w, blk->ff_out_b, N, H, D);  /* h (N, D) */
        add_inplace(ws->x, ws->h, (size_t)N * D);
    }

    /* 8. project_out (N, Z), drop the global position, transpose to (Z, L),
     *    eps = out + conv1x1(out). */
    linear(ws->seq_out, ws->x, w->proj_out_w, NULL, N, D, Z);
    for (int b = 0; b < B; b++) {
        const float *ob = ws->seq_out + ((size_t)b * N1 + 1) * Z; /* (L, Z) */
        for (int i = 0; i < Z; i++)
            for (int l = 0; l < L; l++) ws->zt[(size_t)i * L + l] = ob[(size_t)l * Z + i]; /* zt (Z, L) */
        float *eb = eps + (size_t)b * Z * L;
        conv1d(eb, ws->zt, w->post_conv_w, NULL, Z, L, Z, 1, 1, 0, 1, ws->conv_scratch);
        add_inplace(eb, ws->zt, (size_t)Z * L);
    }
    if (owned) mola_dit_ws_free(&own);
    return 0;
}

int mola_dit_guided(const mola_model *m, float *eps, const float *z, const int *t, const float *text, float s, int B,
                    int L, mola_dit_ws *ws)
{
    const mola_config *c = &m->cfg;
    /* the official code skips guidance when the scale is 1 */
    if (s == 1.0f) return mola_dit_forward(m, eps, z, t, text, B, L, ws);
    const size_t n = (size_t)c->latent_dim * L, D = (size_t)c->dit_dim;
    /* the pair as one batch of 2B: [z; z], [t; t], [text; 0] */
    float *zz = mola_calloc(4 * (size_t)B * n + 2 * (size_t)B * D, sizeof(float));
    int *tt = mola_calloc(2 * (size_t)B, sizeof(int));
    if (!zz || !tt) {
        free(zz);
        free(tt);
        return -1;
    }
    float *out = zz + 2 * (size_t)B * n, *ee = out + 2 * (size_t)B * n;
    memcpy(zz, z, sizeof(float) * B * n);
    memcpy(zz + B * n, z, sizeof(float) * B * n);
    memcpy(tt, t, sizeof(int) * B);
    memcpy(tt + B, t, sizeof(int) * B);
    memcpy(ee, text, sizeof(float) * B * D); /* the second half stays zero */
    int rc = mola_dit_forward(m, out, zz, tt, ee, 2 * B, L, ws);
    if (rc == 0) {
        const float *ec = out, *eu = out + (size_t)B * n;
        /* eps = eps_u + (eps_c - eps_u) * s, in the official order */
        for (size_t i = 0; i < (size_t)B * n; i++) eps[i] = eu[i] + (ec[i] - eu[i]) * s;
    }
    free(zz);
    free(tt);
    return rc;
}
