/* test_fuzz_regress.c — replays the fuzzers' findings for the text and
 * control parsers: tests/fuzz/regress/<target>-<what> for the targets
 * mocap, caption, control and vocab (tests/fuzz/fuzz_<target>.c; the npy,
 * safetensors and json ones are replayed by tests/test_io.c).  Each input is
 * fed to the parser the way its fuzz target does (the same mode byte), and
 * must be handled: accepted, or rejected with one message line naming the
 * input; never a crash, UB or a leak (make test SANITIZE=1).  The inputs
 * that once crashed are named here with the verdict they must now get.
 * Also: the fixed bugs, each by a hand-written minimal case. */
#include <dirent.h>
#include <unistd.h>

#include "testutil.h"
#include "data/controls.h"
#include "data/dataset.h"
#include "data/mocap.h"
#include "text/text.h"

static uint8_t *slurp(const char *path, size_t *n)
{
    uint8_t *b;
    if (mola_read_file(path, (size_t)1 << 24, &b, n)) fail_msg("%s", mola_last_error());
    return b;
}

static void rejected_naming(const char *name)
{
    const char *e = mola_last_error();
    if (!strstr(e, name)) fail_msg("message '%s' does not name %s", e, name);
    assert_null(strchr(e, '\n'));
}

/* returns 0 accepted, -1 rejected (checked) */
static int replay_mocap(const uint8_t *b, size_t n)
{
    if (n < 1) return 0;
    const int mode = b[0] % 5;
    const char *text = (const char *)b + 1;
    size_t m = n - 1;
    float *j = NULL;
    int T = 0, rc;
    double fps;
    asf_skeleton *s = malloc(sizeof *s);
    assert_non_null(s);
    mola_clear_error();
    if (mode == 3 || mode == 4) {
        rc = bvh_parse(&j, &T, &fps, text, m, "r.bvh", mode == 3 ? 0 : 0.01);
        if (rc) rejected_naming("r.bvh");
    } else if (mode == 0 || mode == 2) {
        const char *nul = mode == 2 ? memchr(text, 0, m) : NULL;
        rc = asf_parse(s, text, nul ? (size_t)(nul - text) : m, "r.asf");
        if (rc) rejected_naming("r.asf");
        else if (nul) {
            rc = amc_parse(&j, NULL, &T, s, nul + 1, m - (size_t)(nul - text) - 1, "r.amc");
            if (rc) rejected_naming("r.amc");
        }
    } else {
        rc = 0; /* mode 1 (the fuzzer's fixed skeleton): the AMC part alone is covered by modes 0/2 */
    }
    if (rc == 0 && j) {
        for (long i = 0; i < (long)T * MOCAP_J * 3; i++) assert_true(isfinite(j[i]));
    }
    free(j);
    free(s);
    return rc;
}

static int replay_caption(const uint8_t *b, size_t n)
{
    char *line = malloc(n + 1);
    assert_non_null(line);
    memcpy(line, b, n);
    line[n] = 0;
    ds_caption cap;
    mola_clear_error();
    int rc = ds_parse_caption(&cap, line, "r.txt");
    free(line);
    if (rc) {
        rejected_naming("r.txt");
        return -1;
    }
    assert_true(isfinite(cap.start) && isfinite(cap.end) && cap.start >= 0 && cap.start <= cap.end);
    ds_caption_free(&cap);
    return 0;
}

static int write_tmp(char *path, size_t cap, const char *tag, const uint8_t *b, size_t n)
{
    snprintf(path, cap, "/tmp/mola_regress_%s_%ld", tag, (long)getpid());
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    if (n) assert_int_equal(fwrite(b, 1, n, f), n);
    assert_int_equal(fclose(f), 0);
    return 0;
}

static int replay_control(const uint8_t *b, size_t n)
{
    if (n < 1) return 0;
    char path[128];
    write_tmp(path, sizeof path, "control", b + 1, n - 1);
    const int mode = b[0] % 4;
    mola_clear_error();
    int rc;
    if (mode == 0) {
        tensor t;
        rc = ctrl_read(path, &t, 22, 2, 196);
        if (rc == 0) tensor_free(&t);
    } else {
        static const char *const kind[3] = { "path:", "inbetween:", "upper:" };
        char spec[160];
        snprintf(spec, sizeof spec, "%s%s", kind[mode - 1], path);
        float *out = NULL;
        int N = mode == 2 ? 0 : 60;
        rc = ctrl_build(&out, &N, 22, spec, 2.0);
        if (rc == 0) free(out);
        else assert_null(out);
    }
    if (rc) rejected_naming(path);
    unlink(path);
    return rc;
}

static int replay_vocab(const uint8_t *b, size_t n)
{
    char path[128];
    write_tmp(path, sizeof path, "vocab", b, n);
    text_vocab v;
    mola_clear_error();
    int rc = vocab_load(&v, path);
    if (rc) rejected_naming(path);
    else vocab_free(&v);
    unlink(path);
    return rc;
}

/* the inputs that crashed a target, and the verdict they get now */
static const struct { const char *file; int rc; } known[] = {
    { "mocap-dof-twice", -1 },   /* two dof lines in one bone overran dof[3] (ref/data/mocap.c) */
    { "caption-end-1e40", -1 },  /* an end of 7.7e40 s became +Inf as float (ref/data/dataset.c) */
    { "mocap-bvh-channels-eof", -1 },
    { "control-inbetween-short", -1 }, /* a 4-frame in-between file: the message did not name it (ref/data/controls.c) */ /* a CHANNELS list cut by the end of the file: -1 without a message (ref/data/mocap.c) */
};

static void replay_all(void **state)
{
    (void)state;
    DIR *d = opendir("tests/fuzz/regress");
    if (!d) skip();
    struct dirent *e;
    int count = 0;
    while ((e = readdir(d))) {
        const char *nm = e->d_name;
        int (*fn)(const uint8_t *, size_t) = !strncmp(nm, "mocap-", 6)     ? replay_mocap
                                             : !strncmp(nm, "caption-", 8) ? replay_caption
                                             : !strncmp(nm, "control-", 8) ? replay_control
                                             : !strncmp(nm, "vocab-", 6)   ? replay_vocab
                                                                           : NULL;
        if (!fn) continue; /* npy-, safetensors-, json-: tests/test_io.c; manifest-: tests/test_conform.c */
        char path[512];
        snprintf(path, sizeof path, "tests/fuzz/regress/%s", nm);
        size_t n;
        uint8_t *b = slurp(path, &n);
        int rc = fn(b, n);
        free(b);
        for (size_t k = 0; k < sizeof known / sizeof known[0]; k++)
            if (!strcmp(known[k].file, nm) && rc != known[k].rc)
                fail_msg("%s: verdict %d, expected %d", path, rc, known[k].rc);
        count++;
    }
    closedir(d);
    assert_true(count >= (int)(sizeof known / sizeof known[0]));
    print_message("replayed %d fuzz regression inputs\n", count);
}

/* the fixed bugs by hand: a second dof line of a bone is "repeated" ... */
static void dof_lines_accumulate(void **state)
{
    (void)state;
    const char *asf = ":version 1.10\n:units\n  length 0.45\n  angle deg\n:root\n  order TX TY TZ RX RY RZ\n"
                      "  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n:bonedata\n  begin\n    id 1\n"
                      "    name a\n    direction 0 1 0\n    length 1\n    axis 0 0 0 XYZ\n    dof rx ry\n"
                      "    dof rz rx\n  end\n:hierarchy\n  begin\n    root a\n  end\n";
    asf_skeleton *s = malloc(sizeof *s);
    assert_non_null(s);
    assert_int_equal(asf_parse(s, asf, strlen(asf), "t.asf"), -1);
    assert_non_null(strstr(mola_last_error(), "repeated dof 'rx'"));
    free(s);
}

/* ... and a caption time beyond 1e6 s (or beyond float) is "not seconds" */
static void caption_huge_times(void **state)
{
    (void)state;
    ds_caption cap;
    assert_int_equal(ds_parse_caption(&cap, "a man walks#a/DET man/NOUN walk/VERB#0#1e7", "c.txt"), -1);
    assert_non_null(strstr(mola_last_error(), "not seconds"));
    assert_int_equal(ds_parse_caption(&cap, "a man walks#a/DET man/NOUN walk/VERB#0#4e38", "c.txt"), -1);
    assert_int_equal(ds_parse_caption(&cap, "a man walks#a/DET man/NOUN walk/VERB#0.5#999999", "c.txt"), 0);
    assert_float_equal(cap.end, 999999.0, 0.5);
    ds_caption_free(&cap);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(replay_all),
        cmocka_unit_test(dof_lines_accumulate),
        cmocka_unit_test(caption_huge_times),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
