/* test_conform.c — the golden-suite runner (conform/conform.c): SHA-256 against the FIPS
 * 180-4 examples, the manifest parser's rejections, and the kernel-perturbation
 * proof: swapping one float kernel of the runner's table for a copy with one
 * changed constant makes exactly that kernel's vectors fail, by name.
 * (tests/cli_conform.sh has the byte-flip proofs and the relinked perturbations.) */
#include "testutil.h"

#include "../conform/conform.h"
#include "kernels/kernels.h"

static void hex(char *out, const uint8_t h[32])
{
    for (int i = 0; i < 32; i++) sprintf(out + 2 * i, "%02x", h[i]);
}

static void sha256_known_answers(void **state)
{
    (void)state;
    uint8_t h[32];
    char s[65];
    conform_sha256(h, "abc", 3);
    hex(s, h);
    assert_string_equal(s, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    conform_sha256(h, "", 0);
    hex(s, h);
    assert_string_equal(s, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    const char *m = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"; /* 56 bytes: two padding blocks */
    conform_sha256(h, m, strlen(m));
    hex(s, h);
    assert_string_equal(s, "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    static char mil[1000000];
    memset(mil, 'a', sizeof mil);
    conform_sha256(h, mil, sizeof mil);
    hex(s, h);
    assert_string_equal(s, "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

#define HEAD "# mola-vectors\t1\tdoc/vectors.md\n"
#define SHA "0000000000000000000000000000000000000000000000000000000000000000"
#define ROW(files) "a\tfloat\trelu\t-\tallclose\t1e-5\t0\tieee754-binary32-rne\t1\t-\t" files "\n"

static int parse(const char *text)
{
    conform_manifest m;
    mola_clear_error();
    int rc = conform_manifest_parse(&m, text, strlen(text), "t.tsv");
    if (rc) {
        assert_non_null(strstr(mola_last_error(), "t.tsv"));
        assert_null(m.v);
        return -1;
    }
    int n = m.n;
    conform_manifest_free(&m);
    return n;
}

static void manifest_parser(void **state)
{
    (void)state;
    assert_int_equal(parse(HEAD ROW("inp:k/a.npy:" SHA "\tout:k/b.npy:" SHA)), 1);
    assert_int_equal(parse(HEAD "# comment\n\n" ROW("-\tout:k/b.npy:" SHA)), 1);
    assert_int_equal(parse(""), -1);                                   /* no header */
    assert_int_equal(parse("# mola-vectors\t2\n"), -1);                /* another version */
    assert_int_equal(parse("# mola-vectors\n"), -1);
    assert_int_equal(parse(HEAD ROW("-\t-")), -1);                     /* no output */
    assert_int_equal(parse(HEAD ROW("-\tout:/etc/passwd:" SHA)), -1);  /* absolute path */
    assert_int_equal(parse(HEAD ROW("-\tout:k/../../x:" SHA)), -1);    /* escapes the directory */
    assert_int_equal(parse(HEAD ROW("-\tout:k/b.npy:00")), -1);        /* short digest */
    assert_int_equal(parse(HEAD ROW("-\tout:k/b.npy:" SHA ",")), -1);  /* trailing comma */
    assert_int_equal(parse(HEAD ROW("-\tout:k/b.npy:" SHA "\textra")), -1); /* 13 fields */
    assert_int_equal(parse(HEAD "a\tfloat\trelu\n"), -1);              /* 3 fields */
    assert_int_equal(parse(HEAD ROW("-\tout:k/b.npy:" SHA) ROW("-\tout:k/b.npy:" SHA)), -1); /* duplicate id */
    assert_int_equal(parse(HEAD "a\tdouble\trelu\t-\tallclose\t1e-5\t0\tr\t1\t-\t-\tout:b:" SHA "\n"), -1);
    assert_int_equal(parse(HEAD "a\tfloat\trelu\t-\tclose\t1e-5\t0\tr\t1\t-\t-\tout:b:" SHA "\n"), -1);
    assert_int_equal(parse(HEAD "a\tfloat\trelu\t-\tallclose\tnan\t0\tr\t1\t-\t-\tout:b:" SHA "\n"), -1);
    assert_int_equal(parse(HEAD "a\tfloat\trelu\t-\tallclose\t-1\t0\tr\t1\t-\t-\tout:b:" SHA "\n"), -1);
    assert_int_equal(parse(HEAD "a\tfloat\trelu\t-\tallclose\t1\t0\tr\t2\t-\t-\tout:b:" SHA "\n"), -1);
    /* the committed manifest parses, every file with a SHA-256 */
    FILE *f = fopen("vectors/MANIFEST.tsv", "rb");
    assert_non_null(f);
    static char buf[1 << 22];
    size_t n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    conform_manifest m;
    assert_int_equal(conform_manifest_parse(&m, buf, n, "vectors/MANIFEST.tsv"), 0);
    int nfloat = 0, nfixed = 0;
    for (int i = 0; i < m.n; i++) {
        if (strcmp(m.v[i].engine, "float")) nfixed++;
        else nfloat++;
    }
    print_message("manifest: %d float, %d fixed vectors\n", nfloat, nfixed);
    assert_true(nfloat >= 100 && nfixed >= 80);
    conform_manifest_free(&m);
}

/* Run the float kernel vectors whose id contains filter; return the report. */
static char report[1 << 18];
static int run(const char *filter, int *passed, int *failed)
{
    FILE *f = fmemopen(report, sizeof report, "w");
    assert_non_null(f);
    conform_options o = {"float", filter, 1, f};
    int rc = conform_run("vectors", &o, passed, failed);
    fclose(f);
    return rc;
}

/* layernorm with eps 1e-2 instead of the 1e-5 it is given: one changed constant */
static void layernorm_eps_changed(float *out, const float *inp, const float *gamma, const float *beta, int N, int D,
                                  float eps)
{
    (void)eps;
    layernorm(out, inp, gamma, beta, N, D, 1e-2f);
}
/* linear that moves its last output element by 1e-3 relative */
static void linear_off_by_one_element(float *out, const float *inp, const float *weight, const float *bias, int N,
                                      int Din, int Dout)
{
    linear(out, inp, weight, bias, N, Din, Dout);
    out[(size_t)N * Dout - 1] += 1e-3f * (1.0f + fabsf(out[(size_t)N * Dout - 1]));
}

static void perturbed_kernel_fails_by_name(void **state)
{
    (void)state;
    int p, f;
    assert_int_equal(run("float.kernel.", &p, &f), 0);
    assert_int_equal(f, 0);
    const int total = p;

    conform_kernels.layernorm = layernorm_eps_changed;
    assert_int_equal(run("float.kernel.", &p, &f), 0);
    conform_kernels_reset();
    print_message("layernorm eps 1e-2: %d failed\n", f);
    assert_int_equal(f, 4); /* the four layernorm vectors, nothing else */
    assert_non_null(strstr(report, "FAIL float.kernel.layernorm_beta "));
    assert_non_null(strstr(report, "FAIL float.kernel.layernorm_offset "));
    assert_non_null(strstr(report, "ok   float.kernel.linear_bias "));
    assert_non_null(strstr(report, "first element out of tolerance")); /* --verbose */
    assert_int_equal(p + f, total);

    conform_kernels.linear = linear_off_by_one_element;
    assert_int_equal(run("float.kernel.linear_", &p, &f), 0);
    conform_kernels_reset();
    /* the forward vectors (not the _grad ones) fail, naming the last element */
    assert_non_null(strstr(report, "FAIL float.kernel.linear_wide "));
    assert_non_null(strstr(report, "ok   float.kernel.linear_wide_grad "));
    assert_int_equal(f, 4);
    char want[64];
    tensor t;
    assert_int_equal(npy_read("vectors/ref/kernels/linear_wide_out.npy", &t), 0);
    snprintf(want, sizeof want, "out: first element out of tolerance [%lld]", (long long)t.size - 1);
    tensor_free(&t);
    assert_non_null(strstr(report, want));

    /* back to the real kernels: all pass again */
    assert_int_equal(run("float.kernel.", &p, &f), 0);
    assert_int_equal(f, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(sha256_known_answers),
        cmocka_unit_test(manifest_parser),
        cmocka_unit_test(perturbed_kernel_fails_by_name),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
