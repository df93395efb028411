/* test_train_match.c — ref/train/train_match.c: the InfoNCE loss and the backward
 * passes of the whole T2M-structured evaluator (movement conv, BiGRU motion
 * and text encoders, word vectors) against PyTorch autograd
 * (tools/make_gru_vectors.py, match.safetensors) to 1e-4 relative; finite
 * differences of the loss; a short training run on a small procedural
 * corpus lowers the loss; --resume equals an uninterrupted run; bad
 * options and checkpoints are refused. */
#include "testutil.h"

#include <unistd.h>

#include "data/synth.h"
#include "train/train_match.h"

#define MATCH "vectors/ref/gru/match.safetensors"

static float *get(const safetensors *st, const char *name, size_t n)
{
    const st_tensor *t = st_find(st, name);
    if (!t) fail_msg("%s: no tensor %s", st->path, name);
    if ((size_t)t->size != n) fail_msg("%s: %s has %lld values, expected %zu", st->path, name, (long long)t->size, n);
    float *p = malloc(n * sizeof(float));
    memcpy(p, t->data, n * sizeof(float));
    return p;
}

static void test_backward_vs_torch(void **state)
{
    (void)state;
    evaluator ev;
    if (evaluator_load(&ev, MATCH)) fail_msg("%s", mola_last_error());
    safetensors st;
    assert_int_equal(st_open(&st, MATCH), 0);
    const evaluator_config *c = &ev.cfg;
    enum { B = 4 };
    const int T = c->max_motion_len, L = c->max_tokens, Dm = c->dim_pose + 4, C = c->coemb;
    float *motion = get(&st, "input.motion", (size_t)B * T * Dm), *fl = get(&st, "input.motion_lens", B);
    float *wemb = get(&st, "input.word_emb", (size_t)B * L * c->word_dim);
    float *oh = get(&st, "input.pos_onehot", (size_t)B * L * c->pos_dim), *fc = get(&st, "input.cap_lens", B);
    float *fg = get(&st, "input.group", B), *ftau = get(&st, "input.tau", 1), *floss = get(&st, "loss", 1);
    float *tref = get(&st, "text_emb", B * C), *mref = get(&st, "motion_emb", B * C);
    int lens[B], cap[B], group[B];
    for (int b = 0; b < B; b++) {
        lens[b] = (int)fl[b];
        cap[b] = (int)fc[b];
        group[b] = (int)fg[b];
    }
    evaluator_motion_acts ma;
    evaluator_text_acts ta;
    assert_int_equal(evaluator_motion_acts_init(&ma, c, B), 0);
    assert_int_equal(evaluator_text_acts_init(&ta, c, B), 0);
    float tf[B * 8], mf[B * 8], dt[B * 8], dm[B * 8];
    assert_true(C <= 8);
    assert_int_equal(evaluator_text_forward(&ev, &ta, tf, wemb, oh, cap, B, L), 0);
    assert_int_equal(evaluator_motion_forward(&ev, &ma, mf, motion, lens, B, T, Dm), 0);
    assert_close(tf, tref, (size_t)B * C, 1e-5);
    assert_close(mf, mref, (size_t)B * C, 1e-5);
    double loss = tm_infonce(dt, dm, tf, mf, group, B, C, ftau[0]);
    if (!(fabs(loss - floss[0]) <= 1e-5 * fabs(floss[0]))) fail_msg("loss %.9g, torch %.9g", loss, floss[0]);
    float *grad = calloc(ev.n_params, sizeof(float)), *dword = calloc((size_t)B * L * c->word_dim, sizeof(float));
    evaluator_weights g;
    evaluator_weights_view(&g, c, grad);
    assert_int_equal(tm_text_backward(&ev, &ta, &g, dword, dt, oh, B, L), 0);
    assert_int_equal(tm_motion_backward(&ev, &ma, &g, dm, B), 0);
    double worst = 0;
    char nm[128];
    for (int i = 0; i < ev.n_tensors; i++) {
        const evaluator_tensor *e = &ev.tensors[i];
        snprintf(nm, sizeof nm, "grad.%s", e->name);
        float *ref = get(&st, nm, e->size);
        double err = tu_rel_err(grad + e->offset, ref, e->size);
        if (!(err <= 1e-4)) fail_msg("%s: relative error %.3g", nm, err);
        if (err > worst) worst = err;
        free(ref);
    }
    float *gwref = get(&st, "grad.word_emb", (size_t)B * L * c->word_dim);
    /* torch's gradient reaches the padded tokens too (zero there: they are never read) */
    double ew = tu_rel_err(dword, gwref, (size_t)B * L * c->word_dim);
    if (!(ew <= 1e-4)) fail_msg("grad.word_emb: relative error %.3g", ew);
    printf("# evaluator backward vs torch autograd (%d tensors): worst relative error %.3g; word_emb %.3g; loss %.3g\n",
           ev.n_tensors, worst, ew, fabs(loss - floss[0]) / fabs(floss[0]));
    free(gwref);
    free(grad);
    free(dword);
    free(motion);
    free(fl);
    free(wemb);
    free(oh);
    free(fc);
    free(fg);
    free(ftau);
    free(floss);
    free(tref);
    free(mref);
    evaluator_motion_acts_free(&ma);
    evaluator_text_acts_free(&ta);
    st_close(&st);
    evaluator_free(&ev);
}

/* the loss's own gradient by central differences in double */
static void test_infonce_fd(void **state)
{
    (void)state;
    enum { B = 5, D = 3 };
    float t[B * D], m[B * D], dt[B * D], dm[B * D], dt2[B * D], dm2[B * D];
    int group[B] = { 0, 1, 0, 3, 4 };
    for (int i = 0; i < B * D; i++) {
        t[i] = (float)sin(1.3 * i + 0.2);
        m[i] = (float)cos(0.7 * i - 0.4);
    }
    double l0 = tm_infonce(dt, dm, t, m, group, B, D, 0.5);
    assert_true(l0 > 0);
    double worst = 0;
    for (int i = 0; i < B * D; i++) {
        for (int which = 0; which < 2; which++) {
            float *p = which ? m : t, keep = p[i];
            const float h = 1e-3f;
            p[i] = keep + h;
            double lp = tm_infonce(dt2, dm2, t, m, group, B, D, 0.5);
            p[i] = keep - h;
            double lm = tm_infonce(dt2, dm2, t, m, group, B, D, 0.5);
            p[i] = keep;
            double fd = (lp - lm) / (2.0 * ((double)(keep + h) - (double)keep));
            double an = which ? dm[i] : dt[i];
            double e = fabs(fd - an) / (1e-3 + fabs(an));
            if (e > worst) worst = e;
        }
    }
    printf("# InfoNCE finite differences: worst relative error %.3g\n", worst);
    if (!(worst < 1e-3)) fail_msg("finite differences: %.3g", worst);
    /* masking: identical captions are not negatives; a batch of one group has loss 0 */
    int same[B] = { 0, 0, 0, 0, 0 };
    assert_true(fabs(tm_infonce(dt2, dm2, t, m, same, B, D, 0.5)) < 1e-12);
}

/* ---- training on a small procedural corpus --------------------------------- */

static char corpus[256];

static int setup(void **state)
{
    (void)state;
    snprintf(corpus, sizeof corpus, "/tmp/mola_test_match_%d", (int)getpid());
    mola_quiet = 1;
    if (synth_corpus(corpus, 80, 5, SYNTH_V1, 2, NULL)) {
        fprintf(stderr, "%s\n", mola_last_error());
        return -1;
    }
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s' '%s.ckpt-run'*", corpus, corpus);
    return system(cmd) == 0 ? 0 : -1;
}

static void tiny(tm_options *o, const char *out)
{
    tm_defaults(o);
    o->cfg.dim_pose = 0;
    o->cfg.movement_hidden = 12;
    o->cfg.movement_latent = 12;
    o->cfg.motion_hidden = 16;
    o->cfg.word_dim = 8;
    o->cfg.text_hidden = 16;
    o->cfg.coemb = 8;
    o->data_dir = corpus;
    o->out_path = out;
    o->stage = "evaluator";
    o->batch = 8;
    o->lr = 3e-3;
    o->warmup = 5;
    o->threads = 1;
    o->seed = 3;
}

static void test_training_lowers_loss(void **state)
{
    (void)state;
    char out[300];
    snprintf(out, sizeof out, "%s.ckpt-run1", corpus);
    tm_options o;
    tiny(&o, out);
    o.iters = 120;
    evaluator ev;
    tm_result r;
    if (train_match(&o, &ev, &r)) fail_msg("%s", mola_last_error());
    printf("# 120 iterations: loss %.4f -> %.4f (chance log 8 = %.4f)\n", r.loss_first, r.loss_last, log(8.0));
    assert_true(r.iters_done == 120);
    assert_true(r.loss_last < 0.75 * r.loss_first);
    assert_true(ev.vocab_words && ev.cfg.vocab > 3 && !strcmp(ev.vocab_words[0], "unk"));
    double top[3], mm;
    int n;
    assert_int_equal(tm_r_precision(&ev, corpus, "train", 1, top, &mm, &n), 0);
    assert_true(n == 64 && top[0] <= top[1] && top[1] <= top[2] && top[2] > 3.0 / 32);
    /* the file loads with the evaluator's loader and gives the same features */
    char ef[320];
    snprintf(ef, sizeof ef, "%s.ckpt-run1.eval", corpus);
    assert_int_equal(evaluator_save(&ev, ef), 0);
    evaluator e2;
    assert_int_equal(evaluator_load(&e2, ef), 0);
    assert_int_equal((int)e2.n_params, (int)ev.n_params);
    assert_memory_equal(e2.params, ev.params, ev.n_params * sizeof(float));
    assert_int_equal(evaluator_word_index(&e2, ev.vocab_words[5]), 5);
    evaluator_free(&e2);
    evaluator_free(&ev);
}

static void test_resume_equals_uninterrupted(void **state)
{
    (void)state;
    char a[300], b[300];
    snprintf(a, sizeof a, "%s.ckpt-run2", corpus);
    snprintf(b, sizeof b, "%s.ckpt-run3", corpus);
    tm_options o;
    evaluator e1, e2;
    tm_result r;
    tiny(&o, a);
    o.iters = 16;
    assert_int_equal(train_match(&o, &e1, &r), 0);
    tiny(&o, b);
    o.iters = 16;
    o.stop_after = 7;
    assert_int_equal(train_match(&o, &e2, &r), 0);
    assert_true(r.interrupted && r.iters_done == 7);
    evaluator_free(&e2);
    o.stop_after = 0;
    o.resume = 1;
    assert_int_equal(train_match(&o, &e2, &r), 0);
    assert_true(!r.interrupted && r.first_iter == 7 && r.iters_done == 9);
    assert_memory_equal(e1.params, e2.params, e1.n_params * sizeof(float));
    evaluator_free(&e2);
    /* other options: refused */
    o.lr *= 2;
    mola_clear_error();
    assert_int_equal(train_match(&o, &e2, &r), -1);
    assert_non_null(strstr(mola_last_error(), "other training options"));
    /* another stage's checkpoint: refused */
    tiny(&o, b);
    o.stage = "text";
    o.resume = 1;
    o.iters = 16;
    mola_clear_error();
    assert_int_equal(train_match(&o, &e2, &r), -1);
    assert_non_null(strstr(mola_last_error(), "not a train-text checkpoint"));
    /* a missing checkpoint */
    char c[300];
    snprintf(c, sizeof c, "%s.ckpt-run-none", corpus);
    tiny(&o, c);
    o.resume = 1;
    o.iters = 4;
    assert_int_equal(train_match(&o, &e2, &r), -1);
    evaluator_free(&e1);
}

static void test_bad_options(void **state)
{
    (void)state;
    tm_options o;
    evaluator ev;
    tiny(&o, "/tmp/unused");
    o.batch = 1;
    assert_int_equal(train_match(&o, &ev, NULL), -1);
    tiny(&o, "/tmp/unused");
    o.tau = 0;
    assert_int_equal(train_match(&o, &ev, NULL), -1);
    tiny(&o, "/tmp/unused");
    o.data_dir = "/nonexistent/corpus";
    assert_int_equal(train_match(&o, &ev, NULL), -1);
    tiny(&o, "/tmp/unused");
    o.cfg.dim_pose = 300; /* wider than the corpus */
    mola_clear_error();
    assert_int_equal(train_match(&o, &ev, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "features"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_backward_vs_torch),
        cmocka_unit_test(test_infonce_fd),
        cmocka_unit_test(test_training_lowers_loss),
        cmocka_unit_test(test_resume_equals_uninterrupted),
        cmocka_unit_test(test_bad_options),
    };
    return cmocka_run_group_tests_name("train_match", tests, setup, teardown);
}
