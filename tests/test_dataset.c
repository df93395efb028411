/* test_dataset.c — the HumanML3D / KIT-ML folder reader (ref/data/dataset.c) on
 * tiny folders written under a temporary directory: good clips, crops,
 * untagged captions, and every kind of broken file, which must be counted
 * and skipped (or give a clear error), never crash. */
#define _XOPEN_SOURCE 700
#include <ftw.h>
#include <unistd.h>

#include "testutil.h"
#include "data/dataset.h"
#include "infer/motion.h"

static char root[256];

static int rm_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    return remove(path);
}

static void rm_tree(const char *path) { nftw(path, rm_entry, 16, FTW_DEPTH | FTW_PHYS); }

static void put_file(const char *rel, const char *text)
{
    char path[512];
    snprintf(path, sizeof path, "%s/%s", root, rel);
    if (mola_write_file(path, text, strlen(text))) fail_msg("%s", mola_last_error());
}

/* A motion whose value encodes (clip, frame, channel) so crops can be checked. */
static float motion_value(int clip, int t, int c) { return (float)(clip * 1000 + t) + 0.001f * (float)c; }

static void put_motion(const char *name, int clip, int T, int C)
{
    char path[512];
    snprintf(path, sizeof path, "%s/new_joint_vecs/%s.npy", root, name);
    float *m = malloc(sizeof(float) * (size_t)T * C);
    for (int t = 0; t < T; t++)
        for (int c = 0; c < C; c++) m[(size_t)t * C + c] = motion_value(clip, t, c);
    int64_t shape[2] = {T, C};
    if (npy_write_f32(path, m, 2, shape)) fail_msg("%s", mola_last_error());
    free(m);
}

static void put_stats(int C, float std0)
{
    float mean[263], std[263];
    for (int i = 0; i < C; i++) mean[i] = 0.5f * (float)i, std[i] = 2.0f;
    std[0] = std0;
    char path[512];
    int64_t shape[1] = {C};
    snprintf(path, sizeof path, "%s/Mean.npy", root);
    if (npy_write_f32(path, mean, 1, shape)) fail_msg("%s", mola_last_error());
    snprintf(path, sizeof path, "%s/Std.npy", root);
    if (npy_write_f32(path, std, 1, shape)) fail_msg("%s", mola_last_error());
}

static int setup(void **state)
{
    snprintf(root, sizeof root, "/tmp/mola_ds_XXXXXX");
    if (!mkdtemp(root)) return -1;
    char d[512];
    snprintf(d, sizeof d, "%s/new_joint_vecs", root);
    mola_mkdir_p(d);
    snprintf(d, sizeof d, "%s/texts", root);
    mola_mkdir_p(d);
    put_stats(263, 0.5f);
    /* good clips */
    put_motion("000001", 1, 60, 263);
    put_file("texts/000001.txt", "a person walks forward.#a/DET person/NOUN walk/VERB forward/ADV#0.0#0.0\n"
                                 "someone walks ahead#someone/PRON walk/VERB ahead/ADV#0.0#0.0\n");
    put_motion("000002", 2, 45, 263);
    put_file("texts/000002.txt", "The man jumps twice!##0.0#0.0\n"); /* no tags: tokenized here */
    /* length filters */
    put_motion("short", 3, 30, 263);
    put_file("texts/short.txt", "a/DET#a/DET#0.0#0.0\n");
    put_motion("long", 4, 210, 263);
    put_file("texts/long.txt", "x#x/NOUN#0.0#0.0\n");
    /* wrong width, corrupt, NaN, missing motion, missing text */
    put_motion("wide", 5, 60, 262);
    put_file("texts/wide.txt", "x#x/NOUN#0.0#0.0\n");
    put_file("new_joint_vecs/corrupt.npy", "\x93NUMPY garbage");
    put_file("texts/corrupt.txt", "x#x/NOUN#0.0#0.0\n");
    {
        char path[512];
        snprintf(path, sizeof path, "%s/new_joint_vecs/nan.npy", root);
        float m[50 * 263] = {0};
        m[777] = NAN;
        int64_t shape[2] = {50, 263};
        npy_write_f32(path, m, 2, shape);
        put_file("texts/nan.txt", "x#x/NOUN#0.0#0.0\n");
    }
    put_file("texts/nomotion.txt", "x#x/NOUN#0.0#0.0\n");
    put_motion("notext", 6, 60, 263);
    /* bad caption lines around one good one */
    put_motion("badlines", 7, 50, 263);
    put_file("texts/badlines.txt", "a line without any hash\n"
                                   "two#fields\n"
                                   "bad seconds#a/DET#zero#0.0\n"
                                   "\n"
                                   "bad token#a/DET man#0.0#0.0\n"
                                   "good one#a/DET man/NOUN turn/VERB left/ADV#0.0#nan\n");
    /* only crops: [0.5 s, 3.0 s) -> frames 10..60, and one too short crop */
    put_motion("crops", 8, 80, 263);
    put_file("texts/crops.txt", "a man waves#a/DET man/NOUN wave/VERB#0.5#3.0\n"
                                "tiny#tiny/ADJ#0.0#1.0\n"
                                "past the end#a/DET#5.0#9.0\n");
    /* a clip whose every caption line is broken */
    put_motion("nocaption", 9, 60, 263);
    put_file("texts/nocaption.txt", "no hash here\n");
    put_file("train.txt", "000001\n000002\nshort\nlong\nwide\ncorrupt\nnan\nnomotion\nnotext\n"
                          "badlines\ncrops\nnocaption\n../etc/passwd\n\n");
    put_file("empty.txt", "\n  \n");
    put_file("val.txt", "short\nwide\n");
    return 0;
}

static int teardown(void **state)
{
    rm_tree(root);
    return 0;
}

static const ds_clip *find_clip(const dataset *ds, const char *name)
{
    for (int i = 0; i < ds->n_clips; i++)
        if (!strcmp(ds->clips[i].name, name)) return &ds->clips[i];
    return NULL;
}

static void loads_and_counts(void **state)
{
    dataset ds;
    ds_options o = {.root = root, .split = "train", .normalize = 1, .quiet = 1};
    assert_int_equal(ds_load(&ds, &o), 0);
    ds_print_summary(&ds, stdout, "train");
    assert_int_equal(ds.kind, DS_T2M);
    assert_int_equal(ds.C, 263);
    assert_int_equal(ds.n_names, 13);
    assert_int_equal(ds.n_clips, 4); /* 000001, 000002, badlines, crops@0 */
    assert_int_equal(ds.skipped[DS_SKIP_SHORT], 1);
    assert_int_equal(ds.skipped[DS_SKIP_LONG], 1);
    assert_int_equal(ds.skipped[DS_SKIP_WIDTH], 1);
    assert_int_equal(ds.skipped[DS_SKIP_BAD_MOTION], 2); /* corrupt, NaN */
    assert_int_equal(ds.skipped[DS_SKIP_NO_MOTION], 1);
    assert_int_equal(ds.skipped[DS_SKIP_NO_TEXT], 1);
    assert_int_equal(ds.skipped[DS_SKIP_BAD_LINE], 5); /* 4 in badlines, 1 in nocaption */
    assert_int_equal(ds.skipped[DS_SKIP_CROP], 2);
    assert_int_equal(ds.skipped[DS_SKIP_NO_CAPTION], 1);
    assert_int_equal(ds.skipped[DS_SKIP_BAD_NAME], 1);
    assert_int_equal(ds.n_frames, 60 + 45 + 50 + 50);

    /* normalisation: (x - mean) / std with std[0:4], std[259:263] divided by 5 */
    const ds_clip *c = find_clip(&ds, "000001");
    assert_non_null(c);
    assert_int_equal(c->T, 60);
    assert_int_equal(c->n_captions, 2);
    assert_float_equal(ds.std[0], 0.1f, 1e-7);
    assert_float_equal(ds.std[3], 0.4f, 1e-7);
    assert_float_equal(ds.std[4], 2.0f, 0);
    assert_float_equal(ds.std[258], 2.0f, 0);
    assert_float_equal(ds.std[259], 0.4f, 1e-7);
    assert_float_equal(ds.raw_std[0], 0.5f, 0);
    for (int t = 0; t < 60; t += 7)
        for (int k = 0; k < 263; k += 13) {
            float x = motion_value(1, t, k);
            assert_float_equal(c->motion[t * 263 + k], (x - ds.mean[k]) / ds.std[k], 1e-3);
        }
    assert_string_equal(c->captions[0].text, "a person walks forward.");
    assert_int_equal(c->captions[0].n_tokens, 4);
    assert_int_equal(c->captions[0].tokens[2].pos, POS_ACT_VIP);
    /* untagged caption: tokenized with the lexicon */
    c = find_clip(&ds, "000002");
    assert_non_null(c);
    assert_int_equal(c->captions[0].n_tokens, 4);
    assert_string_equal(c->captions[0].tokens[2].word, "jump");
    assert_string_equal(c->captions[0].tokens[2].tag, "VERB");
    /* the surviving line of badlines; end "nan" reads as 0 */
    c = find_clip(&ds, "badlines");
    assert_non_null(c);
    assert_int_equal(c->n_captions, 1);
    assert_string_equal(c->captions[0].text, "good one");
    /* crop: frames [10, 60) of clip 8 */
    c = find_clip(&ds, "crops@0");
    assert_non_null(c);
    assert_int_equal(c->T, 50);
    float x = motion_value(8, 10, 5);
    assert_float_equal(c->motion[5], (x - ds.mean[5]) / ds.std[5], 1e-3);
    x = motion_value(8, 59, 100);
    assert_float_equal(c->motion[49 * 263 + 100], (x - ds.mean[100]) / ds.std[100], 1e-3);
    assert_float_equal(c->captions[0].start, 0.5f, 0);
    ds_free(&ds);

    /* not normalised, at most 2 names */
    ds_options o2 = {.root = root, .split = "train", .normalize = 0, .quiet = 1, .max_clips = 2};
    assert_int_equal(ds_load(&ds, &o2), 0);
    assert_int_equal(ds.n_clips, 2);
    assert_float_equal(ds.clips[0].motion[3 * 263 + 7], motion_value(1, 3, 7), 0);
    ds_free(&ds);
}

static void whole_split_errors(void **state)
{
    dataset ds;
    ds_options o = {.root = root, .split = "empty", .quiet = 1};
    assert_int_equal(ds_load(&ds, &o), -1);
    assert_non_null(strstr(mola_last_error(), "empty split"));
    o.split = "val"; /* only broken clips */
    assert_int_equal(ds_load(&ds, &o), -1);
    assert_non_null(strstr(mola_last_error(), "no usable clip"));
    assert_non_null(strstr(mola_last_error(), "too short"));
    o.split = "missing";
    assert_int_equal(ds_load(&ds, &o), -1);
    assert_non_null(strstr(mola_last_error(), "missing.txt"));
    /* KIT requested on a 263-wide Mean.npy */
    o.split = "train";
    o.kind = DS_KIT;
    assert_int_equal(ds_load(&ds, &o), -1);
    assert_non_null(strstr(mola_last_error(), "Mean.npy"));
    /* a zero std */
    put_stats(263, 0.0f);
    o.kind = DS_AUTO;
    assert_int_equal(ds_load(&ds, &o), -1);
    assert_non_null(strstr(mola_last_error(), "std[0]"));
    /* Mean.npy of an unknown width */
    put_stats(100, 1.0f);
    assert_int_equal(ds_load(&ds, &o), -1);
    assert_non_null(strstr(mola_last_error(), "263"));
    put_stats(263, 0.5f);
    assert_int_equal(ds_load(&ds, &o), 0);
    ds_free(&ds);
}

static void caption_lines(void **state)
{
    ds_caption c;
    assert_int_equal(ds_parse_caption(&c, "a man walks.#a/DET man/NOUN walk/VERB#1.5#4.0\r\n", "t"), 0);
    assert_string_equal(c.text, "a man walks.");
    assert_int_equal(c.n_tokens, 3);
    assert_float_equal(c.start, 1.5f, 0);
    assert_float_equal(c.end, 4.0f, 0);
    ds_caption_free(&c);
    /* extra fields are ignored as split('#')[:4] */
    assert_int_equal(ds_parse_caption(&c, "x#x/NOUN#0.0#0.0#junk", "t"), 0);
    assert_float_equal(c.end, 0.0f, 0);
    ds_caption_free(&c);
    /* nan reads as 0 */
    assert_int_equal(ds_parse_caption(&c, "x#x/NOUN#nan#nan", "t"), 0);
    assert_float_equal(c.start, 0.0f, 0);
    ds_caption_free(&c);
    /* three fields: the end is missing */
    const char *bad[] = {"no hash", "a#b", "a#b/NOUN#0.0", "a#b/NOUN#x#0", "a#b/NOUN#2.0#1.0",
                         "#b/NOUN#0#0", "a#b/NOUN#-1#0", "a#b/NOUN c#0#0", "a#b/NOUN#inf#inf"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        if (ds_parse_caption(&c, bad[i], "cap.txt:7") != -1) fail_msg("accepted \"%s\"", bad[i]);
        assert_non_null(strstr(mola_last_error(), "cap.txt:7"));
    }
    assert_int_equal(ds_parse_caption(&c, "no hash", "f"), -1);
    assert_non_null(strstr(mola_last_error(), "without '#'"));
}

static void random_windows(void **state)
{
    dataset ds;
    ds_options o = {.root = root, .split = "train", .normalize = 0, .quiet = 1};
    assert_int_equal(ds_load(&ds, &o), 0);
    ds_rng r1, r2;
    ds_rng_seed(&r1, 42);
    ds_rng_seed(&r2, 42);
    int max_len = 48, C = ds.C;
    float *w = malloc(sizeof(float) * max_len * C), *w2 = malloc(sizeof(float) * max_len * C);
    int seen_short = 0;
    for (int k = 0; k < 200; k++) {
        int clip, clip2;
        const ds_caption *cap, *cap2;
        int len = ds_random_window(w, max_len, &ds, 4, &r1, &clip, &cap);
        int len2 = ds_random_window(w2, max_len, &ds, 4, &r2, &clip2, &cap2);
        assert_int_equal(len, len2);
        assert_int_equal(clip, clip2);
        assert_ptr_equal(cap, cap2);
        assert_memory_equal(w, w2, sizeof(float) * max_len * C);
        assert_true(len > 0 && len <= max_len && len % 4 == 0);
        if (len < max_len - 4) seen_short++;
        const ds_clip *c = &ds.clips[clip];
        assert_true(cap >= c->captions && cap < c->captions + c->n_captions);
        /* the window is consecutive frames of the clip: find its start from frame 0 */
        int start = -1;
        for (int s = 0; s + len <= c->T && start < 0; s++)
            if (c->motion[(size_t)s * C] == w[0]) start = s;
        assert_true(start >= 0);
        assert_memory_equal(w, c->motion + (size_t)start * C, sizeof(float) * len * C);
        for (int i = len * C; i < max_len * C; i++) assert_true(w[i] == 0.0f);
    }
    assert_true(seen_short > 0); /* the "double" coin shortens some windows by one unit */
    int lengths[3];
    const ds_caption *caps[3];
    float *batch = malloc(sizeof(float) * 3 * max_len * C);
    ds_random_batch(batch, lengths, caps, 3, max_len, &ds, 4, &r1);
    for (int b = 0; b < 3; b++) assert_true(lengths[b] % 4 == 0 && caps[b] != NULL);
    assert_int_equal(ds_window(w, &ds, 0, 59, 2, max_len), -1);
    assert_int_equal(ds_window(w, &ds, 99, 0, 2, max_len), -1);
    free(w), free(w2), free(batch);
    ds_free(&ds);
}

/* HumanML3D's cal_mean_variance: per-dimension population std averaged in groups. */
static void mean_std_groups(void **state)
{
    int T0 = 3, T1 = 2, C = 263;
    float *a = malloc(sizeof(float) * T0 * C), *b = malloc(sizeof(float) * T1 * C);
    for (int t = 0; t < T0; t++)
        for (int c = 0; c < C; c++) a[t * C + c] = (float)t * (1.0f + (float)c / 20.0f);
    for (int t = 0; t < T1; t++)
        for (int c = 0; c < C; c++) b[t * C + c] = (float)(c == 0 ? 10 * t : -t);
    const float *m[2] = {a, b};
    int len[2] = {T0, T1};
    float mean[263], std[263];
    assert_int_equal(ds_compute_mean_std(mean, std, m, len, 2, 22), 0);
    /* dimension 0: values 0, 1, 2, 0, 10 -> mean 2.6, population std sqrt(14.24) */
    assert_float_equal(mean[0], 2.6f, 1e-6);
    assert_float_equal(std[0], sqrtf(14.24f), 1e-5);
    /* dims 1, 2 form a group: their stds averaged */
    double s1 = 0, s2 = 0;
    for (int d = 1; d <= 2; d++) {
        double f = (double)(1.0f + (float)d / 20.0f), v[5] = {0, f, 2 * f, 0, -1}, mu = 0, var = 0;
        for (int i = 0; i < 5; i++) mu += v[i] / 5;
        for (int i = 0; i < 5; i++) var += (v[i] - mu) * (v[i] - mu) / 5;
        if (d == 1) s1 = sqrt(var); else s2 = sqrt(var);
    }
    assert_float_equal(std[1], (float)((s1 + s2) / 2), 1e-5);
    assert_float_equal(std[2], std[1], 0);
    assert_float_equal(std[4], std[66], 0);   /* ric group */
    assert_float_equal(std[67], std[192], 0); /* rot group */
    assert_true(std[66] != std[67]);
    assert_int_equal(ds_compute_mean_std(mean, std, m, len, 0, 22), -1);
    free(a), free(b);
}

static void joints_files(void **state)
{
    char path[512];
    snprintf(path, sizeof path, "%s/j.npy", root);
    float j[2 * 22 * 3];
    for (int i = 0; i < 2 * 66; i++) j[i] = (float)i;
    int64_t shape[3] = {2, 22, 3};
    assert_int_equal(npy_write_f32(path, j, 3, shape), 0);
    float *out;
    int T;
    assert_int_equal(ds_read_joints(&out, &T, path, 22), 0);
    assert_int_equal(T, 2);
    assert_memory_equal(out, j, sizeof j);
    free(out);
    assert_int_equal(ds_read_joints(&out, &T, path, 21), -1);
    assert_non_null(strstr(mola_last_error(), "expected (T, 21, 3)"));
    int64_t flat[2] = {2, 66};
    assert_int_equal(npy_write_f32(path, j, 2, flat), 0);
    assert_int_equal(ds_read_joints(&out, &T, path, 22), -1);
    assert_null(out);
    /* motion file of the wrong width through the public reader */
    assert_int_equal(ds_read_motion(&out, &T, path, 263), -1);
    assert_non_null(strstr(mola_last_error(), "expected (T, 263)"));
    remove(path);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(loads_and_counts),
        cmocka_unit_test(whole_split_errors),
        cmocka_unit_test(caption_lines),
        cmocka_unit_test(random_windows),
        cmocka_unit_test(mean_std_groups),
        cmocka_unit_test(joints_files),
    };
    return cmocka_run_group_tests_name("dataset", tests, setup, teardown);
}
