/* train_vae.c — stage-1 training (see train_vae.h). */
#include "train_vae.h"

#include <cblas.h>
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "checkpoint.h"
#include "infer/convnet.h"
#include "io/io.h"
#include "kernels/kernels.h"
#include "losses.h"
#include "infer/model.h"
#include "model_init.h"
#include "infer/motion.h"
#include "optim.h"
#include "train_common.h"
#include "io/util.h"

void tvae_defaults(tvae_options *o)
{
    memset(o, 0, sizeof *o);
    mola_config_official(&o->cfg, MOLA_DATASET_T2M);
    o->split = "train";
    o->iters = 20000;
    o->batch = 128;
    o->window = 64;
    o->pad_frames = 200;
    o->lr = 1e-4;
    o->warmup = 10;
    o->milestone = 10000;
    o->gamma = 0.1;
    o->kl_w = 1e-4;
    o->vel_w = 0.5;
    o->gan_w = 1e-3;
    o->seed = 1;
    o->threads = 2;
}

/* ---- data ----------------------------------------------------------------------- */

typedef struct {
    int T;
    float *x; /* (T, n_feats) z-normalised features */
} clip;

typedef struct {
    int n;
    clip *clips;
    float *mean, *std; /* (n_feats); std with feat_bias 5 applied to 0:4 and the last 4 */
} corpus;

static void corpus_free(corpus *d)
{
    for (int i = 0; i < d->n; i++) free(d->clips[i].x);
    free(d->clips);
    free(d->mean);
    free(d->std);
    memset(d, 0, sizeof *d);
}

static int read_stat(float *out, const char *dir, const char *name, int n)
{
    char path[4096];
    tensor t;
    if (mola_path_join(path, sizeof path, dir, name)) return -1;
    if (npy_read_f32(path, &t, 1, 1)) return -1;
    if (t.shape[0] != n) {
        mola_error("%s: has %lld values, the config needs %d", path, (long long)t.shape[0], n);
        tensor_free(&t);
        return -1;
    }
    memcpy(out, t.data, sizeof(float) * n);
    tensor_free(&t);
    return 0;
}

static int corpus_load(corpus *d, const tvae_options *o, const char *split, long max_clips)
{
    const mola_config *c = &o->cfg;
    int F = c->n_feats;
    memset(d, 0, sizeof *d);
    d->mean = malloc(sizeof(float) * F);
    d->std = malloc(sizeof(float) * F);
    if (!d->mean || !d->std) goto oom;
    if (read_stat(d->mean, o->data_dir, "Mean.npy", F) || read_stat(d->std, o->data_dir, "Std.npy", F)) goto fail;
    for (int i = 0; i < F; i++) {
        if (!(d->std[i] > 0)) {
            mola_error("%s/Std.npy: value %d is not positive", o->data_dir, i);
            goto fail;
        }
        /* the evaluator normalisation (doc/model.md "Files of the dataset"): feat_bias 5 on the root and the feet */
        if (i < 4 || i >= F - 4) d->std[i] /= 5.0f;
    }
    char path[4096], name[1024];
    snprintf(name, sizeof name, "%s.txt", split);
    if (mola_path_join(path, sizeof path, o->data_dir, name)) goto fail;
    uint8_t *list = NULL;
    size_t n = 0;
    if (mola_read_file(path, 64 << 20, &list, &n)) goto fail;
    int cap = 0, skipped_short = 0;
    char *save = NULL;
    for (char *line = strtok_r((char *)list, "\r\n", &save); line; line = strtok_r(NULL, "\r\n", &save)) {
        while (*line == ' ' || *line == '\t') line++;
        size_t k = strlen(line);
        while (k && (line[k - 1] == ' ' || line[k - 1] == '\t')) line[--k] = 0;
        if (!k) continue;
        if (strchr(line, '/') || line[0] == '.' || k > 200) {
            mola_error("%s: bad clip name \"%.40s\"", path, line);
            free(list);
            goto fail;
        }
        if (max_clips > 0 && d->n >= max_clips) break;
        char mp[4096], rel[320];
        snprintf(rel, sizeof rel, "new_joint_vecs/%s.npy", line);
        if (mola_path_join(mp, sizeof mp, o->data_dir, rel)) {
            free(list);
            goto fail;
        }
        tensor t;
        if (npy_read_f32(mp, &t, 2, 2)) {
            free(list);
            goto fail;
        }
        if (t.shape[1] != F) {
            mola_error("%s: has %lld features per frame, the config needs %d", mp, (long long)t.shape[1], F);
            tensor_free(&t);
            free(list);
            goto fail;
        }
        /* the released loader skips clips shorter than the window */
        if (t.shape[0] < o->window) {
            skipped_short++;
            tensor_free(&t);
            continue;
        }
        if (d->n == cap) {
            cap = cap ? 2 * cap : 256;
            clip *nc = realloc(d->clips, sizeof(clip) * cap);
            if (!nc) {
                tensor_free(&t);
                free(list);
                goto oom;
            }
            d->clips = nc;
        }
        clip *cl = &d->clips[d->n++];
        cl->T = (int)t.shape[0];
        cl->x = t.data; /* normalise in place: (x - mean) / std */
        for (int tt = 0; tt < cl->T; tt++)
            for (int f = 0; f < F; f++) {
                float *v = &cl->x[(size_t)tt * F + f];
                *v = (*v - d->mean[f]) / d->std[f];
            }
    }
    free(list);
    if (d->n == 0) {
        mola_error("%s: no clip of at least %d frames (%d shorter ones skipped)", path, o->window, skipped_short);
        goto fail;
    }
    return 0;
oom:
    mola_error("out of memory reading %s", o->data_dir);
fail:
    corpus_free(d);
    return -1;
}

static int rand_int(mola_rng *r, int n) /* uniform in [0, n) */
{
    return (int)(((mola_rng_next(r) >> 32) * (uint64_t)n) >> 32);
}

/* One training window (doc/model.md "Training crops", the released VQMotionDataset):
 * out (W, C) rows of features + flag. */
static void make_window(float *out, const clip *cl, int F, int W, int P, mola_rng *r)
{
    int T = cl->T, idx;
    if (T < P)
        idx = rand_int(r, (T + W > P ? P - W : T) + 1); /* may start in the padding */
    else
        idx = rand_int(r, T - W + 1);
    for (int k = 0; k < W; k++) {
        int t = idx + k;
        float *row = out + (size_t)k * (F + 1);
        if (t < T) {
            memcpy(row, cl->x + (size_t)t * F, sizeof(float) * F);
            row[F] = 1.0f;
        } else {
            memset(row, 0, sizeof(float) * (F + 1));
        }
    }
}

/* ---- the model as trainable layers ---------------------------------------------- */

/* cn_layers of a model's layer list, every parameter registered in s under its
 * official name, gradients pointing at the set's buffers. */
static int make_layers(cn_layer *out, const mola_layer *ml, int n, param_set *s)
{
    for (int i = 0; i < n; i++) {
        cn_layer *l = &out[i];
        memset(l, 0, sizeof *l);
        l->op = ml[i].op;
        l->w = (float *)ml[i].w; /* the model's own arena (mola_model_init) */
        l->b = (float *)ml[i].b;
        l->w2 = (float *)ml[i].w2;
        l->b2 = (float *)ml[i].b2;
        cn_param_desc d[4];
        int k = cn_op_params(&l->op, d);
        for (int j = 0; j < k; j++) {
            char name[160];
            snprintf(name, sizeof name, "%s%s", l->op.name, d[j].suffix);
            int64_t shape[3] = { d[j].shape[0], d[j].shape[1], d[j].shape[2] };
            float *v = *cn_param_slot(l, d[j].slot);
            if (!v || param_set_add(s, name, v, d[j].ndim, shape)) return -1;
            *cn_grad_slot(l, d[j].slot) = s->p[s->n - 1].grad;
        }
    }
    return 0;
}

/* ---- loss log ---------------------------------------------------------------------- */

static const char LOG_HEADER[] = "iter\tlr\trecon\tfeat\tflag\tvel\tkl\tgen\tdisc_real\tdisc_fake\n";
static const char VAL_HEADER[] = "iter\tval_feat\tval_mpjpe_mm\tval_mpjpe_rel_mm\n";

/* ---- validation (train_vae.h) ------------------------------------------------------- */

#define VAL_MAX_T 196 /* HumanML3D's longest motion: the evaluation's window */

/* The VAE round trip of every clip of val on the model's current weights:
 * res->val_* (frame-weighted means) and res->val_clips. */
static int validate(tvae_result *res, const mola_model *m, const corpus *val)
{
    const mola_config *c = &m->cfg;
    const int F = c->n_feats, Cm = mola_motion_channels(c), J = c->n_joints, fac = mola_latent_factor(c);
    const int Tm = VAL_MAX_T;
    int rc = -1;
    float *x = mola_malloc(sizeof(float) * Tm * Cm);   // (T, Cm) normalised clip + flag 1
    float *y = mola_malloc(sizeof(float) * Tm * Cm);   // (T, Cm) decoded
    float *g = mola_malloc(sizeof(float) * Tm * Cm);   // (T, Cm) scratch gradient of the loss
    float *mu = mola_malloc(sizeof(float) * c->latent_dim * (Tm / fac + 1)); // (Z, T / fac)
    float *r1 = mola_malloc(sizeof(float) * Tm * F), *r2 = mola_malloc(sizeof(float) * Tm * F); // (T, F) raw
    float *j1 = mola_malloc(sizeof(float) * Tm * J * 3), *j2 = mola_malloc(sizeof(float) * Tm * J * 3); // (T, J, 3)
    if (!x || !y || !g || !mu || !r1 || !r2 || !j1 || !j2) goto done;
    double feat = 0, err = 0, rel = 0;
    long frames = 0;
    for (int i = 0; i < val->n; i++) {
        const clip *cl = &val->clips[i];
        int T = cl->T < Tm ? cl->T : Tm;
        T -= T % fac;
        for (int t = 0; t < T; t++) {
            memcpy(x + (size_t)t * Cm, cl->x + (size_t)t * F, sizeof(float) * F);
            for (int k = F; k < Cm; k++) x[(size_t)t * Cm + k] = 1.0f;
        }
        if (mola_vae_encode(m, mu, NULL, x, T) || mola_vae_decode(m, y, mu, mola_vae_latent_len(c, T), 1)) goto done;
        feat += loss_smooth_l1_masked(g, y, x, T, Cm, 0, F, 1.0f) * T;
        motion_denormalize(r1, x, m->mean, m->std, T, Cm, F);
        motion_denormalize(r2, y, m->mean, m->std, T, Cm, F);
        recover_from_ric(j1, r1, T, J, F);
        recover_from_ric(j2, r2, T, J, F);
        for (int t = 0; t < T; t++) {
            const float *a = j1 + (size_t)t * J * 3, *b = j2 + (size_t)t * J * 3;
            double eg = 0, er = 0;
            for (int j = 0; j < J; j++) {
                double d2 = 0, r2s = 0;
                for (int k = 0; k < 3; k++) {
                    double d = a[3 * j + k] - b[3 * j + k];
                    double dr = (a[3 * j + k] - a[k]) - (b[3 * j + k] - b[k]); /* relative to the pelvis */
                    d2 += d * d, r2s += dr * dr;
                }
                eg += sqrt(d2), er += sqrt(r2s);
            }
            err += eg / J, rel += er / J;
        }
        frames += T;
    }
    res->val_clips = val->n;
    res->val_feat = feat / (double)(frames ? frames : 1);
    res->val_mpjpe_mm = 1000.0 * err / (double)(frames ? frames : 1); /* joints in metres */
    res->val_mpjpe_rel_mm = 1000.0 * rel / (double)(frames ? frames : 1);
    rc = 0;
done:
    free(x), free(y), free(g), free(mu), free(r1), free(r2), free(j1), free(j2);
    return rc;
}

/* ---- training ---------------------------------------------------------------------- */

typedef struct {
    double recon, feat, flag, vel, kl, gen, dreal, dfake;
} losses_t;

static void describe(char *buf, size_t n, const tvae_options *o)
{
    snprintf(buf, n,
             "batch %d window %d pad %d lr %.17g warmup %ld milestone %ld gamma %.17g kl %.17g vel %.17g gan %.17g "
             "seed %" PRIu64,
             o->batch, o->window, o->pad_frames, o->lr, o->warmup, o->milestone, o->gamma, o->kl_w, o->vel_w, o->gan_w,
             o->seed);
}

/* 1 when a checkpoint with training options ckpt_desc may be continued with o
 * after it0 iterations: the same options, or the same but for a milestone that
 * neither has reached (every learning rate of iterations 0 .. it0-1 is then the
 * same; a long run can be given its rate drop once it stops improving). */
static int same_training(const char *ckpt_desc, const tvae_options *o, long it0)
{
    char mine[512];
    describe(mine, sizeof mine, o);
    if (!strcmp(ckpt_desc, mine)) return 1;
    const char *p = strstr(ckpt_desc, " milestone ");
    if (!p) return 0;
    tvae_options t = *o;
    t.milestone = strtol(p + 11, NULL, 10);
    describe(mine, sizeof mine, &t);
    if (strcmp(ckpt_desc, mine)) return 0;
    int old_passed = t.milestone > 0 && t.milestone < it0, new_passed = o->milestone > 0 && o->milestone < it0;
    return !old_passed && !new_passed;
}

/* ---- one training run ---------------------------------------------------------------- */

/* Everything a run holds: the corpus, the model and its two parameter sets
 * (the VAE's, the discriminator's, and one view of both for the
 * checkpoint), the five layer walkers, the batch buffers, both optimisers
 * and the data / noise stream. */
typedef struct {
    const tvae_options *o;
    const mola_config *c;
    corpus data, val;             /* val: the held-out clips (--val-every) */
    mola_model m;
    int model_ok;
    param_set pv, pd, pall;
    cn_layer l_enc[MOLA_MAX_OPS], l_mu, l_lv, l_dec[MOLA_MAX_OPS], l_disc[MOLA_MAX_OPS];
    convnet ct, cmu, clv, cd, cs; /* trunk, mu head, logvar head, decoder, discriminator */
    int nets;                     /* walkers set up (freed in tv_free) */
    int B, W, L, Z, Cm, F, Ce, Wd, J;
    size_t nm, nz, nh;            /* floats of a motion batch, a latent batch, a trunk-output batch */
    float *buf;                   /* one allocation for the buffers below */
    float *gt;                    /* (B, W, Cm) rows */
    float *gt_cbt;                /* (Cm, B, W) */
    float *pred;                  /* (B, W, Cm) decoder raw output, rows */
    float *dpred;                 /* (B, W, Cm) */
    float *fake;                  /* (Cm, B, W) discriminator view of the output (flag through the sigmoid) */
    float *draw;                  /* (Cm, B, W) d loss / d raw decoder output */
    float *noise, *zlat, *dmu, *dlv, *dz, *mu_c; /* (Z, B, L); mu_c a copy of mu (the head's buffer is reused) */
    float *dfun, *ddir, *dh;      /* (Wd, B, L) */
    float *enc_in;                /* (Ce, B, W) */
    float *dfake;                 /* d loss / d fake (Cm, B, W): dpred's buffer, after dpred is folded into draw */
    const float *lv;              /* (Z, B, L) the logvar head's output of this step */
    const float *y;               /* the discriminator's output on the generated windows of this step */
    adamw ov, od;
    mola_rng rng;
    char ckpt_path[4200], desc[512];
    char *cfg_json;
    FILE *logf, *valf;            /* the loss log, the validation log */
    st_writer *dump;              /* testing: the first iteration's dump */
} tvae;

static void tv_free(tvae *v)
{
    st_writer_free(v->dump);
    if (v->logf) fclose(v->logf);
    if (v->valf) fclose(v->valf);
    corpus_free(&v->val);
    free(v->buf);
    free(v->cfg_json);
    convnet *nets[5] = { &v->ct, &v->cmu, &v->clv, &v->cd, &v->cs };
    for (int i = 0; i < v->nets; i++) convnet_free(nets[i]);
    free(v->pall.p);
    param_set_free(&v->pv);
    param_set_free(&v->pd);
    if (v->model_ok) mola_model_free(&v->m);
    corpus_free(&v->data);
}

static int check_options(const tvae_options *o)
{
    const mola_config *c = &o->cfg;
    const char *bad = mola_config_check(c);
    if (bad) {
        mola_error("config: %s", bad);
        return -1;
    }
    int f = mola_latent_factor(c);
    if (o->batch < 1 || o->batch > 4096 || o->window < f || o->window % f || o->window > o->pad_frames ||
        o->pad_frames > MOLA_MAX_MOTION_FRAMES || o->iters < 0) {
        mola_error("bad training sizes (batch %d, window %d: a multiple of %d, at most the padded length %d)", o->batch,
                   o->window, f, o->pad_frames);
        return -1;
    }
    if (o->val_every > 0 && !o->val_log) {
        mola_error("validation (--val-every) needs a log (--val-log)");
        return -1;
    }
    return 0;
}

/* The model from the config (PyTorch's initialisation from the seed), its
 * parameters in two sets and one view of both for the checkpoint. */
static int tv_model(tvae *v)
{
    const mola_config *c = v->c;
    if (mola_model_init(&v->m, c, MOLA_PART_VAE | MOLA_PART_DISC, v->o->seed)) return -1;
    v->model_ok = 1;
    memcpy(v->m.mean, v->data.mean, sizeof(float) * c->n_feats);
    memcpy(v->m.std, v->data.std, sizeof(float) * c->n_feats);
    mola_model *m = &v->m;
    if (make_layers(v->l_enc, m->enc, m->n_enc, &v->pv) || make_layers(&v->l_mu, &m->enc_mu, 1, &v->pv) ||
        make_layers(&v->l_lv, &m->enc_logvar, 1, &v->pv) || make_layers(v->l_dec, m->dec, m->n_dec, &v->pv) ||
        make_layers(v->l_disc, m->disc, m->n_disc, &v->pd))
        return -1;
    /* one view of both sets for the checkpoint (same buffers, not owned) */
    v->pall.n = v->pall.cap = v->pv.n + v->pd.n;
    v->pall.p = malloc(sizeof(param) * v->pall.n);
    if (!v->pall.p) {
        mola_error("out of memory");
        return -1;
    }
    memcpy(v->pall.p, v->pv.p, sizeof(param) * v->pv.n);
    memcpy(v->pall.p + v->pv.n, v->pd.p, sizeof(param) * v->pd.n);
    return 0;
}

/* The five walkers (every activation kept for the backward) and the batch buffers. */
static int tv_nets(tvae *v)
{
    const mola_config *c = v->c;
    const mola_model *m = &v->m;
    int f = mola_latent_factor(c);
    v->B = v->o->batch, v->W = v->o->window, v->L = v->W / f, v->Z = c->latent_dim, v->Cm = mola_motion_channels(c);
    v->F = c->n_feats, v->Ce = mola_enc_in_channels(c), v->Wd = c->width, v->J = c->n_joints;
    const int B = v->B, W = v->W, L = v->L;
    struct { convnet *cn; const cn_layer *l; int n, Cin, T; } nets[5] = {
        { &v->ct, v->l_enc, m->n_enc, v->Ce, W }, { &v->cmu, &v->l_mu, 1, v->Wd, L },
        { &v->clv, &v->l_lv, 1, v->Wd, L },     { &v->cd, v->l_dec, m->n_dec, v->Z, L },
        { &v->cs, v->l_disc, m->n_disc, v->Cm, W },
    };
    for (int i = 0; i < 5; i++) {
        if (convnet_init(nets[i].cn, nets[i].l, nets[i].n, nets[i].Cin, B, nets[i].T)) return -1;
        v->nets = i + 1;
    }
    if (v->ct.T[v->ct.n] != L || v->cd.T[v->cd.n] != W || v->cs.T[v->cs.n] != L) {
        mola_error("window %d does not map to %d latent frames", W, L);
        return -1;
    }
    v->nm = (size_t)B * W * v->Cm, v->nz = (size_t)v->Z * B * L, v->nh = (size_t)v->Wd * B * L;
    size_t ne = (size_t)v->Ce * B * W;
    v->buf = mola_calloc(6 * v->nm + 6 * v->nz + 3 * v->nh + ne, sizeof(float));
    if (!v->buf) return -1;
    float *p = v->buf;
    float **mot[6] = { &v->gt, &v->gt_cbt, &v->pred, &v->dpred, &v->fake, &v->draw };
    float **lat[6] = { &v->noise, &v->zlat, &v->dmu, &v->dlv, &v->dz, &v->mu_c };
    float **hid[3] = { &v->dfun, &v->ddir, &v->dh };
    for (int i = 0; i < 6; i++) *mot[i] = p, p += v->nm;
    for (int i = 0; i < 6; i++) *lat[i] = p, p += v->nz;
    for (int i = 0; i < 3; i++) *hid[i] = p, p += v->nh;
    v->enc_in = p;
    v->dfake = v->dpred;
    return 0;
}

static int tv_setup(tvae *v, const tvae_options *o)
{
    memset(v, 0, sizeof *v);
    v->o = o;
    v->c = &o->cfg;
    if (check_options(o)) return -1;
    openblas_set_num_threads(o->threads > 0 ? o->threads : 2);
    snprintf(v->ckpt_path, sizeof v->ckpt_path, "%s.ckpt", o->out_path);
    if (corpus_load(&v->data, o, o->split ? o->split : "train", o->max_clips)) return -1;
    if (o->val_every > 0 && corpus_load(&v->val, o, o->val_split ? o->val_split : "val", o->val_clips)) return -1;
    if (tv_model(v) || tv_nets(v)) return -1;
    adamw_init(&v->ov, o->lr, 0.9, 0.99, 1e-8, 0.0);
    adamw_init(&v->od, o->lr, 0.9, 0.99, 1e-8, 0.0);
    mola_rng_seed(&v->rng, o->seed ^ 0x7261696e5f766165ull); /* the data / noise stream ("rain_vae") */
    describe(v->desc, sizeof v->desc, o);
    v->cfg_json = mola_config_json(v->c);
    return v->cfg_json ? 0 : -1;
}

/* --resume: the parameters, both optimisers, the stream and the iteration
 * from the checkpoint, which must come from the same config and options. */
static int tv_resume(tvae *v, long *it0)
{
    safetensors st;
    if (ckpt_load(v->ckpt_path, &v->pall, &v->ov, &st)) return -1;
    const char *stage = st_meta(&st, "stage"), *cj = st_meta(&st, "config"), *tr = st_meta(&st, "train");
    const char *its = st_meta(&st, "iteration"), *rs = st_meta(&st, "rng"), *dst = st_meta(&st, "disc_adam_step");
    const char *dlr = st_meta(&st, "disc_adam_lr");
    int ok = stage && !strcmp(stage, "vae") && its && rs && dst && dlr;
    if (!ok) {
        mola_error("%s: not a stage-1 (train-vae) checkpoint", v->ckpt_path);
    } else if (!cj || strcmp(cj, v->cfg_json) != 0) {
        mola_error("%s: the checkpoint was made with another config", v->ckpt_path);
        ok = 0;
    } else if (!tr || !same_training(tr, v->o, strtol(its, NULL, 10))) {
        mola_error("%s: the checkpoint was made with other training options (%s)", v->ckpt_path, tr ? tr : "none");
        ok = 0;
    }
    if (!ok) {
        st_close(&st);
        return -1;
    }
    *it0 = strtol(its, NULL, 10);
    v->rng.s = strtoull(rs, NULL, 10);
    v->od.step = strtol(dst, NULL, 10);
    v->od.lr = strtod(dlr, NULL);
    st_close(&st);
    if (*it0 < 0) {
        mola_error("%s: bad iteration", v->ckpt_path);
        return -1;
    }
    return 0;
}

/* The loss log: a new file with its header, or (--resume) the old one cut
 * back to the checkpoint's iteration. */
static int tv_open_log(tvae *v, long it0)
{
    const char *path = v->o->log_path;
    if (!path) return 0;
    if (v->o->resume ? train_log_truncate(path, LOG_HEADER, it0) : mola_write_file(path, LOG_HEADER, sizeof LOG_HEADER - 1))
        return -1;
    v->logf = fopen(path, "a");
    if (!v->logf) {
        mola_error("%s: %s", path, strerror(errno));
        return -1;
    }
    return 0;
}

/* The validation log (--val-every): as the loss log. */
static int tv_open_val_log(tvae *v, long it0)
{
    const char *path = v->o->val_log;
    if (v->o->val_every <= 0) return 0;
    if (v->o->resume ? train_log_truncate(path, VAL_HEADER, it0) : mola_write_file(path, VAL_HEADER, sizeof VAL_HEADER - 1))
        return -1;
    v->valf = fopen(path, "a");
    if (!v->valf) {
        mola_error("%s: %s", path, strerror(errno));
        return -1;
    }
    return 0;
}

/* A batch: gt (B, W, Cm) rows of random windows, gt_cbt (Cm, B, W), the encoder input (Ce, B, W). */
static void tv_batch(tvae *v)
{
    const int B = v->B, W = v->W, Cm = v->Cm;
    for (int b = 0; b < B; b++)
        make_window(v->gt + (size_t)b * W * Cm, &v->data.clips[rand_int(&v->rng, v->data.n)], v->F, W, v->o->pad_frames,
                    &v->rng);
    for (int ch = 0; ch < Cm; ch++)
        for (int b = 0; b < B; b++)
            for (int t = 0; t < W; t++) v->gt_cbt[((size_t)ch * B + b) * W + t] = v->gt[((size_t)b * W + t) * Cm + ch];
    for (int i = 0; i < v->Ce; i++) /* encoder input (doc/model.md "Encoder input") */
        memcpy(v->enc_in + (size_t)i * B * W, v->gt_cbt + (size_t)mola_enc_channel(v->c, i) * B * W,
               sizeof(float) * B * W);
}

/* The first iteration's dump (testing): the starting weights and the batch. */
static int tv_dump_start(tvae *v)
{
    v->dump = st_writer_new();
    if (!v->dump) return -1;
    for (int i = 0; i < v->pall.n; i++) {
        char dn[160];
        snprintf(dn, sizeof dn, "w.%s", v->pall.p[i].name);
        if (st_writer_add(v->dump, dn, NPY_F32, v->pall.p[i].ndim, v->pall.p[i].shape, v->pall.p[i].value)) return -1;
    }
    int64_t sg[3] = { v->B, v->W, v->Cm };
    return st_writer_add(v->dump, "gt", NPY_F32, 3, sg, v->gt);
}

static int dump_grads(st_writer *dump, const param_set *s)
{
    for (int i = 0; i < s->n; i++) {
        char dn[160];
        snprintf(dn, sizeof dn, "g.%s", s->p[i].name);
        if (st_writer_add(dump, dn, NPY_F32, s->p[i].ndim, s->p[i].shape, s->p[i].grad)) return -1;
    }
    return 0;
}

/* The generator's forward and reconstruction losses (doc/model.md
 * "Stage-1 loss"): encoder, the sampled latent, decoder; gradients of
 * the losses into dpred (then draw, (Cm, B, W)), dmu, dlv. */
static void tv_generator_forward(tvae *v, losses_t *ls)
{
    const int B = v->B, W = v->W, L = v->L, Cm = v->Cm, F = v->F;
    const size_t nm = v->nm, nz = v->nz;
    param_set_zero_grad(&v->pv);
    const float *h = convnet_forward(&v->ct, v->enc_in, B, W);
    const float *mu = convnet_forward(&v->cmu, h, B, L);
    v->lv = convnet_forward(&v->clv, h, B, L);
    memcpy(v->mu_c, mu, sizeof(float) * nz);
    for (size_t k = 0; k < nz; k++) v->noise[k] = (float)mola_randn_q16(&v->rng) / 65536.0f;
    for (size_t k = 0; k < nz; k++) v->zlat[k] = mu[k] + sqrtf(expf(v->lv[k])) * v->noise[k]; /* doc/model.md "Sampling" */
    const float *raw = convnet_forward(&v->cd, v->zlat, B, L); // (Cm, B, W)
    for (int ch = 0; ch < Cm; ch++)
        for (int b = 0; b < B; b++)
            for (int t = 0; t < W; t++) v->pred[((size_t)b * W + t) * Cm + ch] = raw[((size_t)ch * B + b) * W + t];
    int rows = B * W;
    memset(v->dpred, 0, sizeof(float) * nm);
    memset(v->dmu, 0, sizeof(float) * nz);
    memset(v->dlv, 0, sizeof(float) * nz);
    ls->feat = loss_smooth_l1_masked(v->dpred, v->pred, v->gt, rows, Cm, 0, F, 1.0f);
    ls->flag = loss_flag_bce(v->dpred, v->pred, v->gt, rows, Cm, 1.0f);
    ls->recon = ls->feat + ls->flag;
    ls->vel = loss_smooth_l1_masked(v->dpred, v->pred, v->gt, rows, Cm, 4, 4 + 3 * (v->J - 1), (float)v->o->vel_w);
    ls->kl = loss_kl(v->dmu, v->dlv, v->mu_c, v->lv, nz, (float)v->o->kl_w);
    for (int ch = 0; ch < Cm; ch++)
        for (int b = 0; b < B; b++)
            for (int t = 0; t < W; t++) v->draw[((size_t)ch * B + b) * W + t] = v->dpred[((size_t)b * W + t) * Cm + ch];
    memcpy(v->fake, raw, sizeof(float) * nm); /* the discriminator's view, finished in tv_generator_adversarial */
}

/* The generator's adversarial loss through the discriminator (its weights
 * untouched), its gradient added into draw. */
static void tv_generator_adversarial(tvae *v, losses_t *ls)
{
    const int B = v->B, W = v->W, Cm = v->Cm;
    const size_t nm = v->nm, nh = v->nh;
    float *flag = v->fake + (size_t)(Cm - 1) * B * W;
    sigmoid(flag, flag, (size_t)B * W);
    v->y = convnet_forward(&v->cs, v->fake, B, W); /* fun == dir in value */
    memset(v->dfun, 0, sizeof(float) * nh);
    memset(v->ddir, 0, sizeof(float) * nh);
    ls->gen = loss_san(v->dfun, v->ddir, v->y, v->y, nh, SAN_GENERATOR, (float)v->o->gan_w);
    memset(v->dfake, 0, sizeof(float) * nm);
    convnet_backward(&v->cs, v->dfake, v->dfun, v->ddir, 0);
    /* d raw = d fake on the features; through the sigmoid on the flag row */
    float *dr = v->draw + (size_t)(Cm - 1) * B * W;
    const float *df = v->dfake + (size_t)(Cm - 1) * B * W;
    for (size_t k = 0; k < (size_t)(Cm - 1) * B * W; k++) v->draw[k] += v->dfake[k];
    for (int k = 0; k < B * W; k++) dr[k] += df[k] * flag[k] * (1.0f - flag[k]);
}

/* The generator's backward (decoder, sampling, heads, trunk) and its AdamW step. */
static int tv_generator_backward(tvae *v)
{
    const size_t nz = v->nz;
    memset(v->dz, 0, sizeof(float) * nz);
    convnet_backward(&v->cd, v->dz, v->draw, NULL, 1);
    for (size_t k = 0; k < nz; k++) {
        v->dmu[k] += v->dz[k];
        v->dlv[k] += v->dz[k] * v->noise[k] * 0.5f * sqrtf(expf(v->lv[k]));
    }
    memset(v->dh, 0, sizeof(float) * v->nh);
    convnet_backward(&v->cmu, v->dh, v->dmu, NULL, 1);
    convnet_backward(&v->clv, v->dh, v->dlv, NULL, 1);
    convnet_backward(&v->ct, NULL, v->dh, NULL, 1);
    if (v->dump) {
        if (dump_grads(v->dump, &v->pv)) return -1;
        const int B = v->B, Z = v->Z, L = v->L;
        float *nb = malloc(sizeof(float) * nz); /* noise as (B, Z, L) */
        if (!nb) return -1;
        for (int zc = 0; zc < Z; zc++)
            for (int b = 0; b < B; b++)
                memcpy(nb + ((size_t)b * Z + zc) * L, v->noise + ((size_t)zc * B + b) * L, sizeof(float) * L);
        int64_t sn[3] = { B, Z, L };
        int bad_add = st_writer_add(v->dump, "noise", NPY_F32, 3, sn, nb);
        free(nb);
        if (bad_add) return -1;
    }
    adamw_step(&v->ov, &v->pv);
    return 0;
}

/* The discriminator's step: the detached generated windows first, reusing the
 * forward of the generator pass (the discriminator has not changed since, and
 * the backward leaves the saved activations intact), then the real windows;
 * its AdamW step.  The dump (testing) is written here, complete. */
static int tv_discriminator_step(tvae *v, losses_t *ls)
{
    const size_t nh = v->nh;
    const float gan = (float)v->o->gan_w;
    param_set_zero_grad(&v->pd);
    memset(v->dfun, 0, sizeof(float) * nh);
    memset(v->ddir, 0, sizeof(float) * nh);
    ls->dfake = loss_san(v->dfun, v->ddir, v->y, v->y, nh, SAN_FAKE, gan);
    convnet_backward(&v->cs, NULL, v->dfun, v->ddir, 1);
    v->y = convnet_forward(&v->cs, v->gt_cbt, v->B, v->W);
    memset(v->dfun, 0, sizeof(float) * nh);
    memset(v->ddir, 0, sizeof(float) * nh);
    ls->dreal = loss_san(v->dfun, v->ddir, v->y, v->y, nh, SAN_REAL, gan);
    convnet_backward(&v->cs, NULL, v->dfun, v->ddir, 1);
    if (v->dump) {
        if (dump_grads(v->dump, &v->pd)) return -1;
        float lv8[8] = { (float)ls->recon, (float)ls->feat, (float)ls->flag,  (float)ls->vel,
                         (float)ls->kl,    (float)ls->gen,  (float)ls->dreal, (float)ls->dfake };
        int64_t s8 = 8;
        if (st_writer_add(v->dump, "losses", NPY_F32, 1, &s8, lv8) || st_writer_meta(v->dump, "config", v->cfg_json) ||
            st_writer_meta(v->dump, "train", v->desc) || st_writer_save(v->dump, v->o->dump_path))
            return -1;
        st_writer_free(v->dump);
        v->dump = NULL;
    }
    adamw_step(&v->od, &v->pd);
    return 0;
}

/* One line of the loss log, and the progress line (at most 4 a second). */
static void tv_report(tvae *v, long it, long k, const losses_t *ls, double now, double *t_last)
{
    if (v->logf) {
        fprintf(v->logf, "%ld\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\n", it, v->ov.lr, ls->recon,
                ls->feat, ls->flag, ls->vel, ls->kl, ls->gen, ls->dreal, ls->dfake);
        fflush(v->logf);
    }
    if (!mola_quiet && (now - *t_last >= 0.25 || it + 1 == v->o->iters)) {
        double ips = (k + 1) / (now > 1e-9 ? now : 1e-9);
        char eta[32];
        train_fmt_eta(eta, sizeof eta, (v->o->iters - it - 1) / ips);
        fprintf(stderr, "\rtrain-vae %ld/%ld  recon %.4f vel %.4f kl %.3f gen %.4f disc %.4f  lr %.2e  %.2f it/s  ETA %s ",
                it + 1, v->o->iters, ls->recon, ls->vel, ls->kl, ls->gen, ls->dreal + ls->dfake, v->ov.lr, ips, eta);
        *t_last = now;
    }
}

/* The checkpoint after `done` iterations: both parameter sets, the VAE's
 * optimiser, and in the metadata the discriminator's step and rate, the
 * stream, the config and the options. */
static int tv_checkpoint(tvae *v, long done)
{
    char its[32], rs[32], dst[32], dlr[40];
    snprintf(its, sizeof its, "%ld", done);
    snprintf(rs, sizeof rs, "%" PRIu64, v->rng.s);
    snprintf(dst, sizeof dst, "%ld", v->od.step);
    snprintf(dlr, sizeof dlr, "%.17g", v->od.lr);
    ckpt_meta meta[] = { { "stage", "vae" }, { "iteration", its }, { "rng", rs }, { "disc_adam_step", dst },
                         { "disc_adam_lr", dlr }, { "config", v->cfg_json }, { "train", v->desc } };
    return ckpt_save(v->ckpt_path, &v->pall, &v->ov, meta, (int)(sizeof meta / sizeof meta[0]));
}

/* One iteration: schedules, batch, generator step, discriminator step.
 * -1 after mola_error (a dump that cannot be written, a loss that is not finite). */
static int tv_iteration(tvae *v, long it, long it0, losses_t *ls)
{
    const tvae_options *o = v->o;
    /* learning rates: VAE with the warm-up ramp, discriminator without (released code) */
    long ms[1] = { o->milestone };
    int nms = o->milestone > 0 ? 1 : 0;
    v->ov.lr = lr_multistep(it, o->lr, o->warmup, ms, nms, o->gamma);
    v->od.lr = lr_multistep(it, o->lr, 0, ms, nms, o->gamma);
    tv_batch(v);
    if (o->dump_path && it == it0 && tv_dump_start(v)) goto dump_fail;
    tv_generator_forward(v, ls);
    tv_generator_adversarial(v, ls);
    if (tv_generator_backward(v) || tv_discriminator_step(v, ls)) goto dump_fail;
    if (!isfinite(ls->recon) || !isfinite(ls->gen) || !isfinite(ls->dreal) || !isfinite(ls->dfake)) {
        mola_error("iteration %ld: the loss is not finite (recon %g, gen %g); lower --lr", it, ls->recon, ls->gen);
        return -1;
    }
    return 0;
dump_fail:
    mola_error("%s: cannot write the step dump", o->dump_path);
    return -1;
}

/* The final checkpoint (a later --resume with more --iters continues from
 * here) and the model file. */
static int tv_finish(tvae *v, long it)
{
    if (tv_checkpoint(v, it)) return -1;
    char trained[640];
    snprintf(trained, sizeof trained, "mola train-vae: %ld iterations, %d clips, %s", it, v->data.n, v->desc);
    const char *extra[] = { "training", trained };
    return mola_model_save(&v->m, v->o->out_path, MOLA_PART_VAE | MOLA_PART_DISC, extra, 1);
}

int train_vae(const tvae_options *o, tvae_result *res)
{
    tvae_result rdummy;
    if (!res) res = &rdummy;
    memset(res, 0, sizeof *res);
    tvae *v = calloc(1, sizeof *v);
    if (!v) {
        mola_error("out of memory");
        return -1;
    }
    int rc = -1;
    long it0 = 0;
    if (tv_setup(v, o)) goto done;
    res->clips = v->data.n;
    if ((o->resume && tv_resume(v, &it0)) || tv_open_log(v, it0) || tv_open_val_log(v, it0)) goto done;
    ckpt_catch_signals();
    res->first_iter = it0;

    double t_start = mola_now(), t_last = 0, cpu_start = train_cpu_now();
    train_loss_track track = { 0 };
    long it = it0;
    int stopped = 0;
    for (; it < o->iters; it++) {
        losses_t ls;
        if (tv_iteration(v, it, it0, &ls)) goto done;
        train_track_add(&track, it - it0, ls.recon);
        tv_report(v, it, it - it0, &ls, mola_now() - t_start, &t_last);
        if (v->valf && (it + 1) % o->val_every == 0) {
            if (validate(res, &v->m, &v->val)) goto done;
            fprintf(v->valf, "%ld\t%.9g\t%.9g\t%.9g\n", it, res->val_feat, res->val_mpjpe_mm, res->val_mpjpe_rel_mm);
            fflush(v->valf);
        }
        int save_now = o->checkpoint_every > 0 && (it + 1) % o->checkpoint_every == 0;
        stopped = ckpt_stop_requested || (o->stop_after > 0 && it + 1 == o->stop_after);
        if ((save_now || stopped) && tv_checkpoint(v, it + 1)) goto done;
        if (stopped) {
            it++;
            break;
        }
    }
    if (!mola_quiet && it > it0) fprintf(stderr, "\n");
    res->iters_done = it - it0;
    res->seconds = mola_now() - t_start;
    res->cpu_seconds = train_cpu_now() - cpu_start;
    res->recon_first = train_track_first(&track);
    res->recon_last = train_track_last(&track, res->iters_done);
    if (stopped) {
        res->interrupted = 1;
        if (!mola_quiet)
            fprintf(stderr, "train-vae: stopped after iteration %ld; checkpoint %s (continue with --resume)\n", it,
                    v->ckpt_path);
        rc = 0;
        goto done;
    }
    if (tv_finish(v, it)) goto done;
    rc = 0;
done:
    tv_free(v);
    free(v);
    return rc;
}
