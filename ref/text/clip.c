/* clip.c — CLIP ViT-B/32's text transformer (encode_text of openai/CLIP
 * clip/model.py) and the reader of the file tools/convert_clip.py writes
 * (doc/text.md, "CLIP text encoder").
 *
 *   x = token_embedding[ids] + positional_embedding          (n, W)
 *   12 x  x += out_proj(MHA_causal(LN1(x)));  x += c_proj(QuickGELU(c_fc(LN2(x))))
 *   out = ln_final(x)[argmax(ids)] @ text_projection          (E)
 *
 * Only the positions up to the end-of-text row p (the first largest id) are
 * computed: under the causal mask row p depends on rows <= p alone, so the
 * result is the same as over all 77; in the last block only row p goes
 * through the output projection and the MLP.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "clip.h"
#include "kernels/kernels.h"
#include "io/util.h"

#include <cblas.h>

#define CLIP_MERGES "tokenizer.bpe_merges"

int clip_tokenizer_from_st(clip_tokenizer *t, const safetensors *st)
{
    const st_tensor *m = st_find(st, CLIP_MERGES);
    if (!m) {
        mola_error("%s: missing tensor %s (the BPE merges; convert with tools/convert_clip.py)", st->path, CLIP_MERGES);
        return -1;
    }
    if (m->dtype != NPY_U8 || m->ndim != 1) {
        mola_error("%s: tensor %s is not a 1-D uint8 tensor", st->path, CLIP_MERGES);
        return -1;
    }
    char name[1200];
    snprintf(name, sizeof name, "%s: %s", st->path, CLIP_MERGES);
    return clip_tokenizer_init(t, m->data, m->nbytes, name);
}

static int read_config(clip_config *c, const safetensors *st)
{
    const char *fmt = st_meta(st, "format"), *cfg = st_meta(st, "clip_config");
    if (!fmt || strcmp(fmt, "clip-text")) {
        mola_error("%s: not a CLIP text file (metadata format is not \"clip-text\"; convert with tools/convert_clip.py)",
                   st->path);
        return -1;
    }
    if (!cfg) {
        mola_error("%s: missing metadata clip_config", st->path);
        return -1;
    }
    json j;
    char name[1200];
    snprintf(name, sizeof name, "%s: metadata clip_config", st->path);
    if (json_parse(cfg, strlen(cfg), name, &j)) return -1;
    long v[6];
    static const char *const keys[6] = { "vocab_size", "context_length", "width", "heads", "layers", "embed_dim" };
    static const long hi[6] = { 1 << 20, 1024, 4096, 64, 64, 4096 };
    int rc = 0;
    for (int i = 0; i < 6 && !rc; i++) rc = json_get_int(&j, keys[i], name, 1, hi[i], &v[i]);
    json_free(&j);
    if (rc) return -1;
    c->vocab = (int)v[0], c->context = (int)v[1], c->width = (int)v[2];
    c->heads = (int)v[3], c->layers = (int)v[4], c->embed = (int)v[5];
    if (c->width % c->heads || c->context < 2) {
        mola_error("%s: clip_config: width %d is not a multiple of heads %d, or context %d < 2", st->path, c->width,
                   c->heads, c->context);
        return -1;
    }
    return 0;
}

/* Point *out at tensor `name` of exactly the given shape, float32, all values
 * finite; copied when the file's bytes are not float-aligned. */
static int get_f32(clip_model *m, const char *name, int ndim, int64_t d0, int64_t d1, const float **out)
{
    const st_tensor *t = st_find(&m->st, name);
    const int64_t shape[2] = { d0, d1 };
    if (!t) {
        mola_error("%s: missing tensor %s", m->st.path, name);
        return -1;
    }
    int ok = t->dtype == NPY_F32 && t->ndim == ndim;
    for (int i = 0; ok && i < ndim; i++) ok = t->shape[i] == shape[i];
    if (!ok) {
        if (ndim == 1) mola_error("%s: tensor %s is not float32 of shape (%lld)", m->st.path, name, (long long)d0);
        else
            mola_error("%s: tensor %s is not float32 of shape (%lld, %lld)", m->st.path, name, (long long)d0,
                       (long long)d1);
        return -1;
    }
    const float *p = (const float *)(const void *)t->data;
    if ((uintptr_t)t->data % _Alignof(float)) {
        float *copy = mola_malloc(t->nbytes + 1);
        float **list = copy ? realloc(m->owned, (size_t)(m->n_owned + 1) * sizeof *list) : NULL;
        if (!list) {
            free(copy);
            mola_error("%s: out of memory", m->st.path);
            return -1;
        }
        memcpy(copy, t->data, t->nbytes);
        m->owned = list;
        m->owned[m->n_owned++] = copy;
        p = copy;
    }
    for (int64_t i = 0; i < t->size; i++)
        if (!isfinite(p[i])) {
            mola_error("%s: tensor %s has a NaN or Inf at element %lld", m->st.path, name, (long long)i);
            return -1;
        }
    *out = p;
    return 0;
}

static const char *const BLOCK_PART[12] = { "ln_1.weight", "ln_1.bias", "attn.in_proj_weight", "attn.in_proj_bias",
                                           "attn.out_proj.weight", "attn.out_proj.bias", "ln_2.weight", "ln_2.bias",
                                           "mlp.c_fc.weight", "mlp.c_fc.bias", "mlp.c_proj.weight", "mlp.c_proj.bias" };

static int load_block(clip_model *m, int i)
{
    const int W = m->cfg.width;
    clip_block *b = &m->blocks[i];
    char n[12][96];
    for (int k = 0; k < 12; k++) snprintf(n[k], sizeof n[k], "transformer.resblocks.%d.%s", i, BLOCK_PART[k]);
    return get_f32(m, n[0], 1, W, 0, &b->ln1_w) || get_f32(m, n[1], 1, W, 0, &b->ln1_b) ||
           get_f32(m, n[2], 2, 3 * W, W, &b->in_w) || get_f32(m, n[3], 1, 3 * W, 0, &b->in_b) ||
           get_f32(m, n[4], 2, W, W, &b->out_w) || get_f32(m, n[5], 1, W, 0, &b->out_b) ||
           get_f32(m, n[6], 1, W, 0, &b->ln2_w) || get_f32(m, n[7], 1, W, 0, &b->ln2_b) ||
           get_f32(m, n[8], 2, 4 * W, W, &b->fc_w) || get_f32(m, n[9], 1, 4 * W, 0, &b->fc_b) ||
           get_f32(m, n[10], 2, W, 4 * W, &b->proj_w) || get_f32(m, n[11], 1, W, 0, &b->proj_b)
               ? -1
               : 0;
}

/* Every tensor of the file must be one the model reads (a file of another model is refused). */
static int check_names(const clip_model *m)
{
    static const char *const top[6] = { "token_embedding.weight", "positional_embedding", "ln_final.weight",
                                        "ln_final.bias", "text_projection", CLIP_MERGES };
    for (int i = 0; i < m->st.n; i++) {
        const char *s = m->st.tensors[i].name;
        int known = 0;
        for (int k = 0; k < 6; k++) known |= !strcmp(s, top[k]);
        for (int l = 0; l < m->cfg.layers && !known; l++) {
            char pre[48];
            const int np = snprintf(pre, sizeof pre, "transformer.resblocks.%d.", l);
            if (strncmp(s, pre, (size_t)np)) continue;
            for (int k = 0; k < 12; k++) known |= !strcmp(s + np, BLOCK_PART[k]);
        }
        if (!known) {
            mola_error("%s: unexpected tensor %.200s (not part of the CLIP text encoder of this config)", m->st.path, s);
            return -1;
        }
    }
    return 0;
}

static int clip_setup(clip_model *m)
{
    clip_config *c = &m->cfg;
    if (read_config(c, &m->st) || check_names(m) || clip_tokenizer_from_st(&m->tok, &m->st)) return -1;
    if (c->vocab != m->tok.eot + 1) {
        mola_error("%s: clip_config vocab_size %d, but %d merges make a vocabulary of %d", m->st.path, c->vocab,
                   m->tok.n_merges, m->tok.eot + 1);
        return -1;
    }
    const int W = c->width;
    m->blocks = mola_calloc((size_t)c->layers, sizeof *m->blocks);
    if (!m->blocks) return -1;
    if (get_f32(m, "token_embedding.weight", 2, c->vocab, W, &m->tok_emb) ||
        get_f32(m, "positional_embedding", 2, c->context, W, &m->pos_emb) ||
        get_f32(m, "ln_final.weight", 1, W, 0, &m->lnf_w) || get_f32(m, "ln_final.bias", 1, W, 0, &m->lnf_b) ||
        get_f32(m, "text_projection", 2, W, c->embed, &m->text_proj))
        return -1;
    for (int i = 0; i < c->layers; i++)
        if (load_block(m, i)) return -1;
    return 0;
}

void clip_free(clip_model *m)
{
    clip_tokenizer_free(&m->tok);
    for (int i = 0; i < m->n_owned; i++) free(m->owned[i]);
    free(m->owned);
    free(m->blocks);
    st_close(&m->st);
    memset(m, 0, sizeof *m);
}

int clip_load(clip_model *m, const char *path)
{
    memset(m, 0, sizeof *m);
    if (st_open(&m->st, path)) return -1;
    if (clip_setup(m)) {
        clip_free(m);
        return -1;
    }
    return 0;
}

int clip_parse(clip_model *m, const uint8_t *buf, size_t n, const char *name)
{
    memset(m, 0, sizeof *m);
    if (st_parse(&m->st, buf, n, name)) return -1;
    if (clip_setup(m)) {
        clip_free(m);
        return -1;
    }
    return 0;
}

/* ---- forward ---------------------------------------------------------------- */

size_t clip_encode_buffer_size(const clip_config *c, int n)
{
    const size_t W = (size_t)c->width, N = (size_t)n;
    /* x, h, a (N, W) each, qkv (N, 3W), f (N, 4W), scores (N, N) */
    return N * W * 3 + N * 3 * W + N * 4 * W + attention_causal_buffer_size(n, c->heads);
}

static void add_rows(float *x, const float *y, size_t n)
{
    for (size_t i = 0; i < n; i++) x[i] += y[i];
}

/* One residual block on x (n, W); the last block computes rows q0..n-1 only. */
static void clip_block_forward(const clip_block *b, const clip_config *c, float *x, int n, int q0, float *s)
{
    const int W = c->width, M = n - q0;
    float *h = s, *a = h + (size_t)n * W, *qkv = a + (size_t)n * W, *f = qkv + (size_t)n * 3 * W;
    float *att = f + (size_t)n * 4 * W;
    float *xr = x + (size_t)q0 * W; // the rows kept: (M, W)
    layernorm(h, x, b->ln1_w, b->ln1_b, n, W, 1e-5f);               // h (n, W)
    linear(qkv, h, b->in_w, b->in_b, n, W, 3 * W);                  // qkv (n, 3W)
    attention_causal(a, qkv, n, W, c->heads, q0, att);              // a (M, W)
    linear(h, a, b->out_w, b->out_b, M, W, W);                      // h (M, W)
    add_rows(xr, h, (size_t)M * W);
    layernorm(h, xr, b->ln2_w, b->ln2_b, M, W, 1e-5f);              // h (M, W)
    linear(f, h, b->fc_w, b->fc_b, M, W, 4 * W);                    // f (M, 4W)
    quick_gelu(f, f, (size_t)M * 4 * W);
    linear(h, f, b->proj_w, b->proj_b, M, 4 * W, W);                // h (M, W)
    add_rows(xr, h, (size_t)M * W);
}

int clip_encode_tokens(const clip_model *m, float *out, const int32_t *ids, float *scratch)
{
    const clip_config *c = &m->cfg;
    const int W = c->width;
    int p = 0; /* text.argmax(dim=-1): the first position of the largest id */
    for (int i = 0; i < c->context; i++) {
        if (ids[i] < 0 || ids[i] >= c->vocab) {
            mola_error("%s: token id %d at position %d outside [0, %d)", m->st.path, (int)ids[i], i, c->vocab);
            return -1;
        }
        if (ids[i] > ids[p]) p = i;
    }
    const int n = p + 1;
    float *x = scratch, *s = scratch + (size_t)n * W; // x (n, W)
    for (int i = 0; i < n; i++) {
        const float *e = m->tok_emb + (size_t)ids[i] * W, *q = m->pos_emb + (size_t)i * W;
        for (int k = 0; k < W; k++) x[(size_t)i * W + k] = e[k] + q[k];
    }
    for (int l = 0; l < c->layers; l++) clip_block_forward(&m->blocks[l], c, x, n, l == c->layers - 1 ? p : 0, s);
    float *row = s; // (W)
    layernorm(row, x + (size_t)p * W, m->lnf_w, m->lnf_b, 1, W, 1e-5f);
    // out (E) = row (W) @ text_projection (W, E)
    cblas_sgemv(CblasRowMajor, CblasTrans, W, c->embed, 1.0f, m->text_proj, c->embed, row, 1, 0.0f, out, 1);
    return 0;
}

int clip_encode_text(const clip_model *m, float *out, int32_t *ids, const char *text, const char *flag)
{
    const clip_config *c = &m->cfg;
    int32_t *tk = mola_malloc((size_t)c->context * sizeof *tk);
    float *s = mola_malloc((clip_encode_buffer_size(c, c->context) + (size_t)c->width) * sizeof *s);
    int rc = -1;
    if (!tk || !s) goto done;
    int n = clip_tokenize(&m->tok, tk, c->context, text, strlen(text), flag);
    if (n < 0) goto done;
    if (n == 0) {
        mola_error("%s: blank caption (nothing left to encode after cleaning)", flag);
        goto done;
    }
    if (clip_encode_tokens(m, out, tk, s)) goto done;
    if (ids) memcpy(ids, tk, (size_t)c->context * sizeof *tk);
    rc = 0;
done:
    free(tk);
    free(s);
    return rc;
}
