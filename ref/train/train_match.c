/* train_match.c — contrastive text-motion training of a T2M-structured
 * evaluator (see train_match.h). */
#include "train_match.h"

#include <cblas.h>
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "checkpoint.h"
#include "text/gru.h"
#include "kernels/kernels.h"
#include "grad/kernels_backward.h"
#include "eval/metrics.h"
#include "optim.h"
#include "text/textenc.h"
#include "train_common.h"
#include "io/util.h"

/* ---- loss ---------------------------------------------------------------- */

double tm_infonce(float *dt, float *dm, const float *text, const float *motion, const int *group, int B, int D,
                  double tau)
{
    double *lg = malloc(sizeof(double) * (size_t)B * B * 2); // (B, B) logits, (B, B) d loss / d logits
    if (!lg) return NAN;
    double *G = lg + (size_t)B * B;
    for (int i = 0; i < B; i++)
        for (int j = 0; j < B; j++) {
            double s = 0;
            for (int k = 0; k < D; k++) {
                double d = (double)text[(size_t)i * D + k] - motion[(size_t)j * D + k];
                s += d * d;
            }
            int masked = i != j && group && group[i] == group[j];
            lg[(size_t)i * B + j] = masked ? -INFINITY : -s / tau;
            G[(size_t)i * B + j] = 0;
        }
    double loss = 0, w = 1.0 / (2.0 * B);
    for (int pass = 0; pass < 2; pass++) /* 0: rows (text -> motions), 1: columns (motion -> texts) */
        for (int i = 0; i < B; i++) {
            double mx = -INFINITY;
            for (int j = 0; j < B; j++) {
                double v = pass ? lg[(size_t)j * B + i] : lg[(size_t)i * B + j];
                if (v > mx) mx = v;
            }
            double z = 0;
            for (int j = 0; j < B; j++) z += exp((pass ? lg[(size_t)j * B + i] : lg[(size_t)i * B + j]) - mx);
            double lse = mx + log(z);
            loss += w * (lse - lg[(size_t)i * B + i]);
            for (int j = 0; j < B; j++) {
                size_t ij = pass ? (size_t)j * B + i : (size_t)i * B + j;
                G[ij] += w * (exp(lg[ij] - lse) - (i == j));
            }
        }
    /* l_ij = -|t_i - m_j|^2 / tau: dt_i = sum_j G_ij (-2/tau)(t_i - m_j), dm_j = sum_i G_ij (2/tau)(t_i - m_j) */
    for (int i = 0; i < B; i++)
        for (int k = 0; k < D; k++) {
            double st = 0, sm = 0;
            for (int j = 0; j < B; j++) {
                st += G[(size_t)i * B + j] * ((double)text[(size_t)i * D + k] - motion[(size_t)j * D + k]);
                sm += G[(size_t)j * B + i] * ((double)text[(size_t)j * D + k] - motion[(size_t)i * D + k]);
            }
            dt[(size_t)i * D + k] = (float)(-2.0 / tau * st);
            dm[(size_t)i * D + k] = (float)(2.0 / tau * sm);
        }
    free(lg);
    return loss;
}

/* ---- backward ------------------------------------------------------------ */

/* Backward of head_forward (evaluator.c): out = lin2(leaky(LN(lin1(cat)))).
 * dcat (B, 2H) accumulated; scratch 3 (B, H). */
static int head_backward(float *dcat, evaluator_head *g, const evaluator_head *w, const evaluator_head_acts *a,
                         const float *dout, int B, int H, int C)
{
    float *dact = mola_calloc((size_t)3 * B * H, sizeof(float));
    if (!dact) return -1;
    float *dln = dact + (size_t)B * H, *dlin1 = dln + (size_t)B * H;
    linear_backward(dact, g->lin2_w, g->lin2_b, dout, a->act, w->lin2_w, B, H, C);
    leaky_relu_backward(dln, dact, a->ln, (size_t)B * H, EVAL_LEAKY_SLOPE);
    layernorm_backward(dlin1, g->ln_w, g->ln_b, dln, a->lin1, w->ln_w, B, H, EVAL_LN_EPS);
    linear_backward(dcat, g->lin1_w, g->lin1_b, dlin1, a->cat, w->lin1_w, B, 2 * H, H);
    free(dact);
    return 0;
}

int tm_text_backward(const evaluator *ev, const evaluator_text_acts *a, evaluator_weights *g, float *dword,
                     const float *dout, const float *pos_onehot, int B, int L)
{
    const evaluator_config *c = &ev->cfg;
    const evaluator_weights *w = &ev->w;
    const int W = c->word_dim, Pd = c->pos_dim, H = c->text_hidden, Lc = a->L;
    float *dcat = mola_calloc((size_t)B * 2 * H, sizeof(float));        // (B, 2H)
    float *demb = mola_calloc((size_t)B * Lc * H, sizeof(float));       // (B, Lc, H)
    float *dx = mola_calloc((size_t)Lc * W, sizeof(float));             // (Lc, W) one row's
    int rc = -1;
    if (!dcat || !demb || !dx) goto done;
    if (head_backward(dcat, &g->txt_head, &w->txt_head, &a->head, dout, B, H, c->coemb)) goto done;
    if (gru_bi_backward(demb, g->txt_gru, g->txt_h0, dcat, a->gru, w->txt_gru, a->emb, a->steps, B, Lc, H, H))
        goto done;
    for (int b = 0; b < B; b++) {
        int n = a->steps[b];
        memset(dx, 0, (size_t)Lc * W * sizeof(float));
        linear_backward(dx, g->txt_in_w, g->txt_in_b, demb + (size_t)b * Lc * H, a->x + (size_t)b * Lc * W,
                        w->txt_in_w, n, W, H);
        /* x = word_emb + pos_emb(one-hot): the same gradient reaches both */
        linear_backward(NULL, g->pos_w, g->pos_b, dx, pos_onehot + (size_t)b * L * Pd, w->pos_w, n, Pd, W);
        if (dword)
            for (size_t i = 0; i < (size_t)n * W; i++) dword[(size_t)b * L * W + i] += dx[i];
    }
    rc = 0;
done:
    free(dcat);
    free(demb);
    free(dx);
    return rc;
}

int tm_motion_backward(const evaluator *ev, const evaluator_motion_acts *a, evaluator_weights *g, const float *dout,
                       int B)
{
    const evaluator_config *c = &ev->cfg;
    const evaluator_weights *w = &ev->w;
    const int P = c->dim_pose, Hm = c->movement_hidden, L = c->movement_latent, H = c->motion_hidden;
    const int Tc = a->Tc, T2 = Tc / 2, T4 = Tc / 4;
    size_t sc1 = conv1d_buffer_size(P, 1, Tc, 4, 2, 1, 1), sc2 = conv1d_buffer_size(Hm, 1, T2, 4, 2, 1, 1);
    float *dcat = mola_calloc((size_t)B * 2 * H, sizeof(float));     // (B, 2H)
    float *demb = mola_calloc((size_t)B * T4 * H, sizeof(float));    // (B, T4, H)
    float *dmov = mola_calloc((size_t)B * T4 * L, sizeof(float));    // (B*T4, L)
    float *dact2 = mola_calloc((size_t)B * T4 * L, sizeof(float));   // (B*T4, L)
    float *dconv2 = mola_calloc((size_t)L * T4, sizeof(float));      // (L, T4) one row's
    float *dact1 = mola_calloc((size_t)Hm * T2, sizeof(float));      // (Hm, T2)
    float *dconv1 = mola_calloc((size_t)Hm * T2, sizeof(float));     // (Hm, T2)
    float *scratch = mola_malloc(((sc1 > sc2 ? sc1 : sc2) + 1) * sizeof(float));
    int rc = -1;
    if (!dcat || !demb || !dmov || !dact2 || !dconv2 || !dact1 || !dconv1 || !scratch) goto done;
    if (head_backward(dcat, &g->mot_head, &w->mot_head, &a->head, dout, B, H, c->coemb)) goto done;
    if (gru_bi_backward(demb, g->mot_gru, g->mot_h0, dcat, a->gru, w->mot_gru, a->emb, a->steps, B, T4, H, H))
        goto done;
    linear_backward(dmov, g->mot_in_w, g->mot_in_b, demb, a->movement, w->mot_in_w, B * T4, L, H);
    linear_backward(dact2, g->mov_w, g->mov_b, dmov, a->act2, w->mov_w, B * T4, L, L);
    for (int b = 0; b < B; b++) {
        const float *conv2 = a->conv2 + (size_t)b * L * T4; // (L, T4)
        const float *da = dact2 + (size_t)b * T4 * L;       // (T4, L)
        for (int ch = 0; ch < L; ch++)
            for (int t = 0; t < T4; t++) {
                float v = conv2[(size_t)ch * T4 + t];
                dconv2[(size_t)ch * T4 + t] = da[(size_t)t * L + ch] * (v > 0 ? 1.0f : EVAL_LEAKY_SLOPE);
            }
        memset(dact1, 0, (size_t)Hm * T2 * sizeof(float));
        memset(dconv1, 0, (size_t)Hm * T2 * sizeof(float));
        conv1d_backward(dact1, g->conv2_w, g->conv2_b, dconv2, a->act1 + (size_t)b * Hm * T2, w->conv2_w, Hm, 1, T2, L,
                        4, 2, 1, 1, scratch);
        leaky_relu_backward(dconv1, dact1, a->conv1 + (size_t)b * Hm * T2, (size_t)Hm * T2, EVAL_LEAKY_SLOPE);
        conv1d_backward(NULL, g->conv1_w, g->conv1_b, dconv1, a->inp + (size_t)b * P * Tc, w->conv1_w, P, 1, Tc, Hm, 4,
                        2, 1, 1, scratch);
    }
    rc = 0;
done:
    free(dcat);
    free(demb);
    free(dmov);
    free(dact2);
    free(dconv2);
    free(dact1);
    free(dconv1);
    free(scratch);
    return rc;
}

/* ---- initialisation ------------------------------------------------------ */

static double rng_normal(ds_rng *r)
{
    double u1 = ds_rng_uniform(r), u2 = ds_rng_uniform(r);
    if (u1 < 1e-300) u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

void tm_init_weights(evaluator *ev, uint64_t seed)
{
    ds_rng r;
    ds_rng_seed(&r, seed ^ 0x6d617463685f696eull); /* "match_in" */
    const evaluator_config *c = &ev->cfg;
    for (int i = 0; i < ev->n_tensors; i++) {
        const evaluator_tensor *e = &ev->tensors[i];
        float *p = ev->params + e->offset;
        const char *nm = e->name;
        int is_bias = strstr(nm, "bias") != NULL;
        double fan;
        if (strstr(nm, "output_net.1.")) { /* LayerNorm */
            for (size_t k = 0; k < e->size; k++) p[k] = is_bias ? 0.0f : 1.0f;
            continue;
        }
        if (!strcmp(nm, "word_vectors")) {
            for (size_t k = 0; k < e->size; k++) p[k] = (float)(0.5 * rng_normal(&r));
            continue;
        }
        if (strstr(nm, ".hidden")) {
            for (size_t k = 0; k < e->size; k++) p[k] = (float)(0.1 * rng_normal(&r));
            continue;
        }
        if (strstr(nm, ".gru."))
            fan = strncmp(nm, "motion_", 7) ? c->text_hidden : c->motion_hidden; /* torch: 1/sqrt(hidden) */
        else {
            /* Linear / conv: fan_in of the weight (bias uses the weight's) */
            const evaluator_tensor *wt = is_bias ? e - 1 : e;
            fan = (double)wt->shape[1] * (wt->ndim == 3 ? (double)wt->shape[2] : 1.0);
        }
        double bound = 1.0 / sqrt(fan);
        for (size_t k = 0; k < e->size; k++) p[k] = (float)((2.0 * ds_rng_uniform(&r) - 1.0) * bound);
    }
}

/* ---- data ---------------------------------------------------------------- */

/* One batch: motions (B, Tm, C) with lens, the token sequences and their
 * word-vector / one-hot inputs, and caption groups for the loss mask. */
typedef struct {
    int B, Tm, C, L, W, Pd;
    float *motion;   /* (B, Tm, C) */
    int *lens;       /* (B) */
    int *ids, *pos;  /* (B, L) */
    int *cap_lens;   /* (B) */
    int *group;      /* (B) */
    float *word_emb; /* (B, L, W) */
    float *onehot;   /* (B, L, Pd) */
    const ds_caption **caps;
} batch;

static int batch_init(batch *bt, const evaluator_config *c, int B, int C)
{
    memset(bt, 0, sizeof *bt);
    bt->B = B;
    bt->Tm = c->max_motion_len;
    bt->C = C;
    bt->L = c->max_tokens;
    bt->W = c->word_dim;
    bt->Pd = c->pos_dim;
    bt->motion = mola_malloc((size_t)B * bt->Tm * C * sizeof(float));
    bt->lens = mola_malloc((size_t)B * sizeof(int));
    bt->ids = mola_malloc((size_t)B * bt->L * sizeof(int));
    bt->pos = mola_malloc((size_t)B * bt->L * sizeof(int));
    bt->cap_lens = mola_malloc((size_t)B * sizeof(int));
    bt->group = mola_malloc((size_t)B * sizeof(int));
    bt->word_emb = mola_malloc((size_t)B * bt->L * bt->W * sizeof(float));
    bt->onehot = mola_malloc((size_t)B * bt->L * bt->Pd * sizeof(float));
    bt->caps = mola_malloc((size_t)B * sizeof *bt->caps);
    return bt->motion && bt->lens && bt->ids && bt->pos && bt->cap_lens && bt->group && bt->word_emb && bt->onehot &&
                   bt->caps
               ? 0
               : -1;
}

static void batch_free(batch *bt)
{
    free(bt->motion);
    free(bt->lens);
    free(bt->ids);
    free(bt->pos);
    free(bt->cap_lens);
    free(bt->group);
    free(bt->word_emb);
    free(bt->onehot);
    free(bt->caps);
}

/* Token inputs of item b from its caption. */
static void batch_tokens(batch *bt, const evaluator *ev, int b)
{
    int n_unk;
    const ds_caption *cap = bt->caps[b];
    int *ids = bt->ids + (size_t)b * bt->L, *pos = bt->pos + (size_t)b * bt->L;
    bt->cap_lens[b] = textenc_sequence(ids, pos, ev, cap->tokens, cap->n_tokens, &n_unk, NULL, 0);
    float *we = bt->word_emb + (size_t)b * bt->L * bt->W, *oh = bt->onehot + (size_t)b * bt->L * bt->Pd;
    memset(oh, 0, (size_t)bt->L * bt->Pd * sizeof(float));
    for (int t = 0; t < bt->L; t++) {
        memcpy(we + (size_t)t * bt->W, ev->w.word_vectors + (size_t)ids[t] * bt->W, (size_t)bt->W * sizeof(float));
        oh[(size_t)t * bt->Pd + pos[t]] = 1.0f;
    }
    bt->group[b] = b;
    for (int j = 0; j < b; j++)
        if (!strcmp(bt->caps[j]->text, cap->text)) {
            bt->group[b] = bt->group[j];
            break;
        }
}

/* The vocabulary of a split's captions into ev's vocab_text / vocab_words
 * (ids: unk, sos, eos, then by count). */
static int build_vocab(char **text_out, char ***words_out, int *n_out, const dataset *ds)
{
    text_vocab v;
    if (vocab_init(&v)) return -1;
    for (int i = 0; i < ds->n_clips; i++)
        for (int k = 0; k < ds->clips[i].n_captions; k++) {
            const ds_caption *cp = &ds->clips[i].captions[k];
            for (int t = 0; t < cp->n_tokens; t++)
                if (vocab_count(&v, cp->tokens[t].word)) {
                    vocab_free(&v);
                    return -1;
                }
        }
    if (vocab_finish(&v, 1)) {
        vocab_free(&v);
        return -1;
    }
    size_t len = 0;
    for (int i = 0; i < v.n; i++) len += strlen(v.words[i]) + 1;
    char *text = mola_malloc(len + 1);
    char **words = mola_malloc((size_t)v.n * sizeof(char *));
    if (!text || !words) {
        free(text);
        free(words);
        vocab_free(&v);
        return -1;
    }
    size_t k = 0;
    for (int i = 0; i < v.n; i++) {
        words[i] = text + k;
        size_t l = strlen(v.words[i]);
        memcpy(text + k, v.words[i], l + 1);
        k += l + 1;
    }
    *text_out = text;
    *words_out = words;
    *n_out = v.n;
    vocab_free(&v);
    return 0;
}

/* ---- training ------------------------------------------------------------ */

void tm_defaults(tm_options *o)
{
    memset(o, 0, sizeof *o);
    evaluator_config_official(&o->cfg, 0);
    o->split = "train";
    o->stage = "evaluator";
    o->iters = 2000;
    o->batch = 64;
    o->lr = 1e-3;
    o->weight_decay = 0.0;
    o->tau = 1.0;
    o->clip = 1.0;
    o->warmup = 50;
    o->seed = 1;
    o->threads = 2;
}

static void describe(char *buf, size_t n, const tm_options *o)
{
    const evaluator_config *c = &o->cfg;
    snprintf(buf, n,
             "stage %s sizes %d %d %d %d %d %d %d %d batch %d lr %.17g wd %.17g tau %.17g clip %.17g warmup %ld seed "
             "%" PRIu64 " split %s max_clips %ld",
             o->stage, c->dim_pose, c->movement_hidden, c->movement_latent, c->motion_hidden, c->word_dim,
             c->text_hidden, c->coemb, c->max_motion_len, o->batch, o->lr, o->weight_decay, o->tau, o->clip, o->warmup,
             o->seed, o->split, o->max_clips);
}

static int load_split(dataset *ds, const char *dir, const char *split, long max_clips)
{
    ds_options dopt;
    memset(&dopt, 0, sizeof dopt);
    dopt.root = dir;
    dopt.split = split;
    dopt.normalize = 1;
    dopt.quiet = 1;
    dopt.max_clips = max_clips;
    return ds_load(ds, &dopt);
}

int tm_split_clips(const char *data_dir, const char *split, int *n_clips)
{
    dataset ds;
    if (load_split(&ds, data_dir, split, 0)) return -1;
    *n_clips = ds.n_clips;
    ds_free(&ds);
    return 0;
}

static const char LOG_HEADER[] = "iter\tlr\tloss\n";

static int save_ckpt(const char *path, param_set *ps, adamw *opt, long it, const ds_rng *rng, const char *stage,
                     const char *desc)
{
    char its[32], rs[32];
    snprintf(its, sizeof its, "%ld", it);
    snprintf(rs, sizeof rs, "%" PRIu64, rng->s);
    ckpt_meta meta[] = { { "stage", stage }, { "iteration", its }, { "rng", rs }, { "train", desc } };
    return ckpt_save(path, ps, opt, meta, 4);
}

int train_match(const tm_options *o, evaluator *ev, tm_result *res)
{
    tm_result rdummy;
    if (!res) res = &rdummy;
    memset(res, 0, sizeof *res);
    memset(ev, 0, sizeof *ev);
    if (o->batch < 2 || o->batch > EVAL_MAX_BATCH || o->iters < 0 || !(o->tau > 0) || !(o->lr >= 0)) {
        mola_error("bad training options (batch %d: 2..%d, tau %g > 0)", o->batch, EVAL_MAX_BATCH, o->tau);
        return -1;
    }
    openblas_set_num_threads(o->threads > 0 ? o->threads : 2);
    dataset ds;
    if (load_split(&ds, o->data_dir, o->split, o->max_clips)) return -1;
    int rc = -1;
    param_set ps = { 0 };
    float *grad = NULL, *feat = NULL;
    evaluator_motion_acts ma;
    evaluator_text_acts ta;
    int acts = 0;
    batch bt;
    memset(&bt, 0, sizeof bt);
    FILE *logf = NULL;
    char *vtext = NULL, **vwords = NULL;
    int nv = 0;
    char ckpt_path[4200], desc[700];
    snprintf(ckpt_path, sizeof ckpt_path, "%s.ckpt", o->out_path);
    describe(desc, sizeof desc, o);

    evaluator_config c = o->cfg;
    if (c.dim_pose == 0) c.dim_pose = ds.C - 4; /* the foot contacts dropped, as the T2M evaluator */
    if (c.dim_pose < 1 || c.dim_pose > ds.C) {
        mola_error("%s: the corpus has %d features, the evaluator reads %d", o->data_dir, ds.C, c.dim_pose);
        goto done;
    }
    if (build_vocab(&vtext, &vwords, &nv, &ds)) goto done;
    c.vocab = nv;
    res->clips = ds.n_clips;
    res->vocab = nv;
    if (evaluator_init(ev, &c)) goto done;
    ev->vocab_text = vtext;
    ev->vocab_words = vwords;
    vtext = NULL;
    vwords = NULL;
    tm_init_weights(ev, o->seed);
    for (int i = 0; i < ev->n_tensors; i++) {
        const evaluator_tensor *e = &ev->tensors[i];
        if (param_set_add(&ps, e->name, ev->params + e->offset, e->ndim, e->shape)) {
            mola_error("out of memory");
            goto done;
        }
    }
    grad = mola_calloc(ev->n_params, sizeof(float));
    const int B = o->batch, D = c.coemb;
    feat = mola_malloc((size_t)4 * B * D * sizeof(float));
    if (!grad || !feat) goto done;
    float *tf = feat, *mf = feat + (size_t)B * D, *dtf = mf + (size_t)B * D, *dmf = dtf + (size_t)B * D;
    evaluator_weights gw;
    evaluator_weights_view(&gw, &c, grad);
    if (evaluator_motion_acts_init(&ma, &c, B)) goto done;
    if (evaluator_text_acts_init(&ta, &c, B)) {
        evaluator_motion_acts_free(&ma);
        goto done;
    }
    acts = 1;
    if (batch_init(&bt, &c, B, ds.C)) goto done;
    float *dword = mola_malloc((size_t)B * c.max_tokens * c.word_dim * sizeof(float));
    if (!dword) goto done;

    adamw opt;
    adamw_init(&opt, o->lr, 0.9, 0.99, 1e-8, o->weight_decay);
    ds_rng rng;
    ds_rng_seed(&rng, o->seed ^ 0x6d617463685f6474ull); /* the data stream ("match_dt") */
    long it0 = 0;
    if (o->resume) {
        safetensors st;
        if (ckpt_load(ckpt_path, &ps, &opt, &st)) {
            free(dword);
            goto done;
        }
        const char *stage = st_meta(&st, "stage"), *tr = st_meta(&st, "train"), *its = st_meta(&st, "iteration"),
                   *rs = st_meta(&st, "rng");
        int ok = stage && !strcmp(stage, o->stage) && its && rs;
        if (!ok) mola_error("%s: not a train-%s checkpoint", ckpt_path, o->stage);
        else if (!tr || strcmp(tr, desc)) {
            mola_error("%s: the checkpoint was made with other training options (%s)", ckpt_path, tr ? tr : "none");
            ok = 0;
        }
        if (ok) {
            it0 = strtol(its, NULL, 10);
            rng.s = strtoull(rs, NULL, 10);
        }
        st_close(&st);
        if (!ok || it0 < 0) {
            free(dword);
            goto done;
        }
    }
    if (o->log_path && o->resume && train_log_truncate(o->log_path, LOG_HEADER, it0)) {
        free(dword);
        goto done;
    }
    if (o->log_path) {
        logf = fopen(o->log_path, o->resume ? "a" : "w");
        if (!logf) {
            mola_error("%s: %s", o->log_path, strerror(errno));
            free(dword);
            goto done;
        }
        if (!o->resume) fputs(LOG_HEADER, logf);
    }
    ckpt_catch_signals();
    res->first_iter = it0;
    double t_start = mola_now(), t_last = -1;
    train_loss_track track = { 0 };
    long it = it0;
    int stopped = 0;
    for (; it < o->iters; it++) {
        opt.lr = lr_multistep(it, o->lr, o->warmup, NULL, 0, 1.0);
        /* ---- batch */
        for (int b = 0; b < B; b++) {
            int clip;
            bt.lens[b] = ds_random_window(bt.motion + (size_t)b * bt.Tm * bt.C, bt.Tm, &ds, c.unit_length, &rng, &clip,
                                          &bt.caps[b]);
            batch_tokens(&bt, ev, b);
        }
        /* ---- forward, loss, backward */
        if (evaluator_text_forward(ev, &ta, tf, bt.word_emb, bt.onehot, bt.cap_lens, B, c.max_tokens) ||
            evaluator_motion_forward(ev, &ma, mf, bt.motion, bt.lens, B, bt.Tm, bt.C)) {
            free(dword);
            goto done;
        }
        double loss = tm_infonce(dtf, dmf, tf, mf, bt.group, B, D, o->tau);
        if (!isfinite(loss)) {
            mola_error("iteration %ld: the loss is not finite; lower --lr", it);
            free(dword);
            goto done;
        }
        memset(grad, 0, ev->n_params * sizeof(float));
        memset(dword, 0, (size_t)B * c.max_tokens * c.word_dim * sizeof(float));
        if (tm_text_backward(ev, &ta, &gw, dword, dtf, bt.onehot, B, c.max_tokens) ||
            tm_motion_backward(ev, &ma, &gw, dmf, B)) {
            free(dword);
            goto done;
        }
        for (int b = 0; b < B; b++)
            for (int t = 0; t < bt.cap_lens[b]; t++) {
                float *dst = gw.word_vectors + (size_t)bt.ids[(size_t)b * c.max_tokens + t] * c.word_dim;
                const float *src = dword + ((size_t)b * c.max_tokens + t) * c.word_dim;
                for (int k = 0; k < c.word_dim; k++) dst[k] += src[k];
            }
        for (int i = 0; i < ps.n; i++) memcpy(ps.p[i].grad, grad + ev->tensors[i].offset, ps.p[i].n * sizeof(float));
        clip_grad_norm(&ps, o->clip);
        adamw_step(&opt, &ps);
        /* ---- bookkeeping */
        long k = it - it0;
        train_track_add(&track, k, loss);
        if (logf) {
            fprintf(logf, "%ld\t%.9g\t%.9g\n", it, opt.lr, loss);
            fflush(logf);
        }
        double now = mola_now() - t_start;
        if (!mola_quiet && (now - t_last >= 0.25 || it + 1 == o->iters)) {
            double ips = (k + 1) / (now > 1e-9 ? now : 1e-9);
            char eta[32];
            train_fmt_eta(eta, sizeof eta, (o->iters - it - 1) / ips);
            fprintf(stderr, "\rtrain-%s %ld/%ld  loss %.4f (chance %.4f)  lr %.2e  %.2f it/s  ETA %s ", o->stage,
                    it + 1, o->iters, loss, log((double)B), opt.lr, ips, eta);
            t_last = now;
        }
        int save_now = o->checkpoint_every > 0 && (it + 1) % o->checkpoint_every == 0;
        stopped = ckpt_stop_requested || (o->stop_after > 0 && it + 1 == o->stop_after);
        if ((save_now || stopped) && save_ckpt(ckpt_path, &ps, &opt, it + 1, &rng, o->stage, desc)) {
            free(dword);
            goto done;
        }
        if (stopped) {
            it++;
            break;
        }
    }
    free(dword);
    if (!mola_quiet && it > it0) fprintf(stderr, "\n");
    res->iters_done = it - it0;
    res->seconds = mola_now() - t_start;
    res->loss_first = train_track_first(&track);
    res->loss_last = train_track_last(&track, res->iters_done);
    res->interrupted = stopped;
    if (stopped && !mola_quiet)
        fprintf(stderr, "train-%s: stopped after iteration %ld; checkpoint %s (continue with --resume)\n", o->stage,
                it, ckpt_path);
    if (!stopped && save_ckpt(ckpt_path, &ps, &opt, it, &rng, o->stage, desc)) goto done;
    rc = 0;
done:
    if (logf) fclose(logf);
    if (acts) {
        evaluator_motion_acts_free(&ma);
        evaluator_text_acts_free(&ta);
    }
    batch_free(&bt);
    free(grad);
    free(feat);
    free(vtext);
    free(vwords);
    param_set_free(&ps);
    ds_free(&ds);
    if (rc) evaluator_free(ev);
    return rc;
}

/* ---- R-Precision --------------------------------------------------------- */

int tm_r_precision(const evaluator *ev, const char *data_dir, const char *split, uint64_t seed, double top[3],
                   double *mm_dist, int *n_used)
{
    const evaluator_config *c = &ev->cfg;
    if (!ev->w.word_vectors || !ev->vocab_words) {
        mola_error("evaluator: no word vectors / vocabulary");
        return -1;
    }
    dataset ds;
    if (load_split(&ds, data_dir, split, 0)) return -1;
    int rc = -1, N = ds.n_clips, Bc = 32;
    float *tf = mola_malloc((size_t)N * c->coemb * sizeof(float)), *mf = mola_malloc((size_t)N * c->coemb * sizeof(float));
    int *order = mola_malloc((size_t)N * sizeof(int));
    evaluator_motion_acts ma;
    evaluator_text_acts ta;
    batch bt;
    memset(&bt, 0, sizeof bt);
    int acts = 0;
    if (!tf || !mf || !order || c->dim_pose > ds.C) {
        if (c->dim_pose > ds.C) mola_error("%s: the corpus has %d features, the evaluator reads %d", data_dir, ds.C, c->dim_pose);
        goto done;
    }
    if (evaluator_motion_acts_init(&ma, c, Bc)) goto done;
    if (evaluator_text_acts_init(&ta, c, Bc)) {
        evaluator_motion_acts_free(&ma);
        goto done;
    }
    acts = 1;
    if (batch_init(&bt, c, Bc, ds.C)) goto done;
    ds_rng rng;
    ds_rng_seed(&rng, seed ^ 0x6576616c5f727072ull);
    for (int i = 0; i < N; i++) order[i] = i;
    for (int i = N - 1; i > 0; i--) { /* Fisher-Yates */
        int j = ds_rng_int(&rng, i + 1), t = order[i];
        order[i] = order[j];
        order[j] = t;
    }
    for (int i0 = 0; i0 < N; i0 += Bc) {
        int nb = N - i0 < Bc ? N - i0 : Bc;
        for (int b = 0; b < nb; b++) {
            /* the training sampler restricted to clip order[i0 + b]: a caption, a window */
            const ds_clip *cl = &ds.clips[order[i0 + b]];
            bt.caps[b] = &cl->captions[ds_rng_int(&rng, cl->n_captions)];
            int len = cl->T < bt.Tm ? cl->T : bt.Tm;
            len -= len % c->unit_length;
            int start = cl->T > len ? ds_rng_int(&rng, cl->T - len + 1) : 0;
            bt.lens[b] = ds_window(bt.motion + (size_t)b * bt.Tm * bt.C, &ds, order[i0 + b], start, len, bt.Tm);
            batch_tokens(&bt, ev, b);
        }
        if (evaluator_text_forward(ev, &ta, tf + (size_t)i0 * c->coemb, bt.word_emb, bt.onehot, bt.cap_lens, nb,
                                   c->max_tokens) ||
            evaluator_motion_forward(ev, &ma, mf + (size_t)i0 * c->coemb, bt.motion, bt.lens, nb, bt.Tm, bt.C))
            goto done;
    }
    if (metrics_r_precision(top, mm_dist, n_used, tf, mf, N, c->coemb, Bc)) goto done;
    rc = 0;
done:
    if (acts) {
        evaluator_motion_acts_free(&ma);
        evaluator_text_acts_free(&ta);
    }
    batch_free(&bt);
    free(tf);
    free(mf);
    free(order);
    ds_free(&ds);
    return rc;
}
