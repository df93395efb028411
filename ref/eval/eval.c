/* eval.c — the evaluation protocol (eval.h). */
#include "eval.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "infer/motion.h"
#include "text/textenc.h"
#include "io/util.h"

#define MIN(a, b) ((a) < (b) ? (a) : (b))

int eval_text_features(float *out, const evaluator *ev, const ds_caption *const *caps, int N)
{
    const evaluator_config *c = &ev->cfg;
    if (!ev->w.word_vectors || !ev->vocab_words) {
        mola_error("evaluator: no word vectors / vocabulary (not a trained evaluator)");
        return -1;
    }
    const int L = c->max_tokens, B = EVAL_BATCH;
    int *ids = mola_malloc((size_t)B * L * sizeof(int)), *pos = mola_malloc((size_t)B * L * sizeof(int));
    int lens[EVAL_BATCH];
    evaluator_text_acts a;
    int rc = -1, acts = 0;
    if (!ids || !pos) goto done;
    if (evaluator_text_acts_init(&a, c, B)) goto done;
    acts = 1;
    for (int i0 = 0; i0 < N; i0 += B) {
        int nb = MIN(B, N - i0);
        for (int b = 0; b < nb; b++) {
            int n_unk;
            const ds_caption *cp = caps[i0 + b];
            lens[b] = textenc_sequence(ids + (size_t)b * L, pos + (size_t)b * L, ev, cp->tokens, cp->n_tokens,
                                       &n_unk, NULL, 0);
        }
        if (evaluator_text_forward_ids(ev, &a, out + (size_t)i0 * c->coemb, ids, pos, lens, nb, L)) goto done;
    }
    rc = 0;
done:
    if (acts) evaluator_text_acts_free(&a);
    free(ids);
    free(pos);
    return rc;
}

int eval_motion_features(float *out, const evaluator *ev, const float *motion, const int *lens, int N, int T,
                         int C)
{
    const evaluator_config *c = &ev->cfg;
    const int Tm = c->max_motion_len, B = EVAL_BATCH, u = c->unit_length;
    if (C < c->dim_pose) {
        mola_error("motions have %d features, the evaluator reads %d", C, c->dim_pose);
        return -1;
    }
    float *buf = mola_calloc((size_t)B * Tm * C, sizeof(float)); // (B, Tm, C) zero-padded windows
    int bl[EVAL_BATCH];
    evaluator_motion_acts a;
    int rc = -1, acts = 0;
    if (!buf) goto done;
    if (evaluator_motion_acts_init(&a, c, B)) goto done;
    acts = 1;
    for (int i0 = 0; i0 < N; i0 += B) {
        int nb = MIN(B, N - i0);
        memset(buf, 0, (size_t)B * Tm * C * sizeof(float));
        for (int b = 0; b < nb; b++) {
            int len = MIN(MIN(lens[i0 + b], T), Tm);
            len -= len % u; /* doc/model.md "Evaluator networks": lengths rounded down to a multiple of 4 */
            if (len < u) {
                mola_error("motion %d: length %d, the evaluator needs at least %d frames", i0 + b, lens[i0 + b], u);
                goto done;
            }
            bl[b] = len;
            memcpy(buf + (size_t)b * Tm * C, motion + (size_t)(i0 + b) * T * C, (size_t)len * C * sizeof(float));
        }
        if (evaluator_motion_forward(ev, &a, out + (size_t)i0 * c->coemb, buf, bl, nb, Tm, C)) goto done;
    }
    rc = 0;
done:
    if (acts) evaluator_motion_acts_free(&a);
    free(buf);
    return rc;
}

/* ---- the protocol -------------------------------------------------------- */

/* The evaluation loader's window of clip i (eval.h step 2). */
static void draw_window(eval_request *q, const dataset *ds, int i, int Tm, int u, mola_rng *r)
{
    const ds_clip *cl = &ds->clips[i];
    int len = MIN(cl->T, Tm);
    len -= len % u;
    if (len > u && metrics_rand_below(r, 3) == 0) len -= u; /* the loader's coin: one unit shorter */
    q->clip = i;
    q->length = len;
    q->start = cl->T > len ? (int)metrics_rand_below(r, (uint32_t)(cl->T - len + 1)) : 0;
}

int eval_real_generator(void *ctx, float *motion, int *lens, const eval_request *req, int B, int Tmax,
                        uint64_t seed)
{
    (void)seed;
    const dataset *ds = ctx;
    for (int b = 0; b < B; b++) {
        const eval_request *q = &req[b];
        if (q->length > Tmax || q->clip < 0 || q->clip >= ds->n_clips) {
            mola_error("real generator: bad request %d", b);
            return -1;
        }
        if (ds_window(motion + (size_t)b * Tmax * ds->C, ds, q->clip, q->start, q->length, Tmax) < 0) {
            mola_error("real generator: window out of clip %d", q->clip);
            return -1;
        }
        lens[b] = q->length;
    }
    return 0;
}

/* Generate rows req (n) in batches of EVAL_BATCH into motion (n, Tm, C). */
static int generate_rows(float *motion, int *lens, const eval_request *req, int n, int Tm, int C,
                         eval_generate_fn gen, void *ctx, uint64_t seed, eval_result *res)
{
    for (int i0 = 0; i0 < n; i0 += EVAL_BATCH) {
        int nb = MIN(EVAL_BATCH, n - i0);
        double t0 = mola_now();
        memset(motion + (size_t)i0 * Tm * C, 0, (size_t)nb * Tm * C * sizeof(float));
        if (gen(ctx, motion + (size_t)i0 * Tm * C, lens + i0, req + i0, nb, Tm,
                seed ^ ((uint64_t)(i0 / EVAL_BATCH + 1) * 0x9e3779b97f4a7c15ull)))
            return -1;
        res->gen_seconds += mola_now() - t0;
        res->generated += nb;
        for (int b = 0; b < nb; b++)
            if (lens[i0 + b] < 1 || lens[i0 + b] > Tm) {
                mola_error("generator: length %d of row %d out of [1, %d]", lens[i0 + b], i0 + b, Tm);
                return -1;
            }
    }
    return 0;
}

int eval_generation(eval_result *res, metrics_set *reps_gen, metrics_set *reps_real, const dataset *ds,
                    const evaluator *ev, eval_generate_fn gen, void *gen_ctx, const eval_options *o)
{
    memset(res, 0, sizeof *res);
    const evaluator_config *c = &ev->cfg;
    const int D = c->coemb, Tm = c->max_motion_len, C = ds->C, u = c->unit_length;
    int N = ds->n_clips;
    if (o->max_samples > 0 && o->max_samples < N) N = o->max_samples;
    const int K = o->mm_texts, R = METRICS_MM_REPEATS;
    if (o->reps < 1) {
        mola_error("--reps: %d, need at least 1", o->reps);
        return -1;
    }
    if (N < METRICS_BATCH) {
        mola_error("%s: %d clips in the split, need at least %d (one R-Precision batch)", ds->root, N,
                   METRICS_BATCH);
        return -1;
    }
    if (K < 0 || K > N) {
        mola_error("--mm-texts: %d out of [0, %d] (the clips used)", K, N);
        return -1;
    }
    if (C < c->dim_pose) {
        mola_error("%s: %d features, the evaluator reads %d", ds->root, C, c->dim_pose);
        return -1;
    }
    double t_start = mola_now();
    int rc = -1;
    const int Nm = N > K * R ? N : K * R; /* rows of the motion buffer */
    int *order = mola_malloc((size_t)N * sizeof(int));
    eval_request *reqmm = K ? mola_malloc((size_t)K * R * sizeof *reqmm) : NULL;
    eval_request *req = mola_malloc((size_t)N * sizeof *req), *req2 = mola_malloc((size_t)N * sizeof *req2);
    const ds_caption **caps = mola_malloc((size_t)N * sizeof *caps);
    float *motion = mola_malloc((size_t)Nm * Tm * C * sizeof(float)); // (Nm, Tm, C)
    int *lens = mola_malloc((size_t)Nm * sizeof(int));
    float *tf = mola_malloc((size_t)N * D * sizeof(float));     // (N, D) text features
    float *rf = mola_malloc((size_t)N * D * sizeof(float));     // (N, D) real motion features
    float *rf2 = mola_malloc((size_t)N * D * sizeof(float));    // (N, D) second real draw
    float *gf = mola_malloc((size_t)N * D * sizeof(float));     // (N, D) generated
    float *mmf = K ? mola_malloc((size_t)K * R * D * sizeof(float)) : NULL; // (K, R, D)
    metrics_set *rg = mola_malloc((size_t)o->reps * sizeof *rg), *rr = mola_malloc((size_t)o->reps * sizeof *rr);
    if (!order || (K && !reqmm) || !req || !req2 || !caps || !motion || !lens || !tf || !rf || !rf2 || !gf || (K && !mmf) || !rg ||
        !rr)
        goto done;

    for (int rep = 0; rep < o->reps; rep++) {
        mola_rng rng;
        mola_rng_seed(&rng, o->seed * 1000003u + (uint64_t)rep);
        for (int i = 0; i < N; i++) order[i] = i;
        for (int i = N - 1; i > 0; i--) { /* Fisher-Yates */
            int j = (int)metrics_rand_below(&rng, (uint32_t)(i + 1)), t = order[i];
            order[i] = order[j];
            order[j] = t;
        }
        for (int i = 0; i < N; i++) {
            const ds_clip *cl = &ds->clips[order[i]];
            caps[i] = &cl->captions[metrics_rand_below(&rng, (uint32_t)cl->n_captions)];
            draw_window(&req[i], ds, order[i], Tm, u, &rng);
            req[i].caption = caps[i];
        }
        for (int i = 0; i < N; i++) {
            draw_window(&req2[i], ds, order[i], Tm, u, &rng);
            req2[i].caption = caps[i];
        }
        uint64_t gseed = mola_rng_next(&rng);
        /* real windows: the perfect generator of the same requests */
        if (generate_rows(motion, lens, req, N, Tm, C, eval_real_generator, (void *)ds, 0, &(eval_result){ 0 }) ||
            eval_motion_features(rf, ev, motion, lens, N, Tm, C))
            goto done;
        if (generate_rows(motion, lens, req2, N, Tm, C, eval_real_generator, (void *)ds, 0, &(eval_result){ 0 }) ||
            eval_motion_features(rf2, ev, motion, lens, N, Tm, C))
            goto done;
        if (eval_text_features(tf, ev, caps, N)) goto done;
        if (o->progress) mola_progress("eval: generating", rep, o->reps);
        if (generate_rows(motion, lens, req, N, Tm, C, gen, gen_ctx, gseed, res) ||
            eval_motion_features(gf, ev, motion, lens, N, Tm, C))
            goto done;
        if (K) { /* MModality: R generations for each of the first K texts of the order */
            for (int k = 0; k < K; k++)
                for (int j = 0; j < R; j++) reqmm[(size_t)k * R + j] = req[k];
            if (generate_rows(motion, lens, reqmm, K * R, Tm, C, gen, gen_ctx, gseed ^ 0x6d6d6f64616c6974ull, res) ||
                eval_motion_features(mmf, ev, motion, lens, K * R, Tm, C))
                goto done;
        }
        int used;
        if (metrics_compute(&rg[rep], &rr[rep], &used, rf, gf, tf, N, D, mmf, K, R, &rng)) goto done;
        if (metrics_fid(&rr[rep].fid, rf, N, rf2, N, D)) goto done;
        res->n_used = used;
    }
    if (o->progress) mola_progress_end();
    metrics_summarize(&res->gen_mean, &res->gen_conf, rg, o->reps);
    metrics_summarize(&res->real_mean, &res->real_conf, rr, o->reps);
    res->real_mean.mmodality = res->real_conf.mmodality = NAN;
    if (!K) res->gen_mean.mmodality = res->gen_conf.mmodality = NAN;
    if (reps_gen) memcpy(reps_gen, rg, (size_t)o->reps * sizeof *rg);
    if (reps_real) memcpy(reps_real, rr, (size_t)o->reps * sizeof *rr);
    res->n_samples = N;
    res->reps = o->reps;
    res->seconds = mola_now() - t_start;
    rc = 0;
done:
    if (rc && o->progress) mola_progress_end();
    free(order);
    free(req);
    free(reqmm);
    free(req2);
    free(caps);
    free(motion);
    free(lens);
    free(tf);
    free(rf);
    free(rf2);
    free(gf);
    free(mmf);
    free(rg);
    free(rr);
    return rc;
}

/* ---- the float model ----------------------------------------------------- */

int eval_gen_length(const mola_config *c, int length, int Tmax, int real_length)
{
    if (!real_length) return 0;
    if (length < c->min_frames) length = c->min_frames;
    if (length > c->max_frames) length = c->max_frames;
    if (length > Tmax) length = Tmax;
    return length;
}

int eval_float_generator(void *ctx_, float *motion, int *lens, const eval_request *req, int B, int Tmax,
                         uint64_t seed)
{
    const eval_float_ctx *ctx = ctx_;
    const mola_model *m = ctx->m;
    const dataset *ds = ctx->ds;
    const mola_config *c = &m->cfg;
    const int Dt = c->dit_dim, Cm = mola_motion_channels(c), F = c->n_feats;
    if (F != ds->C) {
        mola_error("%s: the model has %d features, the dataset %d", m->path, F, ds->C);
        return -1;
    }
    int rc = -1, q = mola_quiet, qw = mola_mute_warnings;
    int *done_ = mola_calloc((size_t)B, sizeof(int)), *idx = mola_malloc((size_t)B * sizeof(int));
    float *text = mola_malloc((size_t)B * Dt * sizeof(float)); // (B, Dt)
    float *lat = NULL, *mot = NULL, *raw = mola_malloc((size_t)(c->max_frames + 8) * F * sizeof(float));
    int *gl = mola_malloc((size_t)B * sizeof(int));
    if (!done_ || !idx || !text || !raw || !gl) goto done;
    for (int b0 = 0; b0 < B; b0++) {
        if (done_[b0]) continue;
        /* the rows of this length */
        int len = eval_gen_length(c, req[b0].length, Tmax, ctx->real_length), nb = 0;
        for (int b = b0; b < B; b++) {
            int lb = eval_gen_length(c, req[b].length, Tmax, ctx->real_length);
            if (!done_[b] && lb == len) {
                idx[nb++] = b;
                done_[b] = 1;
            }
        }
        mola_quiet = mola_mute_warnings = 1; /* per-caption unknown-word warnings and sampler progress would flood stderr */
        for (int k = 0; k < nb; k++)
            if (mola_text_encode(m, text + (size_t)k * Dt, req[idx[k]].caption->text)) {
                mola_quiet = q, mola_mute_warnings = qw;
                goto done;
            }
        const int L = mola_latent_frames(c, len), T = L * mola_latent_factor(c);
        free(lat);
        free(mot);
        lat = mola_malloc((size_t)nb * c->latent_dim * L * sizeof(float));
        mot = mola_malloc((size_t)nb * T * Cm * sizeof(float));
        if (!lat || !mot) {
            mola_quiet = q, mola_mute_warnings = qw;
            goto done;
        }
        int er = mola_generate(m, lat, mot, gl, text, nb, len, ctx->steps, ctx->guidance, NULL,
                               seed ^ ((uint64_t)len * 0xbf58476d1ce4e5b9ull));
        mola_quiet = q, mola_mute_warnings = qw;
        if (er) goto done;
        for (int k = 0; k < nb; k++) {
            int n = MIN(gl[k], Tmax);
            /* model statistics -> raw features -> the dataset's statistics */
            motion_denormalize(raw, mot + (size_t)k * T * Cm, m->mean, m->std, n, Cm, F);
            motion_normalize(motion + (size_t)idx[k] * Tmax * F, raw, ds->mean, ds->std, n, F);
            lens[idx[k]] = n;
        }
    }
    rc = 0;
done:
    free(done_);
    free(idx);
    free(text);
    free(lat);
    free(mot);
    free(raw);
    free(gl);
    return rc;
}

/* ---- stage-1 reconstruction ---------------------------------------------- */

/* The VAE round trip of one motion: raw (T, F) raw features -> the model's
 * statistics with the flag channel 1 (the motion runs) -> mu -> decoded ->
 * raw2 (T, F) raw features (raw2 may be raw: raw is read before raw2 is
 * written).  Scratch: x, y (T, Cm), mu (Z, T / latent factor). */
static int vae_round_trip(float *raw2, const float *raw, int T, const mola_model *m, float *x, float *y, float *mu)
{
    const mola_config *c = &m->cfg;
    const int F = c->n_feats, Cm = mola_motion_channels(c);
    for (int t = 0; t < T; t++) {
        for (int k = 0; k < F; k++) x[(size_t)t * Cm + k] = (raw[(size_t)t * F + k] - m->mean[k]) / m->std[k];
        for (int k = F; k < Cm; k++) x[(size_t)t * Cm + k] = 1.0f;
    }
    if (mola_vae_encode(m, mu, NULL, x, T) || mola_vae_decode(m, y, mu, mola_vae_latent_len(c, T), 1)) return -1;
    motion_denormalize(raw2, y, m->mean, m->std, T, Cm, F);
    return 0;
}

int eval_recon_generator(void *ctx_, float *motion, int *lens, const eval_request *req, int B, int Tmax,
                         uint64_t seed)
{
    (void)seed;
    const eval_float_ctx *ctx = ctx_;
    const mola_model *m = ctx->m;
    const dataset *ds = ctx->ds;
    const mola_config *c = &m->cfg;
    const int F = c->n_feats, Cm = mola_motion_channels(c), fac = mola_latent_factor(c);
    if (F != ds->C) {
        mola_error("%s: the model has %d features, the dataset %d", m->path, F, ds->C);
        return -1;
    }
    int rc = -1;
    float *win = mola_malloc((size_t)Tmax * F * sizeof(float));  // (Tmax, F) the real window, dataset's statistics
    float *raw = mola_malloc((size_t)Tmax * F * sizeof(float));  // (Tmax, F) raw features
    float *x = mola_malloc((size_t)Tmax * Cm * sizeof(float));   // (T, Cm) model-normalised + flag
    float *y = mola_malloc((size_t)Tmax * Cm * sizeof(float));   // (T, Cm) decoded
    float *mu = mola_malloc((size_t)c->latent_dim * (Tmax / fac + 1) * sizeof(float)); // (Z, T/fac)
    if (!win || !raw || !x || !y || !mu) goto done;
    for (int b = 0; b < B; b++) {
        const eval_request *q = &req[b];
        if (q->length > Tmax || q->clip < 0 || q->clip >= ds->n_clips ||
            ds_window(win, ds, q->clip, q->start, q->length, Tmax) < 0) {
            mola_error("reconstruction generator: bad request %d", b);
            goto done;
        }
        int T = q->length - q->length % fac;
        if (T < fac) T = fac;
        if (ds->normalized)
            motion_denormalize(raw, win, ds->mean, ds->std, T, F, F);
        else
            memcpy(raw, win, (size_t)T * F * sizeof(float));
        if (vae_round_trip(raw, raw, T, m, x, y, mu)) goto done; /* in place */
        float *out = motion + (size_t)b * Tmax * F;
        if (ds->normalized)
            motion_normalize(out, raw, ds->mean, ds->std, T, F);
        else
            memcpy(out, raw, (size_t)T * F * sizeof(float));
        lens[b] = T;
    }
    rc = 0;
done:
    free(win);
    free(raw);
    free(x);
    free(y);
    free(mu);
    return rc;
}

/* The motion-VAE figures of one clip, added to the sums: root-relative joint
 * errors (*rel, per joint), PA-MPJPE (*pa, per frame) and the acceleration
 * errors (*acc over *acc_n joint-frames).  Real j1, reconstructed j2 (T, J, 3),
 * overwritten with their root-relative joints. */
static void recon_pose_errors(double *rel, double *pa, double *acc, long *acc_n, float *j1, float *j2, int T, int J)
{
    for (int t = 0; t < T; t++) {
        *pa += metrics_pa_mpjpe_frame(j2 + (size_t)t * J * 3, j1 + (size_t)t * J * 3, J);
        float *a = j1 + (size_t)t * J * 3, *b = j2 + (size_t)t * J * 3;
        for (int j = J - 1; j >= 0; j--) /* the pelvis (joint 0) last: it is the reference */
            for (int k = 0; k < 3; k++) a[3 * j + k] -= a[k], b[3 * j + k] -= b[k];
        for (int j = 0; j < J; j++) {
            double dx = a[3 * j] - b[3 * j], dy = a[3 * j + 1] - b[3 * j + 1], dz = a[3 * j + 2] - b[3 * j + 2];
            *rel += sqrt(dx * dx + dy * dy + dz * dz);
        }
    }
    for (int t = 1; t + 1 < T; t++)
        for (int j = 0; j < J; j++) {
            double d2 = 0;
            for (int k = 0; k < 3; k++) {
                size_t i0 = ((size_t)(t - 1) * J + j) * 3 + k, i1 = i0 + (size_t)J * 3, i2 = i1 + (size_t)J * 3;
                double e = (j1[i0] - 2.0 * j1[i1] + j1[i2]) - (j2[i0] - 2.0 * j2[i1] + j2[i2]);
                d2 += e * e;
            }
            *acc += sqrt(d2);
            (*acc_n)++;
        }
}

int eval_recon(eval_recon_result *res, const dataset *ds, const evaluator *ev, const mola_model *m, int N)
{
    memset(res, 0, sizeof *res);
    const mola_config *c = &m->cfg;
    const int F = c->n_feats, Cm = mola_motion_channels(c), J = c->n_joints, Tm = ev->cfg.max_motion_len;
    const int D = ev->cfg.coemb, fac = mola_latent_factor(c);
    if (F != ds->C) {
        mola_error("%s: the model has %d features, the dataset %d", m->path, F, ds->C);
        return -1;
    }
    if (N <= 0 || N > ds->n_clips) N = ds->n_clips;
    if (N < 2) {
        mola_error("%s: %d clips, the reconstruction FID needs at least 2", ds->root, N);
        return -1;
    }
    double t0 = mola_now();
    int rc = -1;
    float *real = mola_calloc((size_t)N * Tm * F, sizeof(float)); // (N, Tm, F) dataset-normalised
    float *rec = mola_calloc((size_t)N * Tm * F, sizeof(float));  // (N, Tm, F)
    int *lens = mola_malloc((size_t)N * sizeof(int));
    float *x = mola_malloc((size_t)Tm * Cm * sizeof(float));   // (T, Cm) model-normalised + flag
    float *y = mola_malloc((size_t)Tm * Cm * sizeof(float));   // (T, Cm) decoded
    float *raw = mola_malloc((size_t)Tm * F * sizeof(float));  // (T, F)
    float *raw2 = mola_malloc((size_t)Tm * F * sizeof(float)); // (T, F)
    float *mu = mola_malloc((size_t)c->latent_dim * (Tm / fac + 1) * sizeof(float)); // (Z, T/4)
    float *j1 = mola_malloc((size_t)Tm * J * 3 * sizeof(float)), *j2 = mola_malloc((size_t)Tm * J * 3 * sizeof(float));
    float *f1 = mola_malloc((size_t)N * D * sizeof(float)), *f2 = mola_malloc((size_t)N * D * sizeof(float));
    if (!real || !rec || !lens || !x || !y || !raw || !raw2 || !mu || !j1 || !j2 || !f1 || !f2) goto done;
    double err = 0, rel = 0, pa = 0, acc = 0;
    long count = 0, frames = 0, acc_count = 0;
    for (int i = 0; i < N; i++) {
        const ds_clip *cl = &ds->clips[i];
        int T = MIN(cl->T, Tm);
        T -= T % (fac > 4 ? fac : 4);
        lens[i] = T;
        /* dataset-normalised -> raw -> model-normalised, flag 1 (the motion runs) */
        if (ds->normalized)
            motion_denormalize(raw, cl->motion, ds->mean, ds->std, T, F, F);
        else
            memcpy(raw, cl->motion, (size_t)T * F * sizeof(float));
        memcpy(real + (size_t)i * Tm * F, cl->motion, (size_t)T * F * sizeof(float));
        if (!ds->normalized) motion_normalize(real + (size_t)i * Tm * F, raw, ds->mean, ds->std, T, F);
        if (vae_round_trip(raw2, raw, T, m, x, y, mu)) goto done;
        motion_normalize(rec + (size_t)i * Tm * F, raw2, ds->mean, ds->std, T, F);
        recover_from_ric(j1, raw, T, J, F);
        recover_from_ric(j2, raw2, T, J, F);
        for (int p = 0; p < T * J; p++) {
            double dx = j1[3 * p] - j2[3 * p], dy = j1[3 * p + 1] - j2[3 * p + 1], dz = j1[3 * p + 2] - j2[3 * p + 2];
            err += sqrt(dx * dx + dy * dy + dz * dz);
            count++;
        }
        recon_pose_errors(&rel, &pa, &acc, &acc_count, j1, j2, T, J);
        frames += T;
    }
    if (eval_motion_features(f1, ev, real, lens, N, Tm, F) || eval_motion_features(f2, ev, rec, lens, N, Tm, F) ||
        metrics_fid(&res->fid, f1, N, f2, N, D))
        goto done;
    res->mpjpe_mm = 1000.0 * err / (double)count; /* joints are in metres */
    res->mpjpe_rel_mm = 1000.0 * rel / (double)count;
    res->pa_mpjpe_mm = 1000.0 * pa / (double)frames;
    res->accel_mm = acc_count ? 1000.0 * acc / (double)acc_count : 0;
    res->n = N;
    res->seconds = mola_now() - t0;
    rc = 0;
done:
    free(real);
    free(rec);
    free(lens);
    free(x);
    free(y);
    free(raw);
    free(raw2);
    free(mu);
    free(j1);
    free(j2);
    free(f1);
    free(f2);
    return rc;
}
