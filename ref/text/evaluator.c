/* evaluator.c — the T2M evaluator's forward pass (see evaluator.h;
 * doc/model.md "Evaluator networks"). */
#include "evaluator.h"

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gru.h"
#include "io/io.h"
#include "kernels/kernels.h"
#include "io/util.h"

/* ---- config ----------------------------------------------------------- */

void evaluator_config_official(evaluator_config *c, int dataset)
{
    memset(c, 0, sizeof *c);
    c->dim_pose = dataset == 1 ? 247 : 259; /* 251 - 4 / 263 - 4: foot contacts dropped */
    c->movement_hidden = 512;
    c->movement_latent = 512;
    c->motion_hidden = 1024;
    c->word_dim = 300;
    c->pos_dim = 15;
    c->text_hidden = 512;
    c->coemb = 512;
    c->unit_length = 4;
    c->max_motion_len = 196;
    c->max_tokens = 22;
    c->vocab = 0;
}

const char *evaluator_config_check(const evaluator_config *c)
{
    const int big = 1 << 16;
#define RANGE(f, lo, hi)                                                                           \
    if (c->f < (lo) || c->f > (hi)) return #f " out of range"
    RANGE(dim_pose, 1, big);
    RANGE(movement_hidden, 1, big);
    RANGE(movement_latent, 1, big);
    RANGE(motion_hidden, 1, big);
    RANGE(word_dim, 1, big);
    RANGE(pos_dim, 1, big);
    RANGE(text_hidden, 1, big);
    RANGE(coemb, 1, big);
    RANGE(max_motion_len, 4, big);
    RANGE(max_tokens, 1, 4096);
    RANGE(vocab, 0, 1 << 22);
#undef RANGE
    if (c->unit_length != 4) return "unit_length must be 4 (two stride-2 convolutions)";
    if (c->max_motion_len % 4) return "max_motion_len must be a multiple of 4";
    return NULL;
}

/* ---- tensor table ------------------------------------------------------ */

typedef struct {
    evaluator_tensor *out;
    int max, n;
    size_t offset;
    float *params; /* when non-NULL, bind slots */
} table_ctx;

static void add(table_ctx *t, float **slot, const char *prefix, const char *name, int ndim, int64_t d0,
                int64_t d1, int64_t d2)
{
    int64_t shape[3] = { d0, d1, d2 };
    size_t size = 1;
    for (int i = 0; i < ndim; i++) size *= (size_t)shape[i];
    if (t->n < t->max) {
        evaluator_tensor *e = &t->out[t->n];
        snprintf(e->name, sizeof e->name, "%s%s", prefix, name);
        e->ndim = ndim;
        for (int i = 0; i < 3; i++) e->shape[i] = i < ndim ? shape[i] : 0;
        e->offset = t->offset;
        e->size = size;
    }
    if (slot) *slot = t->params ? t->params + t->offset : NULL;
    t->n++;
    t->offset += size;
}

static void add_gru(table_ctx *t, evaluator_gru g[2], const char *prefix, int In, int H)
{
    static const char *sfx[2] = { "", "_reverse" };
    char n[64];
    for (int d = 0; d < 2; d++) {
        snprintf(n, sizeof n, "gru.weight_ih_l0%s", sfx[d]);
        add(t, g ? &g[d].w_ih : NULL, prefix, n, 2, 3 * H, In, 0);
        snprintf(n, sizeof n, "gru.weight_hh_l0%s", sfx[d]);
        add(t, g ? &g[d].w_hh : NULL, prefix, n, 2, 3 * H, H, 0);
        snprintf(n, sizeof n, "gru.bias_ih_l0%s", sfx[d]);
        add(t, g ? &g[d].b_ih : NULL, prefix, n, 1, 3 * H, 0, 0);
        snprintf(n, sizeof n, "gru.bias_hh_l0%s", sfx[d]);
        add(t, g ? &g[d].b_hh : NULL, prefix, n, 1, 3 * H, 0, 0);
    }
}

static void add_head(table_ctx *t, evaluator_head *h, const char *prefix, int H, int C)
{
    add(t, h ? &h->lin1_w : NULL, prefix, "output_net.0.weight", 2, H, 2 * H, 0);
    add(t, h ? &h->lin1_b : NULL, prefix, "output_net.0.bias", 1, H, 0, 0);
    add(t, h ? &h->ln_w : NULL, prefix, "output_net.1.weight", 1, H, 0, 0);
    add(t, h ? &h->ln_b : NULL, prefix, "output_net.1.bias", 1, H, 0, 0);
    add(t, h ? &h->lin2_w : NULL, prefix, "output_net.3.weight", 2, C, H, 0);
    add(t, h ? &h->lin2_b : NULL, prefix, "output_net.3.bias", 1, C, 0, 0);
}

/* The one list of every tensor: names (official state-dict names under the
 * three prefixes), shapes, offsets, and optionally the weight pointers. */
static int build_table(const evaluator_config *c, evaluator_tensor *out, int max, evaluator_weights *w,
                       float *params)
{
    table_ctx t = { out, max, 0, 0, params };
    evaluator_weights dummy;
    if (!w) w = &dummy;
    const char *P = "movement_encoder.";
    add(&t, &w->conv1_w, P, "main.0.weight", 3, c->movement_hidden, c->dim_pose, 4);
    add(&t, &w->conv1_b, P, "main.0.bias", 1, c->movement_hidden, 0, 0);
    add(&t, &w->conv2_w, P, "main.3.weight", 3, c->movement_latent, c->movement_hidden, 4);
    add(&t, &w->conv2_b, P, "main.3.bias", 1, c->movement_latent, 0, 0);
    add(&t, &w->mov_w, P, "out_net.weight", 2, c->movement_latent, c->movement_latent, 0);
    add(&t, &w->mov_b, P, "out_net.bias", 1, c->movement_latent, 0, 0);
    P = "motion_encoder.";
    int H = c->motion_hidden;
    add(&t, &w->mot_h0, P, "hidden", 3, 2, 1, H);
    add(&t, &w->mot_in_w, P, "input_emb.weight", 2, H, c->movement_latent, 0);
    add(&t, &w->mot_in_b, P, "input_emb.bias", 1, H, 0, 0);
    add_gru(&t, w->mot_gru, P, H, H);
    add_head(&t, &w->mot_head, P, H, c->coemb);
    P = "text_encoder.";
    H = c->text_hidden;
    add(&t, &w->txt_h0, P, "hidden", 3, 2, 1, H);
    add(&t, &w->pos_w, P, "pos_emb.weight", 2, c->word_dim, c->pos_dim, 0);
    add(&t, &w->pos_b, P, "pos_emb.bias", 1, c->word_dim, 0, 0);
    add(&t, &w->txt_in_w, P, "input_emb.weight", 2, H, c->word_dim, 0);
    add(&t, &w->txt_in_b, P, "input_emb.bias", 1, H, 0, 0);
    add_gru(&t, w->txt_gru, P, H, H);
    add_head(&t, &w->txt_head, P, H, c->coemb);
    w->word_vectors = NULL;
    if (c->vocab > 0) add(&t, &w->word_vectors, "", "word_vectors", 2, c->vocab, c->word_dim, 0);
    return t.n;
}

int evaluator_tensors(const evaluator_config *c, evaluator_tensor *out, int max)
{
    return build_table(c, out, max, NULL, NULL);
}

void evaluator_weights_view(evaluator_weights *w, const evaluator_config *c, float *params)
{
    build_table(c, NULL, 0, w, params);
}

int64_t evaluator_param_count(const evaluator_config *c)
{
    evaluator_config nv = *c;
    nv.vocab = 0;
    int n = evaluator_tensors(&nv, NULL, 0);
    evaluator_tensor *t = malloc((size_t)n * sizeof *t);
    if (!t) return -1;
    evaluator_tensors(&nv, t, n);
    int64_t total = (int64_t)(t[n - 1].offset + t[n - 1].size);
    free(t);
    return total;
}

/* ---- lifetime ----------------------------------------------------------- */

void evaluator_free(evaluator *ev)
{
    if (!ev) return;
    free(ev->params);
    free(ev->tensors);
    free(ev->vocab_text);
    free(ev->vocab_words);
    memset(ev, 0, sizeof *ev);
}

int evaluator_init(evaluator *ev, const evaluator_config *c)
{
    memset(ev, 0, sizeof *ev);
    const char *bad = evaluator_config_check(c);
    if (bad) {
        mola_error("evaluator config: %s", bad);
        return -1;
    }
    ev->cfg = *c;
    ev->n_tensors = evaluator_tensors(c, NULL, 0);
    ev->tensors = mola_malloc((size_t)ev->n_tensors * sizeof *ev->tensors);
    if (!ev->tensors) return -1;
    evaluator_tensors(c, ev->tensors, ev->n_tensors);
    const evaluator_tensor *last = &ev->tensors[ev->n_tensors - 1];
    ev->n_params = last->offset + last->size;
    ev->params = mola_calloc(ev->n_params, sizeof(float));
    if (!ev->params) {
        evaluator_free(ev);
        return -1;
    }
    evaluator_weights_view(&ev->w, c, ev->params);
    return 0;
}

/* Shape of a required tensor, for reading the sizes out of a file. */
static const st_tensor *need(const safetensors *st, const char *name, int ndim)
{
    const st_tensor *t = st_find(st, name);
    if (!t) {
        mola_error("%s: missing tensor %s", st->path, name);
        return NULL;
    }
    if (t->ndim != ndim) {
        mola_error("%s: tensor %s has rank %d, expected %d", st->path, name, t->ndim, ndim);
        return NULL;
    }
    for (int i = 0; i < ndim; i++)
        if (t->shape[i] < 1 || t->shape[i] > (1 << 22)) {
            mola_error("%s: tensor %s has an unsupported shape", st->path, name);
            return NULL;
        }
    return t;
}

static int meta_int(const safetensors *st, const char *key, int dflt, int *out)
{
    const char *v = st_meta(st, key);
    if (!v) {
        *out = dflt;
        return 0;
    }
    char *end;
    long x = strtol(v, &end, 10);
    if (end == v || *end || x < 1 || x > INT_MAX / 8) {
        mola_error("%s: metadata %s = '%s' is not a positive integer", st->path, key, v);
        return -1;
    }
    *out = (int)x;
    return 0;
}

static int split_vocab(evaluator *ev, const char *text, const char *path)
{
    size_t n = strlen(text);
    ev->vocab_text = mola_malloc(n + 1);
    ev->vocab_words = mola_malloc((size_t)(ev->cfg.vocab > 0 ? ev->cfg.vocab : 1) * sizeof(char *));
    if (!ev->vocab_text || !ev->vocab_words) return -1;
    memcpy(ev->vocab_text, text, n + 1);
    int k = 0;
    char *p = ev->vocab_text;
    for (;;) {
        if (k >= ev->cfg.vocab) {
            mola_error("%s: metadata vocab has more than %d words (the rows of word_vectors)", path,
                       ev->cfg.vocab);
            return -1;
        }
        ev->vocab_words[k++] = p;
        char *nl = strchr(p, '\n');
        if (!nl) break;
        *nl = 0;
        p = nl + 1;
    }
    if (k != ev->cfg.vocab) {
        mola_error("%s: metadata vocab has %d words, word_vectors %d rows", path, k, ev->cfg.vocab);
        return -1;
    }
    return 0;
}

int evaluator_load(evaluator *ev, const char *path)
{
    memset(ev, 0, sizeof *ev);
    safetensors st;
    if (st_open(&st, path)) return -1;
    evaluator_config c;
    memset(&c, 0, sizeof c);
    const st_tensor *t;
    int rc = -1;
    if (!(t = need(&st, "movement_encoder.main.0.weight", 3))) goto done;
    c.movement_hidden = (int)t->shape[0];
    c.dim_pose = (int)t->shape[1];
    if (t->shape[2] != 4) {
        mola_error("%s: movement_encoder.main.0.weight has kernel %lld, expected 4", path, (long long)t->shape[2]);
        goto done;
    }
    if (!(t = need(&st, "movement_encoder.main.3.weight", 3))) goto done;
    c.movement_latent = (int)t->shape[0];
    if (!(t = need(&st, "motion_encoder.input_emb.weight", 2))) goto done;
    c.motion_hidden = (int)t->shape[0];
    if (!(t = need(&st, "motion_encoder.output_net.3.weight", 2))) goto done;
    c.coemb = (int)t->shape[0];
    if (!(t = need(&st, "text_encoder.pos_emb.weight", 2))) goto done;
    c.word_dim = (int)t->shape[0];
    c.pos_dim = (int)t->shape[1];
    if (!(t = need(&st, "text_encoder.input_emb.weight", 2))) goto done;
    c.text_hidden = (int)t->shape[0];
    if (st_find(&st, "word_vectors")) {
        if (!(t = need(&st, "word_vectors", 2))) goto done;
        c.vocab = (int)t->shape[0];
    }
    if (meta_int(&st, "max_motion_len", 196, &c.max_motion_len) || meta_int(&st, "max_tokens", 22, &c.max_tokens) ||
        meta_int(&st, "unit_length", 4, &c.unit_length))
        goto done;
    const char *bad = evaluator_config_check(&c);
    if (bad) {
        mola_error("%s: evaluator config: %s", path, bad);
        goto done;
    }
    if (evaluator_init(ev, &c)) goto done;
    for (int i = 0; i < ev->n_tensors; i++) {
        const evaluator_tensor *e = &ev->tensors[i];
        float *data;
        if (st_get_f32(&st, e->name, e->ndim, e->shape, &data)) goto done;
        memcpy(ev->params + e->offset, data, e->size * sizeof(float));
        free(data);
    }
    const char *vocab = st_meta(&st, "vocab");
    if (vocab && c.vocab == 0) {
        mola_error("%s: metadata vocab without a word_vectors tensor", path);
        goto done;
    }
    if (vocab && split_vocab(ev, vocab, path)) goto done;
    rc = 0;
done:
    st_close(&st);
    if (rc) evaluator_free(ev);
    return rc;
}

int evaluator_save(const evaluator *ev, const char *path)
{
    st_writer *w = st_writer_new();
    if (!w) return -1;
    int rc = -1;
    char num[32];
    for (int i = 0; i < ev->n_tensors; i++) {
        const evaluator_tensor *e = &ev->tensors[i];
        if (st_writer_add(w, e->name, NPY_F32, e->ndim, e->shape, ev->params + e->offset)) goto done;
    }
    if (st_writer_meta(w, "format", "mola-evaluator")) goto done;
    snprintf(num, sizeof num, "%d", ev->cfg.max_motion_len);
    if (st_writer_meta(w, "max_motion_len", num)) goto done;
    snprintf(num, sizeof num, "%d", ev->cfg.max_tokens);
    if (st_writer_meta(w, "max_tokens", num)) goto done;
    snprintf(num, sizeof num, "%d", ev->cfg.unit_length);
    if (st_writer_meta(w, "unit_length", num)) goto done;
    if (ev->vocab_words) {
        strbuf b = { 0 };
        for (int i = 0; i < ev->cfg.vocab; i++) sb_printf(&b, i ? "\n%s" : "%s", ev->vocab_words[i]);
        int bad = b.failed || st_writer_meta(w, "vocab", b.buf ? b.buf : "");
        if (b.failed) mola_error("%s: out of memory", path);
        sb_free(&b);
        if (bad) goto done;
    }
    rc = st_writer_save(w, path);
done:
    st_writer_free(w);
    return rc;
}

int evaluator_word_index(const evaluator *ev, const char *word)
{
    if (!ev->vocab_words) return -1;
    for (int i = 0; i < ev->cfg.vocab; i++)
        if (!strcmp(ev->vocab_words[i], word)) return i;
    return -1;
}

/* ---- activations ------------------------------------------------------ */

static int gru_acts_init(evaluator_gru_acts *g, int B, int S, int H)
{
    g->xg = mola_malloc((size_t)B * S * 3 * H * sizeof(float));
    g->hg = mola_malloc((size_t)S * B * 3 * H * sizeof(float));
    g->gates = mola_malloc((size_t)S * B * 3 * H * sizeof(float));
    g->h = mola_malloc((size_t)(S + 1) * B * H * sizeof(float));
    g->hbuf = mola_malloc((size_t)B * H * sizeof(float));
    g->gbuf = mola_malloc((size_t)B * 3 * H * sizeof(float));
    return g->xg && g->hg && g->gates && g->h && g->hbuf && g->gbuf ? 0 : -1;
}

static void gru_acts_free(evaluator_gru_acts *g)
{
    free(g->xg);
    free(g->hg);
    free(g->gates);
    free(g->h);
    free(g->hbuf);
    free(g->gbuf);
}

static int head_acts_init(evaluator_head_acts *h, int B, int H)
{
    h->cat = mola_malloc((size_t)B * 2 * H * sizeof(float));
    h->lin1 = mola_malloc((size_t)B * H * sizeof(float));
    h->ln = mola_malloc((size_t)B * H * sizeof(float));
    h->act = mola_malloc((size_t)B * H * sizeof(float));
    return h->cat && h->lin1 && h->ln && h->act ? 0 : -1;
}

static void head_acts_free(evaluator_head_acts *h)
{
    free(h->cat);
    free(h->lin1);
    free(h->ln);
    free(h->act);
}

static int check_batch(int B)
{
    if (B < 1 || B > EVAL_MAX_BATCH) {
        mola_error("evaluator: batch %d not in 1..%d", B, EVAL_MAX_BATCH);
        return -1;
    }
    return 0;
}

void evaluator_motion_acts_free(evaluator_motion_acts *a)
{
    free(a->inp);
    free(a->conv1);
    free(a->act1);
    free(a->conv2);
    free(a->act2);
    free(a->movement);
    free(a->emb);
    gru_acts_free(&a->gru[0]);
    gru_acts_free(&a->gru[1]);
    head_acts_free(&a->head);
    free(a->scratch);
    memset(a, 0, sizeof *a);
}

int evaluator_motion_acts_init(evaluator_motion_acts *a, const evaluator_config *c, int B)
{
    memset(a, 0, sizeof *a);
    if (check_batch(B)) return -1;
    a->B = B;
    a->Tc = c->max_motion_len;
    a->S = a->Tc / 4;
    size_t T2 = (size_t)a->Tc / 2, T4 = (size_t)a->S, H = (size_t)c->motion_hidden;
    size_t sc1 = conv1d_buffer_size(c->dim_pose, 1, a->Tc, 4, 2, 1, 1);
    size_t sc2 = conv1d_buffer_size(c->movement_hidden, 1, (int)T2, 4, 2, 1, 1);
    a->inp = mola_malloc((size_t)B * c->dim_pose * a->Tc * sizeof(float));
    a->conv1 = mola_malloc((size_t)B * c->movement_hidden * T2 * sizeof(float));
    a->act1 = mola_malloc((size_t)B * c->movement_hidden * T2 * sizeof(float));
    a->conv2 = mola_malloc((size_t)B * c->movement_latent * T4 * sizeof(float));
    a->act2 = mola_malloc((size_t)B * c->movement_latent * T4 * sizeof(float));
    a->movement = mola_malloc((size_t)B * c->movement_latent * T4 * sizeof(float));
    a->emb = mola_malloc((size_t)B * T4 * H * sizeof(float));
    a->scratch = mola_malloc((sc1 > sc2 ? sc1 : sc2) * sizeof(float) + sizeof(float));
    int ok = a->inp && a->conv1 && a->act1 && a->conv2 && a->act2 && a->movement && a->emb && a->scratch;
    if (!ok || gru_acts_init(&a->gru[0], B, a->S, (int)H) || gru_acts_init(&a->gru[1], B, a->S, (int)H) ||
        head_acts_init(&a->head, B, (int)H)) {
        evaluator_motion_acts_free(a);
        return -1;
    }
    return 0;
}

void evaluator_text_acts_free(evaluator_text_acts *a)
{
    free(a->x);
    free(a->emb);
    gru_acts_free(&a->gru[0]);
    gru_acts_free(&a->gru[1]);
    head_acts_free(&a->head);
    memset(a, 0, sizeof *a);
}

int evaluator_text_acts_init(evaluator_text_acts *a, const evaluator_config *c, int B)
{
    memset(a, 0, sizeof *a);
    if (check_batch(B)) return -1;
    a->B = B;
    a->L = c->max_tokens;
    int H = c->text_hidden;
    a->x = mola_malloc((size_t)B * a->L * c->word_dim * sizeof(float));
    a->emb = mola_malloc((size_t)B * a->L * H * sizeof(float));
    if (!a->x || !a->emb || gru_acts_init(&a->gru[0], B, a->L, H) || gru_acts_init(&a->gru[1], B, a->L, H) ||
        head_acts_init(&a->head, B, H)) {
        evaluator_text_acts_free(a);
        return -1;
    }
    return 0;
}

/* ---- forward pieces ----------------------------------------------------- */

/* The BiGRU (gru_bi_forward) lives in gru.c, shared with the text encoder and
 * its backward pass. */

/* out (B, C) = Linear(LeakyReLU(LayerNorm(Linear(cat (B, 2H))))). */
static void head_forward(evaluator_head_acts *a, float *out, const evaluator_head *w, int B, int H, int C)
{
    linear(a->lin1, a->cat, w->lin1_w, w->lin1_b, B, 2 * H, H);
    layernorm(a->ln, a->lin1, w->ln_w, w->ln_b, B, H, EVAL_LN_EPS);
    leaky_relu(a->act, a->ln, (size_t)B * H, EVAL_LEAKY_SLOPE);
    linear(out, a->act, w->lin2_w, w->lin2_b, B, H, C);
}

int evaluator_motion_forward(const evaluator *ev, evaluator_motion_acts *a, float *out, const float *motion,
                             const int *lens, int B, int T, int Dm)
{
    const evaluator_config *c = &ev->cfg;
    const evaluator_weights *w = &ev->w;
    if (B < 1 || B > a->B || a->Tc != c->max_motion_len) {
        mola_error("motion evaluator: batch %d exceeds the activations' %d", B, a->B);
        return -1;
    }
    if (T < 1 || T > c->max_motion_len || Dm < c->dim_pose) {
        mola_error("motion evaluator: motion (%d frames, %d features) must have at most %d frames and at least "
                   "%d features",
                   T, Dm, c->max_motion_len, c->dim_pose);
        return -1;
    }
    for (int b = 0; b < B; b++) {
        if (lens[b] < c->unit_length || lens[b] > T) {
            mola_error("motion evaluator: motion %d: length %d not in [%d, %d]", b, lens[b], c->unit_length, T);
            return -1;
        }
        a->steps[b] = lens[b] / c->unit_length;
    }
    const int P = c->dim_pose, Hm = c->movement_hidden, L = c->movement_latent, H = c->motion_hidden;
    const int Tc = a->Tc, T2 = Tc / 2, T4 = Tc / 4;
    for (int b = 0; b < B; b++) {
        float *inp = a->inp + (size_t)b * P * Tc;        // (P, Tc)
        float *conv1 = a->conv1 + (size_t)b * Hm * T2;   // (Hm, Tc/2)
        float *act1 = a->act1 + (size_t)b * Hm * T2;     // (Hm, Tc/2)
        float *conv2 = a->conv2 + (size_t)b * L * T4;    // (L, Tc/4)
        float *act2 = a->act2 + (size_t)b * T4 * L;      // (Tc/4, L)
        const float *m = motion + (size_t)b * T * Dm;    // (T, Dm)
        /* channel-major, frames >= lens[b] and the padding to Tc zero */
        for (int ch = 0; ch < P; ch++)
            for (int t = 0; t < Tc; t++) inp[(size_t)ch * Tc + t] = t < lens[b] ? m[(size_t)t * Dm + ch] : 0.0f;
        conv1d(conv1, inp, w->conv1_w, w->conv1_b, P, 1, Tc, Hm, 4, 2, 1, 1, a->scratch);
        leaky_relu(act1, conv1, (size_t)Hm * T2, EVAL_LEAKY_SLOPE);
        conv1d(conv2, act1, w->conv2_w, w->conv2_b, Hm, 1, T2, L, 4, 2, 1, 1, a->scratch);
        for (int ch = 0; ch < L; ch++)
            for (int t = 0; t < T4; t++) {
                float v = conv2[(size_t)ch * T4 + t];
                act2[(size_t)t * L + ch] = v > 0 ? v : EVAL_LEAKY_SLOPE * v;
            }
    }
    // movement (B*T4, L) = per-frame Linear; emb (B*T4, H) = input_emb
    linear(a->movement, a->act2, w->mov_w, w->mov_b, B * T4, L, L);
    linear(a->emb, a->movement, w->mot_in_w, w->mot_in_b, B * T4, L, H);
    gru_bi_forward(a->gru, a->head.cat, w->mot_gru, w->mot_h0, a->emb, a->steps, B, T4, H, H);
    head_forward(&a->head, out, &w->mot_head, B, H, c->coemb);
    return 0;
}

int evaluator_text_forward(const evaluator *ev, evaluator_text_acts *a, float *out, const float *word_emb,
                           const float *pos_onehot, const int *cap_lens, int B, int L)
{
    const evaluator_config *c = &ev->cfg;
    const evaluator_weights *w = &ev->w;
    if (B < 1 || B > a->B || L < 1 || L > a->L) {
        mola_error("text evaluator: batch %d x %d tokens exceeds the activations' %d x %d", B, L, a->B, a->L);
        return -1;
    }
    for (int b = 0; b < B; b++) {
        if (cap_lens[b] < 1 || cap_lens[b] > L) {
            mola_error("text evaluator: text %d: %d tokens not in [1, %d]", b, cap_lens[b], L);
            return -1;
        }
        a->steps[b] = cap_lens[b];
    }
    const int W = c->word_dim, Pd = c->pos_dim, H = c->text_hidden, Lc = a->L;
    for (int b = 0; b < B; b++) {
        float *x = a->x + (size_t)b * Lc * W; // (Lc, W)
        int n = cap_lens[b];
        // x (n, W) = pos_onehot @ pos_w^T + pos_b, then + word vectors
        linear(x, pos_onehot + (size_t)b * L * Pd, w->pos_w, w->pos_b, n, Pd, W);
        const float *we = word_emb + (size_t)b * L * W;
        for (size_t i = 0; i < (size_t)n * W; i++) x[i] += we[i];
        linear(a->emb + (size_t)b * Lc * H, x, w->txt_in_w, w->txt_in_b, n, W, H);
    }
    gru_bi_forward(a->gru, a->head.cat, w->txt_gru, w->txt_h0, a->emb, a->steps, B, Lc, H, H);
    head_forward(&a->head, out, &w->txt_head, B, H, c->coemb);
    return 0;
}

int evaluator_text_forward_ids(const evaluator *ev, evaluator_text_acts *a, float *out, const int *word_ids,
                               const int *pos_ids, const int *cap_lens, int B, int L)
{
    const evaluator_config *c = &ev->cfg;
    if (!ev->w.word_vectors) {
        mola_error("text evaluator: the model file has no word_vectors table");
        return -1;
    }
    if (B < 1 || B > a->B || L < 1 || L > a->L) {
        mola_error("text evaluator: batch %d x %d tokens exceeds the activations' %d x %d", B, L, a->B, a->L);
        return -1;
    }
    const int W = c->word_dim, Pd = c->pos_dim;
    float *we = mola_calloc((size_t)B * L * W, sizeof(float));  // (B, L, W)
    float *po = mola_calloc((size_t)B * L * Pd, sizeof(float)); // (B, L, Pd)
    int rc = -1;
    if (!we || !po) goto done;
    for (int b = 0; b < B; b++) {
        int n = cap_lens[b] < L ? cap_lens[b] : L;
        for (int t = 0; t < n; t++) {
            int id = word_ids[b * L + t], p = pos_ids[b * L + t];
            if (id < 0 || id >= c->vocab || p < 0 || p >= Pd) {
                mola_error("text evaluator: text %d token %d: word %d / pos %d out of range (vocab %d, %d classes)",
                           b, t, id, p, c->vocab, Pd);
                goto done;
            }
            memcpy(we + ((size_t)b * L + t) * W, ev->w.word_vectors + (size_t)id * W, (size_t)W * sizeof(float));
            po[((size_t)b * L + t) * Pd + p] = 1.0f;
        }
    }
    rc = evaluator_text_forward(ev, a, out, we, po, cap_lens, B, L);
done:
    free(we);
    free(po);
    return rc;
}
