/* test_train_vae.c — stage-1 training (ref/train/train_vae.c) and the model
 * creation / writer (ref/train/model_init.c):
 *   - mola_model_init follows the torch default-init rules (bounds, SAN
 *     normalisation, zero layers) and mola_model_save writes a file that
 *     mola_model_load reads back bit for bit;
 *   - the bundled config's sizes (about 0.4 M VAE parameters, stage 1 + 2
 *     near 1 M);
 *   - a 200-iteration run of a tiny config on a small corpus lowers the
 *     reconstruction loss by at least half;
 *   - a run stopped at a checkpoint and resumed gives the same loss log, byte
 *     for byte, and the same model file as an uninterrupted run (OpenBLAS with
 *     2 threads, so run-to-run determinism is checked too).
 * The corpus is made here (random-walk motions in HumanML3D layout), so the
 * test needs neither Python nor `mola synth`.  `test_train_vae --make-corpus
 * DIR` writes the same corpus for tests/cli_train_vae.sh. */
#include "testutil.h"

#include <unistd.h>

#include "infer/model.h"
#include "train/model_init.h"
#include "train/train_common.h"
#include "train/train_vae.h"

#define NF 263

/* A corpus of n clips of smooth random walks (T in 64..199 frames). */
static int make_corpus(const char *dir, int n, uint64_t seed)
{
    char path[1024];
    if (mola_mkdir_p(dir)) return -1;
    snprintf(path, sizeof path, "%s/new_joint_vecs", dir);
    if (mola_mkdir_p(path)) return -1;
    mola_rng r;
    mola_rng_seed(&r, seed);
    double *sum = calloc(NF, sizeof(double)), *sq = calloc(NF, sizeof(double));
    long frames = 0;
    strbuf names = { 0 };
    for (int i = 0; i < n; i++) {
        int T = 64 + (int)(mola_rng_next(&r) % 136);
        float *x = malloc(sizeof(float) * T * NF);
        for (int f = 0; f < NF; f++) {
            double v = (double)mola_randn_q16(&r) / 65536.0, vel = 0;
            double scale = 0.05 + 0.02 * (f % 7);
            for (int t = 0; t < T; t++) {
                vel = 0.9 * vel + 0.1 * (double)mola_randn_q16(&r) / 65536.0;
                v += scale * vel;
                x[(size_t)t * NF + f] = (float)v;
                sum[f] += v;
                sq[f] += v * v;
            }
        }
        frames += T;
        snprintf(path, sizeof path, "%s/new_joint_vecs/rw%03d.npy", dir, i);
        int64_t shape[2] = { T, NF };
        int rc = npy_write_f32(path, x, 2, shape);
        free(x);
        if (rc) return -1;
        sb_printf(&names, "rw%03d\n", i);
    }
    float mean[NF], std[NF];
    for (int f = 0; f < NF; f++) {
        mean[f] = (float)(sum[f] / frames);
        double var = sq[f] / frames - (sum[f] / frames) * (sum[f] / frames);
        std[f] = (float)sqrt(var > 1e-8 ? var : 1e-8);
    }
    free(sum);
    free(sq);
    int64_t s1 = NF;
    snprintf(path, sizeof path, "%s/Mean.npy", dir);
    if (npy_write_f32(path, mean, 1, &s1)) return -1;
    snprintf(path, sizeof path, "%s/Std.npy", dir);
    if (npy_write_f32(path, std, 1, &s1)) return -1;
    snprintf(path, sizeof path, "%s/train.txt", dir);
    int rc = mola_write_file(path, names.buf, names.len);
    sb_free(&names);
    return rc;
}

static char tmpdir[256];

static int setup(void **state)
{
    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/mola_test_tvae.%d", (int)getpid());
    char corpus[512];
    snprintf(corpus, sizeof corpus, "%s/corpus", tmpdir);
    return make_corpus(corpus, 24, 11);
}

static int teardown(void **state)
{
    (void)state;
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

static void small_opts(tvae_options *o, const char *out, const char *log)
{
    static char corpus[512];
    tvae_defaults(o);
    if (train_read_config(&o->cfg, "models/configs/small.json")) fail_msg("%s", mola_last_error());
    snprintf(corpus, sizeof corpus, "%s/corpus", tmpdir);
    o->data_dir = corpus;
    o->out_path = out;
    o->log_path = log;
    o->batch = 8;
    o->iters = 200;
    o->lr = 1e-3;
    o->threads = 2;
    o->seed = 3;
}

/* ---- model init / save ---------------------------------------------------------- */

static void test_model_init_save(void **state)
{
    (void)state;
    mola_config c;
    if (train_read_config(&c, "models/configs/small.json")) fail_msg("%s", mola_last_error());
    mola_model m, m2, back;
    assert_int_equal(mola_model_init(&m, &c, MOLA_PART_VAE | MOLA_PART_DISC | MOLA_PART_DENOISER, 42), 0);
    assert_int_equal(mola_model_init(&m2, &c, MOLA_PART_VAE | MOLA_PART_DISC | MOLA_PART_DENOISER, 42), 0);
    int n = mola_arch_tensors(&c, m.parts, NULL, 0);
    mola_tensor_desc *d = calloc(n, sizeof *d);
    mola_arch_tensors(&c, m.parts, d, n);
    for (int i = 0; i < n; i++) {
        float *p = mola_model_tensor(&m, d[i].name), *q = mola_model_tensor(&m2, d[i].name);
        assert_non_null(p);
        size_t e = (size_t)d[i].shape[0] * (d[i].ndim > 1 ? d[i].shape[1] : 1) * (d[i].ndim > 2 ? d[i].shape[2] : 1);
        assert_memory_equal(p, q, e * sizeof(float)); /* deterministic for a seed */
        const char *nm = d[i].name;
        size_t len = strlen(nm);
        if (!strcmp(nm, "discriminator.last_layer.weight")) {
            for (int o = 0; o < d[i].shape[0]; o++) { /* unit norm per output channel */
                double ss = 0;
                for (int k = 0; k < d[i].shape[1] * d[i].shape[2]; k++) ss += (double)p[o * d[i].shape[1] * d[i].shape[2] + k] * p[o * d[i].shape[1] * d[i].shape[2] + k];
                assert_true(fabs(sqrt(ss) - 1) < 1e-5);
            }
        } else if (!strcmp(nm, "discriminator.last_layer.bias") || strstr(nm, "to_out.weight") ||
                   strstr(nm, "ff.ff.2.") || strstr(nm, "process_conv") || strstr(nm, "norm.beta")) {
            for (size_t k = 0; k < e; k++) assert_true(p[k] == 0.0f);
        } else if (strstr(nm, "norm.gamma")) {
            for (size_t k = 0; k < e; k++) assert_true(p[k] == 1.0f);
        } else if (len > 7 && !strcmp(nm + len - 7, ".weight") && d[i].ndim == 3 && !strstr(nm, "timestep")) {
            /* conv: U(-b, b), b = 1/sqrt(in*k); the draws reach near the bound */
            double b = 1.0 / sqrt((double)d[i].shape[1] * d[i].shape[2]), mx = 0;
            for (size_t k = 0; k < e; k++) {
                assert_true(fabs(p[k]) <= b * (1 + 1e-6));
                if (fabs(p[k]) > mx) mx = fabs(p[k]);
            }
            if (e > 200) assert_true(mx > 0.9 * b);
        }
    }
    /* save, load back: every tensor bit-exact, stats and config kept */
    for (int i = 0; i < c.n_feats; i++) {
        m.mean[i] = 0.01f * i;
        m.std[i] = 1.0f / (1 + i);
    }
    char path[600];
    snprintf(path, sizeof path, "%s/init.safetensors", tmpdir);
    const char *extra[] = { "training", "test" };
    assert_int_equal(mola_model_save(&m, path, 0, extra, 1), 0);
    if (mola_model_load(&back, path, MOLA_LOAD_DISC)) fail_msg("%s", mola_last_error());
    assert_int_equal(back.parts, m.parts);
    assert_memory_equal(&back.cfg, &c, sizeof c);
    assert_memory_equal(back.mean, m.mean, sizeof(float) * c.n_feats);
    assert_memory_equal(back.std, m.std, sizeof(float) * c.n_feats);
    for (int i = 0; i < n; i++) {
        size_t e = (size_t)d[i].shape[0] * (d[i].ndim > 1 ? d[i].shape[1] : 1) * (d[i].ndim > 2 ? d[i].shape[2] : 1);
        assert_memory_equal(mola_model_tensor(&back, d[i].name), mola_model_tensor(&m, d[i].name), e * 4);
    }
    /* a model loaded without its discriminator cannot be saved with it */
    mola_model nod;
    if (mola_model_load(&nod, path, 0)) fail_msg("%s", mola_last_error());
    assert_int_equal(mola_model_save(&nod, path, MOLA_PART_VAE | MOLA_PART_DISC, NULL, 0), -1);
    assert_non_null(strstr(mola_last_error(), "discriminator."));
    mola_model_free(&nod);
    free(d);
    mola_model_free(&m);
    mola_model_free(&m2);
    mola_model_free(&back);
}

static void test_bundled_size(void **state)
{
    (void)state;
    mola_config c;
    if (train_read_config(&c, "models/configs/bundled.json")) fail_msg("%s", mola_last_error());
    int64_t vae = mola_arch_param_count(&c, MOLA_PART_VAE), dit = mola_arch_param_count(&c, MOLA_PART_DENOISER);
    int64_t disc = mola_arch_param_count(&c, MOLA_PART_DISC);
    printf("# bundled: vae %lld, denoiser %lld (stage 1 + 2: %lld), discriminator %lld (training only)\n",
           (long long)vae, (long long)dit, (long long)(vae + dit), (long long)disc);
    assert_true(vae > 300000 && vae < 500000);
    assert_true(vae + dit < 1200000);
}

/* ---- training -------------------------------------------------------------------- */

static void test_200_iterations_halve_recon(void **state)
{
    (void)state;
    tvae_options o;
    char out[600], log[600];
    snprintf(out, sizeof out, "%s/a.safetensors", tmpdir);
    snprintf(log, sizeof log, "%s/a.tsv", tmpdir);
    small_opts(&o, out, log);
    tvae_result r;
    if (train_vae(&o, &r)) fail_msg("%s", mola_last_error());
    printf("# 200 iterations (small config, batch 8, lr 1e-3): recon %.4f -> %.4f (x %.3f), %.1f s\n", r.recon_first,
           r.recon_last, r.recon_last / r.recon_first, r.seconds);
    assert_int_equal(r.iters_done, 200);
    assert_true(r.recon_last <= 0.5 * r.recon_first);
    /* the output is a loadable model file with the discriminator and the data's statistics */
    mola_model m;
    if (mola_model_load(&m, out, MOLA_LOAD_DISC)) fail_msg("%s", mola_last_error());
    assert_int_equal(m.parts, MOLA_PART_VAE | MOLA_PART_DISC);
    assert_true(m.std[0] > 0 && m.std[0] != 1.0f);
    float motion[64 * 264], mu[8 * 16];
    memset(motion, 0, sizeof motion);
    assert_int_equal(mola_vae_encode(&m, mu, NULL, motion, 64), 0);
    mola_model_free(&m);
}

static int read_all(const char *path, uint8_t **buf, size_t *n) { return mola_read_file(path, 1 << 30, buf, n); }

static void test_resume_identical(void **state)
{
    (void)state;
    tvae_options o;
    char outa[600], loga[600], outb[600], logb[600];
    snprintf(outa, sizeof outa, "%s/ra.safetensors", tmpdir);
    snprintf(loga, sizeof loga, "%s/ra.tsv", tmpdir);
    snprintf(outb, sizeof outb, "%s/rb.safetensors", tmpdir);
    snprintf(logb, sizeof logb, "%s/rb.tsv", tmpdir);
    /* uninterrupted */
    small_opts(&o, outa, loga);
    o.iters = 40;
    o.checkpoint_every = 7;
    tvae_result r;
    if (train_vae(&o, &r)) fail_msg("%s", mola_last_error());
    /* stopped after 17 (a checkpoint written there), resumed, stopped at 30, resumed to the end */
    small_opts(&o, outb, logb);
    o.iters = 40;
    o.checkpoint_every = 7;
    o.stop_after = 17;
    if (train_vae(&o, &r)) fail_msg("%s", mola_last_error());
    assert_true(r.interrupted);
    assert_int_equal(access(outb, F_OK), -1); /* no model file before the end */
    o.resume = 1;
    o.stop_after = 30;
    if (train_vae(&o, &r)) fail_msg("%s", mola_last_error());
    assert_int_equal(r.first_iter, 17);
    o.stop_after = 0;
    if (train_vae(&o, &r)) fail_msg("%s", mola_last_error());
    assert_int_equal(r.first_iter, 30);
    assert_int_equal(r.iters_done, 10);
    uint8_t *a, *b;
    size_t na, nb;
    assert_int_equal(read_all(loga, &a, &na), 0);
    assert_int_equal(read_all(logb, &b, &nb), 0);
    assert_true(na > 100);
    assert_int_equal(na, nb);
    assert_memory_equal(a, b, na); /* the loss curve, byte for byte */
    free(a);
    free(b);
    assert_int_equal(read_all(outa, &a, &na), 0);
    assert_int_equal(read_all(outb, &b, &nb), 0);
    assert_int_equal(na, nb);
    assert_memory_equal(a, b, na); /* the trained model, byte for byte */
    free(a);
    free(b);
    /* resuming with other options is refused */
    o.batch = 4;
    assert_int_equal(train_vae(&o, &r), -1);
    assert_non_null(strstr(mola_last_error(), "other training options"));
}

static void test_bad_inputs(void **state)
{
    (void)state;
    tvae_options o;
    char out[600];
    snprintf(out, sizeof out, "%s/bad.safetensors", tmpdir);
    small_opts(&o, out, NULL);
    o.data_dir = "/nonexistent/corpus";
    assert_int_equal(train_vae(&o, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "/nonexistent/corpus"));
    small_opts(&o, out, NULL);
    o.window = 30; /* not a multiple of 4 */
    assert_int_equal(train_vae(&o, NULL), -1);
    small_opts(&o, out, NULL);
    o.resume = 1; /* no checkpoint */
    assert_int_equal(train_vae(&o, NULL), -1);
    assert_int_equal(access(out, F_OK), -1);
}

/* The first-iteration dump of the step check (tools/make_train_vectors.py --step
 * turns it into vectors/ref/train/step_ref.safetensors). */
static void step_opts(tvae_options *o, const char *corpus, const char *out, const char *dump)
{
    tvae_defaults(o);
    if (train_read_config(&o->cfg, "models/configs/small.json")) fail_msg("%s", mola_last_error());
    o->data_dir = corpus;
    o->out_path = out;
    o->dump_path = dump;
    o->batch = 3;
    o->window = 32;
    o->iters = 1;
    o->seed = 17;
    o->threads = 1;
    o->kl_w = 0.05;  /* weights large enough that every term shows in the gradients */
    o->gan_w = 0.3;
    o->vel_w = 0.5;
}

static int dump_step(const char *dir)
{
    char corpus[1024], out[1024], dump[1024];
    snprintf(corpus, sizeof corpus, "%s/corpus", dir);
    snprintf(out, sizeof out, "%s/step.safetensors", dir);
    snprintf(dump, sizeof dump, "%s/step_dump.safetensors", dir);
    if (make_corpus(corpus, 24, 11)) return 2;
    tvae_options o;
    step_opts(&o, corpus, out, dump);
    if (train_vae(&o, NULL)) {
        fprintf(stderr, "%s\n", mola_last_error());
        return 2;
    }
    return 0;
}

/* One full training step (both losses, every gradient) against torch autograd
 * on the same initial weights, batch and noise. */
static void test_step_vs_torch(void **state)
{
    (void)state;
    char corpus[600], out[600], dump[600];
    snprintf(corpus, sizeof corpus, "%s/corpus", tmpdir);
    snprintf(out, sizeof out, "%s/step.safetensors", tmpdir);
    snprintf(dump, sizeof dump, "%s/step_dump.safetensors", tmpdir);
    tvae_options o;
    step_opts(&o, corpus, out, dump);
    if (train_vae(&o, NULL)) fail_msg("%s", mola_last_error());
    safetensors c, t;
    if (st_open(&c, dump)) fail_msg("%s", mola_last_error());
    if (st_open(&t, "vectors/ref/train/step_ref.safetensors")) fail_msg("%s", mola_last_error());
    /* the same inputs (guards against a change of the data pipeline or the init) */
    const char *inputs[] = { "gt", "noise" };
    for (int k = 0; k < 2; k++) {
        const st_tensor *a = st_find(&c, inputs[k]), *b = st_find(&t, inputs[k]);
        assert_non_null(a);
        assert_non_null(b);
        assert_int_equal(a->nbytes, b->nbytes);
        assert_memory_equal(a->data, b->data, a->nbytes);
    }
    const st_tensor *lc = st_find(&c, "losses"), *lt = st_find(&t, "losses");
    assert_non_null(lc);
    assert_non_null(lt);
    float fl[8], tl[8];
    memcpy(fl, lc->data, sizeof fl);
    memcpy(tl, lt->data, sizeof tl);
    for (int k = 0; k < 8; k++) {
        printf("# step loss %d: C %.7g torch %.7g\n", k, fl[k], tl[k]);
        assert_true(fabs(fl[k] - tl[k]) <= 1e-5 * (1 + fabs(tl[k])));
    }
    double worst = 0;
    int ng = 0;
    for (int i = 0; i < c.n; i++) {
        const char *nm = c.tensors[i].name;
        if (strncmp(nm, "g.", 2) != 0) continue;
        const st_tensor *b = st_find(&t, nm);
        if (!b) fail_msg("step_ref has no %s", nm);
        assert_int_equal(b->nbytes, c.tensors[i].nbytes);
        size_t n = c.tensors[i].nbytes / 4;
        float *x = malloc(n * 4), *y = malloc(n * 4);
        memcpy(x, c.tensors[i].data, n * 4);
        memcpy(y, b->data, n * 4);
        double e = tu_rel_err(x, y, n);
        if (e > worst) worst = e;
        if (!(e <= 1e-4)) fail_msg("%s: relative error %.3g", nm, e);
        free(x);
        free(y);
        ng++;
    }
    printf("# full training step: %d gradients, worst relative error %.3g\n", ng, worst);
    assert_true(ng > 40);
    st_close(&c);
    st_close(&t);
}

int main(int argc, char **argv)
{
    if (argc == 3 && !strcmp(argv[1], "--make-corpus")) return make_corpus(argv[2], 24, 11) ? 2 : 0;
    if (argc == 3 && !strcmp(argv[1], "--dump-step")) return dump_step(argv[2]);
    mola_quiet = 1;
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_model_init_save),
        cmocka_unit_test(test_bundled_size),
        cmocka_unit_test(test_200_iterations_halve_recon),
        cmocka_unit_test(test_resume_identical),
        cmocka_unit_test(test_step_vs_torch),
        cmocka_unit_test(test_bad_inputs),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
