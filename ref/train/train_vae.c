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

static int corpus_load(corpus *d, const tvae_options *o)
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
        /* the evaluator normalisation (spec humanml3d.md): feat_bias 5 on the root and the feet */
        if (i < 4 || i >= F - 4) d->std[i] /= 5.0f;
    }
    char path[4096], name[1024];
    snprintf(name, sizeof name, "%s.txt", o->split ? o->split : "train");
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
        if (o->max_clips > 0 && d->n >= o->max_clips) break;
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

/* One training window (spec "Training crops", the released VQMotionDataset):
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

int train_vae(const tvae_options *o, tvae_result *res)
{
    const mola_config *c = &o->cfg;
    tvae_result rdummy;
    if (!res) res = &rdummy;
    memset(res, 0, sizeof *res);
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
    openblas_set_num_threads(o->threads > 0 ? o->threads : 2);

    int rc = -1;
    corpus data;
    mola_model m;
    int model_ok = 0;
    param_set pv = { 0 }, pd = { 0 }, pall = { 0 };
    convnet ct, cmu, clv, cd, cs;
    int nets = 0;
    float *buf = NULL;
    FILE *logf = NULL;
    st_writer *dump = NULL; /* testing: the first iteration's dump */
    char ckpt_path[4200], desc[512], cfg_cmp[64];
    char *cfg_json = NULL;
    memset(&ct, 0, sizeof ct);
    (void)cfg_cmp;
    snprintf(ckpt_path, sizeof ckpt_path, "%s.ckpt", o->out_path);

    if (corpus_load(&data, o)) return -1;
    res->clips = data.n;
    if (mola_model_init(&m, c, MOLA_PART_VAE | MOLA_PART_DISC, o->seed)) goto done;
    model_ok = 1;
    memcpy(m.mean, data.mean, sizeof(float) * c->n_feats);
    memcpy(m.std, data.std, sizeof(float) * c->n_feats);

    cn_layer l_enc[MOLA_MAX_OPS], l_mu, l_lv, l_dec[MOLA_MAX_OPS], l_disc[MOLA_MAX_OPS];
    if (make_layers(l_enc, m.enc, m.n_enc, &pv) || make_layers(&l_mu, &m.enc_mu, 1, &pv) ||
        make_layers(&l_lv, &m.enc_logvar, 1, &pv) || make_layers(l_dec, m.dec, m.n_dec, &pv) ||
        make_layers(l_disc, m.disc, m.n_disc, &pd))
        goto done;
    /* one view of both sets for the checkpoint (same buffers, not owned) */
    pall.n = pall.cap = pv.n + pd.n;
    pall.p = malloc(sizeof(param) * pall.n);
    if (!pall.p) {
        mola_error("out of memory");
        goto done;
    }
    memcpy(pall.p, pv.p, sizeof(param) * pv.n);
    memcpy(pall.p + pv.n, pd.p, sizeof(param) * pd.n);

    int B = o->batch, W = o->window, L = W / f, Z = c->latent_dim, Cm = mola_motion_channels(c), F = c->n_feats;
    int Ce = mola_enc_in_channels(c), Wd = c->width, J = c->n_joints;
    if (convnet_init(&ct, l_enc, m.n_enc, Ce, B, W)) goto done;
    nets = 1;
    if (convnet_init(&cmu, &l_mu, 1, Wd, B, L)) goto done;
    nets = 2;
    if (convnet_init(&clv, &l_lv, 1, Wd, B, L)) goto done;
    nets = 3;
    if (convnet_init(&cd, l_dec, m.n_dec, Z, B, L)) goto done;
    nets = 4;
    if (convnet_init(&cs, l_disc, m.n_disc, Cm, B, W)) goto done;
    nets = 5;
    if (ct.T[ct.n] != L || cd.T[cd.n] != W || cs.T[cs.n] != L) {
        mola_error("window %d does not map to %d latent frames", W, L);
        goto done;
    }

    /* buffers (floats) */
    size_t nm = (size_t)B * W * Cm, nz = (size_t)Z * B * L, nh = (size_t)Wd * B * L, ne = (size_t)Ce * B * W;
    size_t total = 6 * nm + 6 * nz + 3 * nh + ne;
    buf = mola_calloc(total, sizeof(float));
    if (!buf) goto done;
    float *gt = buf;               // (B, W, Cm) rows
    float *gt_cbt = gt + nm;       // (Cm, B, W)
    float *pred = gt_cbt + nm;     // (B, W, Cm) decoder raw output, rows
    float *dpred = pred + nm;      // (B, W, Cm)
    float *fake = dpred + nm;      // (Cm, B, W) discriminator view of the output (flag through the sigmoid)
    float *draw = fake + nm;       // (Cm, B, W) d loss / d raw decoder output
    float *noise = draw + nm;      // (Z, B, L)
    float *zlat = noise + nz;      // (Z, B, L)
    float *dmu = zlat + nz;        // (Z, B, L)
    float *dlv = dmu + nz;         // (Z, B, L)
    float *dz = dlv + nz;          // (Z, B, L)
    float *mu_c = dz + nz;         // (Z, B, L) copy of mu (the head's buffer is reused)
    float *dfun = mu_c + nz;       // (Wd, B, L)
    float *ddir = dfun + nh;       // (Wd, B, L)
    float *dh = ddir + nh;         // (Wd, B, L)
    float *enc_in = dh + nh;       // (Ce, B, W)
    float *dfake = dpred;          /* reuse: d loss / d fake (Cm, B, W), after dpred is folded into draw */

    adamw ov, od;
    adamw_init(&ov, o->lr, 0.9, 0.99, 1e-8, 0.0);
    adamw_init(&od, o->lr, 0.9, 0.99, 1e-8, 0.0);
    mola_rng rng;
    mola_rng_seed(&rng, o->seed ^ 0x7261696e5f766165ull); /* the data / noise stream ("rain_vae") */
    long it0 = 0;
    describe(desc, sizeof desc, o);
    cfg_json = mola_config_json(c);
    if (!cfg_json) goto done;

    if (o->resume) {
        safetensors st;
        if (ckpt_load(ckpt_path, &pall, &ov, &st)) goto done;
        const char *stage = st_meta(&st, "stage"), *cj = st_meta(&st, "config"), *tr = st_meta(&st, "train");
        const char *its = st_meta(&st, "iteration"), *rs = st_meta(&st, "rng"), *dst = st_meta(&st, "disc_adam_step");
        const char *dlr = st_meta(&st, "disc_adam_lr");
        int ok = stage && !strcmp(stage, "vae") && its && rs && dst && dlr;
        if (!ok) {
            mola_error("%s: not a stage-1 (train-vae) checkpoint", ckpt_path);
            st_close(&st);
            goto done;
        }
        if (!cj || strcmp(cj, cfg_json) != 0) {
            mola_error("%s: the checkpoint was made with another config", ckpt_path);
            st_close(&st);
            goto done;
        }
        if (!tr || strcmp(tr, desc) != 0) {
            mola_error("%s: the checkpoint was made with other training options (%s)", ckpt_path, tr ? tr : "none");
            st_close(&st);
            goto done;
        }
        it0 = strtol(its, NULL, 10);
        rng.s = strtoull(rs, NULL, 10);
        od.step = strtol(dst, NULL, 10);
        od.lr = strtod(dlr, NULL);
        st_close(&st);
        if (it0 < 0) {
            mola_error("%s: bad iteration", ckpt_path);
            goto done;
        }
    }
    if (o->log_path) {
        if (o->resume ? train_log_truncate(o->log_path, LOG_HEADER, it0) : mola_write_file(o->log_path, LOG_HEADER, sizeof LOG_HEADER - 1))
            goto done;
        logf = fopen(o->log_path, "a");
        if (!logf) {
            mola_error("%s: %s", o->log_path, strerror(errno));
            goto done;
        }
    }
    ckpt_catch_signals();
    res->first_iter = it0;

    double t_start = mola_now(), t_last = 0, cpu_start = train_cpu_now();
    train_loss_track track = { 0 };
    long it = it0;
    int stopped = 0;
    for (; it < o->iters; it++) {
        losses_t ls;
        /* ---- learning rates: VAE with the warm-up ramp, discriminator without (released code) */
        long ms[1] = { o->milestone };
        int nms = o->milestone > 0 ? 1 : 0;
        ov.lr = lr_multistep(it, o->lr, o->warmup, ms, nms, o->gamma);
        od.lr = lr_multistep(it, o->lr, 0, ms, nms, o->gamma);

        /* ---- batch: gt (B, W, Cm) rows and (Cm, B, W) */
        for (int b = 0; b < B; b++)
            make_window(gt + (size_t)b * W * Cm, &data.clips[rand_int(&rng, data.n)], F, W, o->pad_frames, &rng);
        for (int ch = 0; ch < Cm; ch++)
            for (int b = 0; b < B; b++)
                for (int t = 0; t < W; t++) gt_cbt[((size_t)ch * B + b) * W + t] = gt[((size_t)b * W + t) * Cm + ch];
        for (int i = 0; i < Ce; i++) /* encoder input (spec "Encoder input") */
            memcpy(enc_in + (size_t)i * B * W, gt_cbt + (size_t)mola_enc_channel(c, i) * B * W, sizeof(float) * B * W);

        if (o->dump_path && it == it0) {
            dump = st_writer_new();
            if (!dump) goto done;
            for (int i = 0; i < pall.n; i++) {
                char dn[160];
                snprintf(dn, sizeof dn, "w.%s", pall.p[i].name);
                if (st_writer_add(dump, dn, NPY_F32, pall.p[i].ndim, pall.p[i].shape, pall.p[i].value)) goto dump_fail;
            }
            int64_t sg[3] = { B, W, Cm };
            if (st_writer_add(dump, "gt", NPY_F32, 3, sg, gt)) goto dump_fail;
        }

        /* ---- generator forward */
        param_set_zero_grad(&pv);
        const float *h = convnet_forward(&ct, enc_in, B, W);
        const float *mu = convnet_forward(&cmu, h, B, L);
        const float *lv = convnet_forward(&clv, h, B, L);
        memcpy(mu_c, mu, sizeof(float) * nz);
        for (size_t k = 0; k < nz; k++) noise[k] = (float)mola_randn_q16(&rng) / 65536.0f;
        for (size_t k = 0; k < nz; k++) zlat[k] = mu[k] + sqrtf(expf(lv[k])) * noise[k]; /* spec "Sampling" */
        const float *raw = convnet_forward(&cd, zlat, B, L); // (Cm, B, W)
        for (int ch = 0; ch < Cm; ch++)
            for (int b = 0; b < B; b++)
                for (int t = 0; t < W; t++) pred[((size_t)b * W + t) * Cm + ch] = raw[((size_t)ch * B + b) * W + t];

        /* ---- losses (spec "Stage-1 reconstruction loss"), gradients into dpred, dmu, dlv */
        int rows = B * W;
        memset(dpred, 0, sizeof(float) * nm);
        memset(dmu, 0, sizeof(float) * nz);
        memset(dlv, 0, sizeof(float) * nz);
        ls.feat = loss_smooth_l1_masked(dpred, pred, gt, rows, Cm, 0, F, 1.0f);
        ls.flag = loss_flag_bce(dpred, pred, gt, rows, Cm, 1.0f);
        ls.recon = ls.feat + ls.flag;
        ls.vel = loss_smooth_l1_masked(dpred, pred, gt, rows, Cm, 4, 4 + 3 * (J - 1), (float)o->vel_w);
        ls.kl = loss_kl(dmu, dlv, mu_c, lv, nz, (float)o->kl_w);
        for (int ch = 0; ch < Cm; ch++)
            for (int b = 0; b < B; b++)
                for (int t = 0; t < W; t++) draw[((size_t)ch * B + b) * W + t] = dpred[((size_t)b * W + t) * Cm + ch];

        /* ---- generator adversarial loss through the discriminator (weights untouched) */
        memcpy(fake, raw, sizeof(float) * nm);
        sigmoid(fake + (size_t)(Cm - 1) * B * W, fake + (size_t)(Cm - 1) * B * W, (size_t)B * W);
        const float *y = convnet_forward(&cs, fake, B, W); /* fun == dir in value */
        memset(dfun, 0, sizeof(float) * nh);
        memset(ddir, 0, sizeof(float) * nh);
        ls.gen = loss_san(dfun, ddir, y, y, nh, SAN_GENERATOR, (float)o->gan_w);
        memset(dfake, 0, sizeof(float) * nm);
        convnet_backward(&cs, dfake, dfun, ddir, 0);
        {
            /* d raw = d fake on the features; through the sigmoid on the flag row */
            float *dr = draw + (size_t)(Cm - 1) * B * W;
            const float *df = dfake + (size_t)(Cm - 1) * B * W, *s = fake + (size_t)(Cm - 1) * B * W;
            for (size_t k = 0; k < (size_t)(Cm - 1) * B * W; k++) draw[k] += dfake[k];
            for (int k = 0; k < B * W; k++) dr[k] += df[k] * s[k] * (1.0f - s[k]);
        }

        /* ---- generator backward: decoder, sampling, heads, trunk */
        memset(dz, 0, sizeof(float) * nz);
        convnet_backward(&cd, dz, draw, NULL, 1);
        for (size_t k = 0; k < nz; k++) {
            dmu[k] += dz[k];
            dlv[k] += dz[k] * noise[k] * 0.5f * sqrtf(expf(lv[k]));
        }
        memset(dh, 0, sizeof(float) * nh);
        convnet_backward(&cmu, dh, dmu, NULL, 1);
        convnet_backward(&clv, dh, dlv, NULL, 1);
        convnet_backward(&ct, NULL, dh, NULL, 1);
        if (dump) {
            for (int i = 0; i < pv.n; i++) {
                char dn[160];
                snprintf(dn, sizeof dn, "g.%s", pv.p[i].name);
                if (st_writer_add(dump, dn, NPY_F32, pv.p[i].ndim, pv.p[i].shape, pv.p[i].grad)) goto dump_fail;
            }
            float *nb = malloc(sizeof(float) * nz); /* noise as (B, Z, L) */
            if (!nb) goto dump_fail;
            for (int zc = 0; zc < Z; zc++)
                for (int b = 0; b < B; b++)
                    memcpy(nb + ((size_t)b * Z + zc) * L, noise + ((size_t)zc * B + b) * L, sizeof(float) * L);
            int64_t sn[3] = { B, Z, L };
            int bad_add = st_writer_add(dump, "noise", NPY_F32, 3, sn, nb);
            free(nb);
            if (bad_add) goto dump_fail;
        }
        adamw_step(&ov, &pv);

        /* ---- discriminator step: the detached generated windows first, reusing the
         * forward of the generator pass above (the discriminator has not changed
         * since, and the backward leaves the saved activations intact), then the
         * real windows */
        param_set_zero_grad(&pd);
        memset(dfun, 0, sizeof(float) * nh);
        memset(ddir, 0, sizeof(float) * nh);
        ls.dfake = loss_san(dfun, ddir, y, y, nh, SAN_FAKE, (float)o->gan_w);
        convnet_backward(&cs, NULL, dfun, ddir, 1);
        y = convnet_forward(&cs, gt_cbt, B, W);
        memset(dfun, 0, sizeof(float) * nh);
        memset(ddir, 0, sizeof(float) * nh);
        ls.dreal = loss_san(dfun, ddir, y, y, nh, SAN_REAL, (float)o->gan_w);
        convnet_backward(&cs, NULL, dfun, ddir, 1);
        if (dump) {
            for (int i = 0; i < pd.n; i++) {
                char dn[160];
                snprintf(dn, sizeof dn, "g.%s", pd.p[i].name);
                if (st_writer_add(dump, dn, NPY_F32, pd.p[i].ndim, pd.p[i].shape, pd.p[i].grad)) goto dump_fail;
            }
            float lv8[8] = { (float)ls.recon, (float)ls.feat, (float)ls.flag, (float)ls.vel,
                             (float)ls.kl,    (float)ls.gen,  (float)ls.dreal, (float)ls.dfake };
            int64_t s8 = 8;
            if (st_writer_add(dump, "losses", NPY_F32, 1, &s8, lv8) || st_writer_meta(dump, "config", cfg_json) ||
                st_writer_meta(dump, "train", desc) ||
                st_writer_save(dump, o->dump_path))
                goto dump_fail;
            st_writer_free(dump);
            dump = NULL;
        }
        adamw_step(&od, &pd);

        if (!isfinite(ls.recon) || !isfinite(ls.gen) || !isfinite(ls.dreal) || !isfinite(ls.dfake)) {
            mola_error("iteration %ld: the loss is not finite (recon %g, gen %g); lower --lr", it, ls.recon, ls.gen);
            goto done;
        }
        /* ---- bookkeeping */
        long k = it - it0;
        train_track_add(&track, k, ls.recon);
        if (logf) {
            fprintf(logf, "%ld\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\t%.9g\n", it, ov.lr, ls.recon, ls.feat,
                    ls.flag, ls.vel, ls.kl, ls.gen, ls.dreal, ls.dfake);
            fflush(logf);
        }
        double now = mola_now() - t_start;
        if (!mola_quiet && (now - t_last >= 0.25 || it + 1 == o->iters)) {
            double ips = (k + 1) / (now > 1e-9 ? now : 1e-9);
            char eta[32];
            train_fmt_eta(eta, sizeof eta, (o->iters - it - 1) / ips);
            fprintf(stderr, "\rtrain-vae %ld/%ld  recon %.4f vel %.4f kl %.3f gen %.4f disc %.4f  lr %.2e  %.2f it/s  ETA %s ",
                    it + 1, o->iters, ls.recon, ls.vel, ls.kl, ls.gen, ls.dreal + ls.dfake, ov.lr, ips, eta);
            t_last = now;
        }
        int save_now = o->checkpoint_every > 0 && (it + 1) % o->checkpoint_every == 0;
        stopped = ckpt_stop_requested || (o->stop_after > 0 && it + 1 == o->stop_after);
        if (save_now || stopped) {
            char its[32], rs[32], dst[32], dlr[40];
            snprintf(its, sizeof its, "%ld", it + 1);
            snprintf(rs, sizeof rs, "%" PRIu64, rng.s);
            snprintf(dst, sizeof dst, "%ld", od.step);
            snprintf(dlr, sizeof dlr, "%.17g", od.lr);
            ckpt_meta meta[] = { { "stage", "vae" }, { "iteration", its }, { "rng", rs }, { "disc_adam_step", dst },
                                 { "disc_adam_lr", dlr }, { "config", cfg_json }, { "train", desc } };
            if (ckpt_save(ckpt_path, &pall, &ov, meta, (int)(sizeof meta / sizeof meta[0]))) goto done;
        }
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
                    ckpt_path);
        rc = 0;
        goto done;
    }
    /* final checkpoint (a later --resume with more --iters continues from here) and the model file */
    {
        char its[32], rs[32], dst[32], dlr[40];
        snprintf(its, sizeof its, "%ld", it);
        snprintf(rs, sizeof rs, "%" PRIu64, rng.s);
        snprintf(dst, sizeof dst, "%ld", od.step);
        snprintf(dlr, sizeof dlr, "%.17g", od.lr);
        ckpt_meta meta[] = { { "stage", "vae" }, { "iteration", its }, { "rng", rs }, { "disc_adam_step", dst },
                             { "disc_adam_lr", dlr }, { "config", cfg_json }, { "train", desc } };
        if (ckpt_save(ckpt_path, &pall, &ov, meta, (int)(sizeof meta / sizeof meta[0]))) goto done;
        char trained[640];
        snprintf(trained, sizeof trained, "mola train-vae: %ld iterations, %d clips, %s", it, data.n, desc);
        const char *extra[] = { "training", trained };
        if (mola_model_save(&m, o->out_path, MOLA_PART_VAE | MOLA_PART_DISC, extra, 1)) goto done;
    }
    rc = 0;
    goto done;
dump_fail:
    mola_error("%s: cannot write the step dump", o->dump_path);
done:
    st_writer_free(dump);
    if (logf) fclose(logf);
    free(buf);
    free(cfg_json);
    if (nets > 0) convnet_free(&ct);
    if (nets > 1) convnet_free(&cmu);
    if (nets > 2) convnet_free(&clv);
    if (nets > 3) convnet_free(&cd);
    if (nets > 4) convnet_free(&cs);
    free(pall.p);
    param_set_free(&pv);
    param_set_free(&pd);
    if (model_ok) mola_model_free(&m);
    corpus_free(&data);
    return rc;
}
