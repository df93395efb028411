/* test_eval.c — the evaluation protocol (ref/eval/eval.c) on a tiny random
 * evaluator (vectors/ref/evaluator/evaluator.safetensors, made by
 * tools/make_evaluator_vectors.py: dim_pose 12, 40 frames, 8 tokens, words
 * w00..w29) and a small in-memory corpus of random clips.  Properties:
 * a perfect generator (the real windows) reproduces the real row; intervals
 * are 0 when every repetition gives the same figures and not otherwise;
 * batched features equal one-at-a-time features; bad inputs fail once. */
#include "testutil.h"

#include <string.h>

#include "eval/eval.h"
#include "text/text.h"
#include "io/util.h"

#define EVF "vectors/ref/evaluator/evaluator.safetensors"
#define NCLIP 70
#define CF 16 /* corpus features (>= the evaluator's 12) */

typedef struct {
    evaluator ev;
    dataset ds;
} fixture;

/* A corpus of n clips: random features, lengths from t_lo to t_hi, n_caps
 * captions of 3..6 words from the evaluator's vocabulary. */
static void make_ds(dataset *ds, int n, int t_lo, int t_hi, int n_caps, uint64_t seed)
{
    memset(ds, 0, sizeof *ds);
    mola_rng r;
    mola_rng_seed(&r, seed);
    ds->C = CF;
    ds->n_clips = n;
    ds->normalized = 1;
    snprintf(ds->root, sizeof ds->root, "(memory)");
    ds->mean = calloc(CF, sizeof(float));
    ds->std = malloc(CF * sizeof(float));
    for (int k = 0; k < CF; k++) ds->std[k] = 1.0f;
    ds->clips = calloc((size_t)n, sizeof *ds->clips);
    for (int i = 0; i < n; i++) {
        ds_clip *c = &ds->clips[i];
        c->T = t_lo + (int)metrics_rand_below(&r, (uint32_t)(t_hi - t_lo + 1));
        c->motion = malloc((size_t)c->T * CF * sizeof(float));
        for (int k = 0; k < c->T * CF; k++) c->motion[k] = (float)mola_randn_q16(&r) / 65536.0f;
        c->n_captions = n_caps;
        c->captions = calloc((size_t)n_caps, sizeof *c->captions);
        for (int j = 0; j < n_caps; j++) {
            /* tokens written directly (text_tokenize splits "w07" at the digits) */
            ds_caption *cp = &c->captions[j];
            char text[128] = "";
            int nw = 3 + (int)metrics_rand_below(&r, 4);
            cp->tokens = calloc(8, sizeof(text_token));
            cp->n_tokens = nw;
            for (int w = 0; w < nw; w++) {
                text_token *t = &cp->tokens[w];
                snprintf(t->word, sizeof t->word, "w%02u", (unsigned)metrics_rand_below(&r, 30));
                snprintf(t->tag, sizeof t->tag, "NOUN");
                t->pos = (int)metrics_rand_below(&r, POS_N_CLASSES);
                if (w) strcat(text, " ");
                strcat(text, t->word);
            }
            cp->text = strdup(text);
        }
    }
}

static void free_ds(dataset *ds)
{
    for (int i = 0; i < ds->n_clips; i++) {
        for (int j = 0; j < ds->clips[i].n_captions; j++) {
            free(ds->clips[i].captions[j].text);
            free(ds->clips[i].captions[j].tokens);
        }
        free(ds->clips[i].captions);
        free(ds->clips[i].motion);
    }
    free(ds->clips);
    free(ds->mean);
    free(ds->std);
}

static int setup(void **state)
{
    fixture *f = calloc(1, sizeof *f);
    if (evaluator_load(&f->ev, EVF)) {
        fprintf(stderr, "%s\n", mola_last_error());
        return -1;
    }
    make_ds(&f->ds, NCLIP, 8, 60, 3, 7);
    *state = f;
    return 0;
}

static int teardown(void **state)
{
    fixture *f = *state;
    evaluator_free(&f->ev);
    free_ds(&f->ds);
    free(f);
    return 0;
}

/* The generator returns the real windows: its R-Precision and MMDist are the
 * real row's, bit for bit; FID against the real features ~ 0; MModality of
 * 30 identical copies 0. */
static void test_perfect_generator(void **state)
{
    fixture *f = *state;
    eval_options o = { 3, 11, 4, 0, 0 };
    eval_result r;
    metrics_set g[3], re[3];
    if (eval_generation(&r, g, re, &f->ds, &f->ev, eval_real_generator, &f->ds, &o)) fail_msg("%s", mola_last_error());
    assert_int_equal(r.n_samples, NCLIP);
    assert_int_equal(r.n_used, 64);
    assert_int_equal(r.reps, 3);
    assert_int_equal(r.generated, 3 * (NCLIP + 4 * 30));
    for (int i = 0; i < 3; i++) {
        for (int k = 0; k < 3; k++) assert_true(g[i].r_precision[k] == re[i].r_precision[k]);
        assert_true(g[i].mm_dist == re[i].mm_dist);
        assert_true(fabs(g[i].fid) < 1e-6);
        assert_true(g[i].mmodality < 1e-5 * g[i].diversity); /* 30 copies: 0 up to GEMM row-position rounding */
        /* the real row's FID is against a second draw of windows: positive */
        assert_true(re[i].fid > 1e-4);
        assert_true(re[i].r_precision[0] <= re[i].r_precision[1] && re[i].r_precision[1] <= re[i].r_precision[2]);
    }
    /* the summary is the mean of the repetitions */
    double m = (g[0].mm_dist + g[1].mm_dist + g[2].mm_dist) / 3;
    assert_true(fabs(r.gen_mean.mm_dist - m) < 1e-12 * m);
    assert_true(isnan(r.real_mean.mmodality));
    /* different repetitions draw different captions/windows: intervals > 0 */
    assert_true(r.real_conf.mm_dist > 0 && r.gen_conf.diversity > 0);
}

/* One clip length of 4 frames (a single unit: no shorter coin, no start
 * choice), one caption per clip and exactly one batch of 32: every
 * repetition sees the same 32 pairs in another order, so R-Precision, MMDist
 * and FID are the same and their intervals are 0 (up to summation order). */
static void test_identical_reps(void **state)
{
    fixture *f = *state;
    dataset ds;
    make_ds(&ds, 32, 4, 4, 1, 3);
    eval_options o = { 5, 1, 0, 0, 0 };
    eval_result r;
    metrics_set g[5];
    if (eval_generation(&r, g, NULL, &ds, &f->ev, eval_real_generator, &ds, &o)) fail_msg("%s", mola_last_error());
    for (int k = 0; k < 3; k++) {
        assert_true(r.gen_conf.r_precision[k] == 0.0);
        assert_true(r.real_conf.r_precision[k] == 0.0);
    }
    assert_true(r.gen_conf.mm_dist < 1e-6 * r.gen_mean.mm_dist); /* batch order changes GEMM rounding only */
    assert_true(r.real_conf.fid < 1e-6); /* the two draws are the same windows: FID ~ 0 */
    assert_true(fabs(r.real_mean.fid) < 1e-6);
    assert_true(isnan(r.gen_mean.mmodality));
    free_ds(&ds);
}

/* Batched features (batches of 32, padding, length rounding) equal
 * features computed one motion at a time at the rounded length. */
static void test_features_batched(void **state)
{
    fixture *f = *state;
    const evaluator_config *c = &f->ev.cfg;
    const int N = 37, T = 50, D = c->coemb;
    float *mot = calloc((size_t)N * T * CF, sizeof(float)), *out = malloc((size_t)N * D * sizeof(float));
    float *one = malloc((size_t)D * sizeof(float)), *pad = calloc((size_t)c->max_motion_len * CF, sizeof(float));
    int lens[N];
    mola_rng r;
    mola_rng_seed(&r, 5);
    for (int i = 0; i < N * T * CF; i++) mot[i] = (float)mola_randn_q16(&r) / 65536.0f;
    for (int i = 0; i < N; i++) lens[i] = 4 + (int)metrics_rand_below(&r, T - 3);
    if (eval_motion_features(out, &f->ev, mot, lens, N, T, CF)) fail_msg("%s", mola_last_error());
    evaluator_motion_acts a;
    assert_int_equal(evaluator_motion_acts_init(&a, c, 1), 0);
    double worst = 0;
    for (int i = 0; i < N; i++) {
        int len = lens[i] < c->max_motion_len ? lens[i] : c->max_motion_len;
        len -= len % 4;
        memset(pad, 0, (size_t)c->max_motion_len * CF * sizeof(float));
        memcpy(pad, mot + (size_t)i * T * CF, (size_t)len * CF * sizeof(float));
        assert_int_equal(evaluator_motion_forward(&f->ev, &a, one, pad, &len, 1, c->max_motion_len, CF), 0);
        double e = tu_rel_err(out + (size_t)i * D, one, D);
        if (e > worst) worst = e;
    }
    assert_true(worst < 1e-5);
    evaluator_motion_acts_free(&a);
    free(mot);
    free(out);
    free(one);
    free(pad);
}

static void test_bad_inputs(void **state)
{
    fixture *f = *state;
    eval_result r;
    eval_options o = { 2, 0, 0, 20, 0 }; /* 20 samples < one batch */
    assert_int_equal(eval_generation(&r, NULL, NULL, &f->ds, &f->ev, eval_real_generator, &f->ds, &o), -1);
    assert_non_null(strstr(mola_last_error(), "need at least 32"));
    eval_options o2 = { 0, 0, 0, 0, 0 };
    assert_int_equal(eval_generation(&r, NULL, NULL, &f->ds, &f->ev, eval_real_generator, &f->ds, &o2), -1);
    assert_non_null(strstr(mola_last_error(), "--reps"));
    eval_options o3 = { 1, 0, NCLIP + 1, 0, 0 };
    assert_int_equal(eval_generation(&r, NULL, NULL, &f->ds, &f->ev, eval_real_generator, &f->ds, &o3), -1);
    assert_non_null(strstr(mola_last_error(), "--mm-texts"));
    /* a motion shorter than one unit */
    float mot[3 * CF] = { 0 }, out[4096];
    int len = 3;
    assert_int_equal(eval_motion_features(out, &f->ev, mot, &len, 1, 3, CF), -1);
    assert_non_null(strstr(mola_last_error(), "length 3"));
    /* too few features for the evaluator */
    int len8 = 8;
    float mot8[8 * 4] = { 0 };
    assert_int_equal(eval_motion_features(out, &f->ev, mot8, &len8, 1, 8, 4), -1);
    assert_non_null(strstr(mola_last_error(), "features"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_perfect_generator),
        cmocka_unit_test(test_identical_reps),
        cmocka_unit_test(test_features_batched),
        cmocka_unit_test(test_bad_inputs),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
