/* eval.h — the paper's evaluation protocol (appendix D and E.2;
 * doc/model.md "Metrics"): generation quality of a
 * text-to-motion generator on a dataset split with 20 repetitions and
 * 95 % intervals, stage-1 reconstruction quality, and the guidance sweep.
 *
 * One repetition (eval_generation), for the first N clips of the split
 * (N = all, or --max-samples):
 *   1. a random permutation of the N clips (the captions "in a shuffled
 *      order drawn from the seed"; R-Precision batches of 32 are
 *      consecutive rows of that order, a last partial batch is dropped);
 *   2. per clip, one of its captions uniformly, and a window of the real
 *      motion as the text-to-motion evaluation loader cuts it: the length
 *      min(T, max_motion_len) rounded down to a multiple of unit_length (4),
 *      one unit shorter with probability 1/3 (the loader's "coin"), at a
 *      uniform start;
 *   3. the generator makes one motion per (caption, length), in batches of
 *      32 rows;
 *   4. evaluator features of the texts, the real windows and the generated
 *      motions (normalised with the dataset's statistics, zero-padded to
 *      max_motion_len, lengths rounded down to multiples of 4 — inside
 *      evaluator_motion_forward), and metrics_compute (R-Precision, FID,
 *      MMDist, Diversity and, with mm_texts > 0, MModality over the first
 *      mm_texts clips of the order, 30 generations each);
 *   5. the real row's FID: FID between the real windows of step 2 and a
 *      second, independent draw of windows of the same clips (the real-vs-
 *      real figure of the released tables is of this kind; it is not 0
 *      because the windows differ).
 * The repetitions' figures are summarised as mean ± 1.96 σ / √reps
 * (metrics_summarize, population σ).
 *
 * The generator is a callback, so the model engines (float, fixed) and the
 * tests' "perfect generator" (the real windows themselves) share the code.
 * Errors: 0 / -1 after one mola_error (util.h).
 */
#ifndef MOLA_EVAL_H
#define MOLA_EVAL_H

#include <stdint.h>

#include "data/dataset.h"
#include "text/evaluator.h"
#include "metrics.h"
#include "infer/model.h"

#define EVAL_BATCH METRICS_BATCH /* rows per generator / evaluator call */

/* A request to the generator: caption and length of each of B rows. */
typedef struct {
    const ds_caption *caption; /* text to condition on */
    int clip;                  /* index of the clip in the dataset (the perfect generator reads it) */
    int start;                 /* start frame of the real window (likewise) */
    int length;                /* frames wanted: a multiple of 4, 4..max_motion_len */
} eval_request;

/* Generator: motion (B, Tmax, C) normalised with ds's statistics (C = ds->C,
 * zero after each row's length), lens (B) the frames made (1..Tmax).  seed
 * fixes the draw; different seeds give different motions for the same
 * request (MModality).  Returns 0 / -1 with mola_error. */
typedef int (*eval_generate_fn)(void *ctx, float *motion, int *lens, const eval_request *req, int B, int Tmax,
                                uint64_t seed);

typedef struct {
    int reps;         /* repetitions, >= 1 (20 in the protocol) */
    uint64_t seed;
    int mm_texts;     /* K texts for MModality (0: none) */
    int max_samples;  /* clips of the split used (0: all) */
    int progress;     /* 1: progress lines on stderr */
} eval_options;

typedef struct {
    metrics_set gen_mean, gen_conf;   /* the generator's row (mmodality NAN without mm_texts) */
    metrics_set real_mean, real_conf; /* the real row: r_precision, mm_dist, diversity, fid (vs a second draw) */
    int n_samples;                    /* clips used */
    int n_used;                       /* rows in complete R-Precision batches */
    int reps;
    long generated;                   /* motions generated (MModality included) */
    double gen_seconds;               /* wall time in the generator */
    double seconds;                   /* wall time of the whole evaluation */
} eval_result;

/* out (N, coemb) text features of N captions (batches of EVAL_BATCH).
 * Words not in the evaluator's vocabulary are read as unk. */
int eval_text_features(float *out, const evaluator *ev, const ds_caption *const *caps, int N);

/* out (N, coemb) motion features of motion (N, T, C) normalised features
 * (C >= dim_pose; T any >= 4: frames past max_motion_len are not read),
 * lens (N) frames each (rounded down to a multiple of unit_length and
 * capped at max_motion_len here). */
int eval_motion_features(float *out, const evaluator *ev, const float *motion, const int *lens, int N, int T,
                         int C);

/* The protocol above.  reps_gen / reps_real (o->reps) may be NULL; they get
 * each repetition's figures. */
int eval_generation(eval_result *res, metrics_set *reps_gen, metrics_set *reps_real, const dataset *ds,
                    const evaluator *ev, eval_generate_fn gen, void *gen_ctx, const eval_options *o);

/* The perfect generator: the real window of each request (ctx = the dataset). */
int eval_real_generator(void *ctx, float *motion, int *lens, const eval_request *req, int B, int Tmax,
                        uint64_t seed);

/* The float model as generator: mola_text_encode of each caption, DDIM
 * with `steps` steps and guidance `guidance`, then de-normalised with the
 * model's statistics and normalised with the dataset's.  Length: as the
 * official evaluation (eval_mola.py, evaluation_stage2: `_diffusion_reverse(
 * text, lengths=None)`), the latent is (Z, max_frames/4) and the decoded
 * flag decides where each motion ends (doc/model.md "Generation length"), cut to
 * Tmax; with real_length 1, the request's length instead (a target length
 * N gives a latent of (N + 4) // 4 frames; rows of equal length share one
 * batched call). */
typedef struct {
    const mola_model *m;
    const dataset *ds;
    int steps;
    float guidance;
    int real_length; /* 0: the official protocol (the flag decides); 1: generate at the real window's length */
} eval_float_ctx;
/* The target length a generator passes to the sampler for a requested one:
 * 0 (no target: the flag decides) unless real_length; then the request's
 * clamped to the model's [min_frames, max_frames] and to Tmax.  Both
 * engines' generators use it, so they group rows by length identically. */
int eval_gen_length(const mola_config *c, int length, int Tmax, int real_length);
int eval_float_generator(void *ctx, float *motion, int *lens, const eval_request *req, int B, int Tmax,
                         uint64_t seed);

/* The VAE alone as generator (the ceiling of any denoiser on this VAE): each
 * request's real window (as the real row cuts it) encoded to mu with the
 * flag channel 1, decoded at the window's length, and returned in the
 * dataset's statistics; the caption is not read.  ctx: eval_float_ctx (m, ds;
 * steps and guidance unused).  Deterministic (no sampling). */
int eval_recon_generator(void *ctx, float *motion, int *lens, const eval_request *req, int B, int Tmax,
                         uint64_t seed);

/* Stage-1 reconstruction on the first N clips (0: all): each clip's first
 * min(T, max_motion_len) frames rounded down to a multiple of 4, encoded
 * (mu, flag channel 1) and decoded.  mpjpe_mm = mean over clips, frames and
 * joints of |joints_real - joints_rec| in millimetres, joints from
 * recover_from_ric of the de-normalised features; fid = FID of the
 * reconstructions' evaluator features against the real ones.  In the
 * conventions of motion VAEs (the same joints): mpjpe_rel_mm with each
 * frame's pelvis subtracted from both (root-relative), pa_mpjpe_mm after the
 * per-frame similarity alignment (metrics_pa_mpjpe_frame), accel_mm the mean
 * |a_real - a_rec| of the root-relative joints' second differences
 * x[t-1] - 2 x[t] + x[t+1] (mm per frame^2 at the data's 20 fps). */
typedef struct {
    double mpjpe_mm, fid;
    double mpjpe_rel_mm, pa_mpjpe_mm, accel_mm;
    int n;
    double seconds;
} eval_recon_result;
int eval_recon(eval_recon_result *res, const dataset *ds, const evaluator *ev, const mola_model *m, int N);

#endif
