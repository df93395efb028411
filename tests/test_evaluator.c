/* test_evaluator.c — ref/text/evaluator.c against a small random evaluator run in
 * PyTorch (tools/make_evaluator_vectors.py, converted by
 * tools/convert_evaluator.py): outputs to 1e-4, plus invariances (batching,
 * padding, ignored frames/tokens), a save/load round trip and broken files. */
#include "testutil.h"

#include <unistd.h>

#include "text/evaluator.h"

#define DIR "vectors/ref/evaluator/"
#define MODEL DIR "evaluator.safetensors"

static evaluator ev;

static int setup(void **state)
{
    (void)state;
    if (evaluator_load(&ev, MODEL) != 0) {
        fprintf(stderr, "%s\n", mola_last_error());
        return -1;
    }
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    evaluator_free(&ev);
    return 0;
}

static void *load_any(const char *name, npy_dtype dt, tensor *t)
{
    char path[256];
    snprintf(path, sizeof path, DIR "%s", name);
    if (npy_read(path, t) != 0) fail_msg("%s", mola_last_error());
    if (t->dtype != dt) fail_msg("%s: unexpected dtype", path);
    return t->data;
}

static void test_config_from_file(void **state)
{
    (void)state;
    tensor t;
    const int64_t *c = load_any("config.npy", NPY_I64, &t);
    const evaluator_config *g = &ev.cfg;
    int got[11] = { g->dim_pose, g->movement_hidden, g->movement_latent, g->motion_hidden, g->word_dim, g->pos_dim,
                    g->text_hidden, g->coemb,    g->max_motion_len,  g->max_tokens,    g->vocab };
    for (int i = 0; i < 11; i++) assert_int_equal(got[i], (int)c[i]);
    assert_int_equal(g->unit_length, 4);
    tensor_free(&t);
    /* every tensor of the file was consumed: the table has the file's count */
    safetensors st;
    assert_int_equal(st_open(&st, MODEL), 0);
    assert_int_equal(st.n, ev.n_tensors);
    st_close(&st);
}

static void test_param_count(void **state)
{
    (void)state;
    tensor t;
    const int64_t *want = load_any("param_count.npy", NPY_I64, &t);
    evaluator_config c;
    evaluator_config_official(&c, 0);
    assert_null(evaluator_config_check(&c));
    assert_true(evaluator_param_count(&c) == want[0]); /* 21.7 M */
    print_message("official HumanML3D evaluator: %lld parameters\n", (long long)want[0]);
    evaluator_config_official(&c, 1);
    assert_true(evaluator_param_count(&c) == want[1]);
    tensor_free(&t);
}

static void test_motion_forward(void **state)
{
    (void)state;
    tensor tm, tl, tmov, temb;
    const float *motion = load_any("motion.npy", NPY_F32, &tm); // (B, T, Dm)
    const int *lens = load_any("motion_lens.npy", NPY_I32, &tl);
    const float *want_mov = load_any("movement.npy", NPY_F32, &tmov); // (B, T/4, L)
    const float *want = load_any("motion_emb.npy", NPY_F32, &temb);   // (B, C)
    int B = (int)tm.shape[0], T = (int)tm.shape[1], Dm = (int)tm.shape[2], C = ev.cfg.coemb;
    evaluator_motion_acts a;
    assert_int_equal(evaluator_motion_acts_init(&a, &ev.cfg, B), 0);
    float *out = malloc((size_t)B * C * sizeof(float));
    assert_int_equal(evaluator_motion_forward(&ev, &a, out, motion, lens, B, T, Dm), 0);
    double e_mov = tu_rel_err(a.movement, want_mov, tmov.size);
    double e = tu_rel_err(out, want, temb.size);
    print_message("movement encoder rel err %.3g, motion encoder rel err %.3g\n", e_mov, e);
    assert_true(e_mov < 1e-4);
    assert_true(e < 1e-4);
    /* per-row check too: the full-batch scale must not hide a bad row */
    for (int b = 0; b < B; b++) assert_close(out + b * C, want + b * C, C, 1e-4);
    free(out);
    evaluator_motion_acts_free(&a);
    tensor_free(&tm);
    tensor_free(&tl);
    tensor_free(&tmov);
    tensor_free(&temb);
}

/* One at a time = in a batch; a shorter T = zero padding; frames after the
 * length and channels after dim_pose are never read. */
static void test_motion_invariances(void **state)
{
    (void)state;
    tensor tm, tl;
    const float *motion = load_any("motion.npy", NPY_F32, &tm);
    const int *lens = load_any("motion_lens.npy", NPY_I32, &tl);
    int B = (int)tm.shape[0], T = (int)tm.shape[1], Dm = (int)tm.shape[2], C = ev.cfg.coemb;
    evaluator_motion_acts a;
    assert_int_equal(evaluator_motion_acts_init(&a, &ev.cfg, B), 0);
    float *all = malloc((size_t)B * C * sizeof(float)), one[64];
    assert_true(C <= 64);
    assert_int_equal(evaluator_motion_forward(&ev, &a, all, motion, lens, B, T, Dm), 0);
    for (int b = 0; b < B; b++) {
        assert_int_equal(evaluator_motion_forward(&ev, &a, one, motion + (size_t)b * T * Dm, &lens[b], 1, T, Dm), 0);
        assert_close(one, all + b * C, C, 1e-5);
        /* only the first lens[b] frames, as a (lens[b], Dm) array */
        assert_int_equal(evaluator_motion_forward(&ev, &a, one, motion + (size_t)b * T * Dm, &lens[b], 1, lens[b], Dm),
                         0);
        assert_close(one, all + b * C, C, 1e-5);
    }
    /* scribble over ignored values */
    float *m2 = malloc((size_t)tm.size * sizeof(float));
    memcpy(m2, motion, (size_t)tm.size * sizeof(float));
    for (int b = 0; b < B; b++)
        for (int t = 0; t < T; t++)
            for (int ch = 0; ch < Dm; ch++)
                if (t >= lens[b] || ch >= ev.cfg.dim_pose) m2[((size_t)b * T + t) * Dm + ch] = 1e3f;
    float *all2 = malloc((size_t)B * C * sizeof(float));
    assert_int_equal(evaluator_motion_forward(&ev, &a, all2, m2, lens, B, T, Dm), 0);
    assert_close(all2, all, (size_t)B * C, 1e-6);
    /* ...but a used value matters */
    m2[3] += 1.0f;
    assert_int_equal(evaluator_motion_forward(&ev, &a, all2, m2, lens, B, T, Dm), 0);
    assert_true(tu_rel_err(all2, all, C) > 1e-4);
    free(m2);
    free(all2);
    free(all);
    evaluator_motion_acts_free(&a);
    tensor_free(&tm);
    tensor_free(&tl);
}

static void test_text_forward(void **state)
{
    (void)state;
    tensor tw, tp, tc, twe, tpo, te;
    const int *ids = load_any("word_ids.npy", NPY_I32, &tw);         // (B, L)
    const int *pos = load_any("pos_ids.npy", NPY_I32, &tp);          // (B, L)
    const int *cap = load_any("cap_lens.npy", NPY_I32, &tc);         // (B)
    const float *wemb = load_any("word_emb.npy", NPY_F32, &twe);     // (B, L, W)
    const float *onehot = load_any("pos_onehot.npy", NPY_F32, &tpo); // (B, L, 15)
    const float *want = load_any("text_emb.npy", NPY_F32, &te);      // (B, C)
    int B = (int)tw.shape[0], L = (int)tw.shape[1], C = ev.cfg.coemb, W = ev.cfg.word_dim;
    evaluator_text_acts a;
    assert_int_equal(evaluator_text_acts_init(&a, &ev.cfg, B), 0);
    float *out = malloc((size_t)B * C * sizeof(float)), *out2 = malloc((size_t)B * C * sizeof(float));
    assert_int_equal(evaluator_text_forward(&ev, &a, out, wemb, onehot, cap, B, L), 0);
    double e = tu_rel_err(out, want, te.size);
    print_message("text encoder rel err %.3g\n", e);
    assert_true(e < 1e-4);
    for (int b = 0; b < B; b++) assert_close(out + b * C, want + b * C, C, 1e-4);
    /* through the file's word-vector table */
    assert_int_equal(evaluator_text_forward_ids(&ev, &a, out2, ids, pos, cap, B, L), 0);
    assert_close(out2, out, (size_t)B * C, 1e-6);
    /* tokens after cap_len are ignored */
    float *w2 = malloc((size_t)twe.size * sizeof(float));
    memcpy(w2, wemb, (size_t)twe.size * sizeof(float));
    for (int b = 0; b < B; b++)
        for (int t = cap[b]; t < L; t++)
            for (int k = 0; k < W; k++) w2[((size_t)b * L + t) * W + k] = -50.0f;
    assert_int_equal(evaluator_text_forward(&ev, &a, out2, w2, onehot, cap, B, L), 0);
    assert_close(out2, out, (size_t)B * C, 1e-6);
    free(w2);
    /* vocabulary */
    assert_int_equal(evaluator_word_index(&ev, "w07"), 7);
    assert_int_equal(evaluator_word_index(&ev, "w29"), 29);
    assert_int_equal(evaluator_word_index(&ev, "nope"), -1);
    free(out);
    free(out2);
    evaluator_text_acts_free(&a);
    tensor_free(&tw);
    tensor_free(&tp);
    tensor_free(&tc);
    tensor_free(&twe);
    tensor_free(&tpo);
    tensor_free(&te);
}

static void test_forward_errors(void **state)
{
    (void)state;
    evaluator_motion_acts ma;
    evaluator_text_acts ta;
    assert_int_equal(evaluator_motion_acts_init(&ma, &ev.cfg, 2), 0);
    assert_int_equal(evaluator_text_acts_init(&ta, &ev.cfg, 2), 0);
    int Dm = ev.cfg.dim_pose, T = ev.cfg.max_motion_len;
    float *m = calloc((size_t)2 * (T + 4) * (Dm + 1), sizeof(float)), out[2 * 64];
    int lens[2] = { 8, 3 };
    assert_int_equal(evaluator_motion_forward(&ev, &ma, out, m, lens, 2, T, Dm), -1); /* length 3 < 4 */
    assert_non_null(strstr(mola_last_error(), "length 3"));
    lens[1] = 8;
    assert_int_equal(evaluator_motion_forward(&ev, &ma, out, m, lens, 3, T, Dm), -1);     /* batch > capacity */
    assert_int_equal(evaluator_motion_forward(&ev, &ma, out, m, lens, 2, T + 4, Dm), -1); /* too long */
    assert_int_equal(evaluator_motion_forward(&ev, &ma, out, m, lens, 2, T, Dm - 1), -1); /* too few features */
    assert_int_equal(evaluator_motion_forward(&ev, &ma, out, m, lens, 2, T, Dm), 0);
    int ids[2 * 8] = { 0 }, pos[2 * 8] = { 0 }, cap[2] = { 3, 0 };
    assert_int_equal(evaluator_text_forward_ids(&ev, &ta, out, ids, pos, cap, 2, 8), -1); /* empty text */
    cap[1] = 2;
    ids[1] = ev.cfg.vocab;
    assert_int_equal(evaluator_text_forward_ids(&ev, &ta, out, ids, pos, cap, 2, 8), -1);
    assert_non_null(strstr(mola_last_error(), "out of range"));
    ids[1] = 0;
    pos[8] = ev.cfg.pos_dim;
    assert_int_equal(evaluator_text_forward_ids(&ev, &ta, out, ids, pos, cap, 2, 8), -1);
    pos[8] = 0;
    assert_int_equal(evaluator_text_forward_ids(&ev, &ta, out, ids, pos, cap, 2, 8), 0);
    assert_int_equal(evaluator_text_forward_ids(&ev, &ta, out, ids, pos, cap, 2, ev.cfg.max_tokens + 1), -1);
    free(m);
    evaluator_motion_acts_free(&ma);
    evaluator_text_acts_free(&ta);
}

static void tmp_path(char *out, size_t n, const char *what)
{
    snprintf(out, n, "/tmp/mola_test_evaluator_%d_%s.safetensors", (int)getpid(), what);
}

static void test_save_load(void **state)
{
    (void)state;
    char path[256];
    tmp_path(path, sizeof path, "rt");
    assert_int_equal(evaluator_save(&ev, path), 0);
    evaluator e2;
    assert_int_equal(evaluator_load(&e2, path), 0);
    unlink(path);
    assert_memory_equal(&e2.cfg, &ev.cfg, sizeof ev.cfg);
    assert_true(e2.n_params == ev.n_params);
    assert_memory_equal(e2.params, ev.params, ev.n_params * sizeof(float));
    assert_int_equal(evaluator_word_index(&e2, "w13"), 13);
    evaluator_free(&e2);
}

/* Files missing a tensor, with a wrong shape, or with a vocab that does not
 * fit, are refused with a message naming the problem. */
static void write_variant(const char *path, const char *skip, const char *reshape, const char *vocab)
{
    st_writer *w = st_writer_new();
    assert_non_null(w);
    for (int i = 0; i < ev.n_tensors; i++) {
        const evaluator_tensor *e = &ev.tensors[i];
        if (skip && !strcmp(e->name, skip)) continue;
        int64_t shape[3] = { e->shape[0], e->shape[1], e->shape[2] };
        int ndim = e->ndim;
        if (reshape && !strcmp(e->name, reshape)) { /* same bytes, transposed shape */
            int64_t t = shape[0];
            shape[0] = shape[1];
            shape[1] = t;
        }
        assert_int_equal(st_writer_add(w, e->name, NPY_F32, ndim, shape, ev.params + e->offset), 0);
    }
    if (vocab) assert_int_equal(st_writer_meta(w, "vocab", vocab), 0);
    assert_int_equal(st_writer_save(w, path), 0);
    st_writer_free(w);
}

static void test_bad_files(void **state)
{
    (void)state;
    char path[256];
    evaluator e2;
    tmp_path(path, sizeof path, "bad");
    struct {
        const char *skip, *reshape, *vocab, *msg;
    } cases[] = {
        { "motion_encoder.gru.weight_hh_l0_reverse", NULL, NULL, "missing tensor motion_encoder.gru.weight_hh_l0_reverse" },
        { "text_encoder.hidden", NULL, NULL, "missing tensor text_encoder.hidden" },
        { "movement_encoder.main.0.weight", NULL, NULL, "missing tensor movement_encoder.main.0.weight" },
        { NULL, "text_encoder.gru.weight_ih_l0", NULL, "text_encoder.gru.weight_ih_l0 has shape" },
        { NULL, "motion_encoder.output_net.0.weight", NULL, "motion_encoder.output_net.0.weight has shape" },
        { NULL, NULL, "a\nb", "vocab has 2 words" },
        { "word_vectors", NULL, "a\nb", "vocab without a word_vectors" },
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        write_variant(path, cases[i].skip, cases[i].reshape, cases[i].vocab);
        mola_clear_error();
        assert_int_equal(evaluator_load(&e2, path), -1);
        if (!strstr(mola_last_error(), cases[i].msg)) fail_msg("case %zu: '%s'", i, mola_last_error());
    }
    unlink(path);
    assert_int_equal(evaluator_load(&e2, "vectors/ref/evaluator/no-such-file.safetensors"), -1);
    assert_int_equal(evaluator_load(&e2, DIR "config.npy"), -1); /* not a safetensors file */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_config_from_file), cmocka_unit_test(test_param_count),
        cmocka_unit_test(test_motion_forward),   cmocka_unit_test(test_motion_invariances),
        cmocka_unit_test(test_text_forward),     cmocka_unit_test(test_forward_errors),
        cmocka_unit_test(test_save_load),        cmocka_unit_test(test_bad_files),
    };
    return cmocka_run_group_tests_name("evaluator", tests, setup, teardown);
}
