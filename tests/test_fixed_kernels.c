/* test_fixed_kernels.c — the integer kernels of fixed/ against the independent oracle.
 *
 * vectors/fixed/kernels/ (tools/make_fixed_vectors.py, computed by
 * tools/fixed_oracle.py) holds one set of .npy files per vector; every
 * vector is run with the fast and the reference implementation of its kernel
 * through fixed/fx_vectors.c (the same code cortexm/ runs on the
 * microcontrollers) and must match integer for integer.  Then properties
 * that hold whatever the oracle says: softmax rows sum to one, isqrt is exact
 * on squares, sin^2 + cos^2 = 1, every kernel of the runner has vectors and
 * every vector fits the Cortex-M work buffer, and a corrupted vector is caught
 * and named (random shapes, fast against reference: tests/test_fixed_fuzz.c).
 *
 * Report lines: "ok fixed/ID" or "FAIL fixed/ID (variant): ..." per vector
 * and variant, then "fixed kernels: N passed, N failed".
 */
#include "testutil.h"

#include "fixed_kernels.h"
#include "fx_vectors.h"

#define VEC_DIR "vectors/fixed/kernels"
#define WORK_BYTES (1u << 20)

/* ---- a minimal .npy reader for the integer dtypes (1-D, little-endian) ---- */
typedef struct {
    fx_array a;
    void *buf;
} loaded;

static int load_npy(const char *path, loaded *out)
{
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    unsigned char head[10];
    if (fread(head, 1, 10, f) != 10 || memcmp(head, "\x93NUMPY", 6) != 0 || head[6] != 1) {
        fclose(f);
        return -1;
    }
    const size_t hlen = head[8] | ((size_t)head[9] << 8);
    char hdr[1024];
    if (hlen >= sizeof hdr || fread(hdr, 1, hlen, f) != hlen) {
        fclose(f);
        return -1;
    }
    hdr[hlen] = 0;
    int dtype = -1, size = 0;
    if (strstr(hdr, "'<i1'") || strstr(hdr, "'|i1'")) dtype = FX_I8, size = 1;
    if (strstr(hdr, "'<i2'")) dtype = FX_I16, size = 2;
    if (strstr(hdr, "'<i4'")) dtype = FX_I32, size = 4;
    if (strstr(hdr, "'<i8'")) dtype = FX_I64, size = 8;
    const char *sh = strstr(hdr, "'shape': (");
    if (dtype < 0 || !sh || strstr(hdr, "'fortran_order': True")) {
        fclose(f);
        return -1;
    }
    long n = strtol(sh + 10, NULL, 10);
    if (n < 0 || n > (1L << 24)) {
        fclose(f);
        return -1;
    }
    void *buf = malloc((size_t)(n ? n : 1) * size);
    if (!buf || fread(buf, (size_t)size, (size_t)n, f) != (size_t)n || fgetc(f) != EOF) {
        free(buf);
        fclose(f);
        return -1;
    }
    fclose(f);
    out->buf = buf;
    out->a.dtype = dtype;
    out->a.n = (int32_t)n;
    out->a.data = buf;
    return 0;
}

typedef struct {
    fx_case c;
    char id[96], kernel[48];
    loaded files[FX_MAX_INPUTS + 2];
    int nfiles;
} vec;

static void vec_free(vec *v)
{
    for (int i = 0; i < v->nfiles; i++) free(v->files[i].buf);
    v->nfiles = 0;
}

static int vec_load(vec *v, const char *id, const char *kernel, int n_in)
{
    char path[512];
    memset(v, 0, sizeof *v);
    snprintf(v->id, sizeof v->id, "%s", id);
    snprintf(v->kernel, sizeof v->kernel, "%s", kernel);
    if (n_in < 0 || n_in > FX_MAX_INPUTS) return -1;
    for (int i = -1; i <= n_in; i++) {
        char role[16];
        if (i < 0) snprintf(role, sizeof role, "params");
        else if (i == n_in) snprintf(role, sizeof role, "out");
        else snprintf(role, sizeof role, "in%d", i);
        snprintf(path, sizeof path, VEC_DIR "/%s.%s.npy", id, role);
        if (load_npy(path, &v->files[v->nfiles]) != 0) {
            print_message("cannot read %s\n", path);
            vec_free(v);
            return -1;
        }
        v->nfiles++;
    }
    v->c.id = v->id;
    v->c.kernel = v->kernel;
    v->c.params = v->files[0].a;
    v->c.n_in = n_in;
    for (int i = 0; i < n_in; i++) v->c.in[i] = v->files[1 + i].a;
    v->c.out = v->files[1 + n_in].a;
    return 0;
}

/* Iterate over the manifest: calls fn for every vector line. */
typedef void (*vec_fn)(vec *v, void *ctx);
static int for_each_vector(vec_fn fn, void *ctx)
{
    FILE *f = fopen(VEC_DIR "/MANIFEST.tsv", "r");
    if (!f) fail_msg("cannot open " VEC_DIR "/MANIFEST.tsv");
    char line[4096];
    int count = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || line[0] == '\n') continue;
        char id[96], kernel[48], rounding[64];
        int n_in, version;
        if (sscanf(line, "%95s %47s %d %63s %d", id, kernel, &n_in, rounding, &version) != 5) {
            fclose(f);
            fail_msg("bad manifest line: %s", line);
        }
        assert_string_equal(rounding, MOLA_FIXED_ROUNDING);
        assert_int_equal(version, MOLA_FIXED_VECTOR_VERSION);
        vec v;
        if (vec_load(&v, id, kernel, n_in) != 0) {
            fclose(f);
            fail_msg("vector %s: missing or unreadable files", id);
        }
        fn(&v, ctx);
        vec_free(&v);
        count++;
    }
    fclose(f);
    return count;
}

typedef struct {
    void *work;
    int pass, fail;
    uint32_t checksum; /* FNV-1a over the per-vector output hashes, in manifest order */
} run_ctx;

static void run_one(vec *v, void *vctx)
{
    run_ctx *ctx = vctx;
    for (int variant = 0; variant < 2; variant++) {
        fx_result r;
        const int st = fx_vector_run(&v->c, variant, ctx->work, WORK_BYTES, &r);
        const char *vn = variant ? "ref" : "fast";
        if (variant == 0)
            for (int b = 0; b < 32; b += 8) ctx->checksum = (ctx->checksum ^ ((r.hash >> b) & 0xffu)) * 16777619u;
        if (st == FX_OK) {
            ctx->pass++;
            if (variant == 0) printf("ok fixed/%s (%d integers)\n", v->id, (int)r.n_out);
        } else if (st == FX_DIFFER) {
            ctx->fail++;
            printf("FAIL fixed/%s (%s): element %d is %lld, want %lld\n", v->id, vn, (int)r.index, (long long)r.got,
                   (long long)r.want);
        } else {
            ctx->fail++;
            printf("FAIL fixed/%s (%s): %s\n", v->id, vn, r.why);
        }
    }
}

static void oracle_vectors_bit_exact(void **state)
{
    run_ctx ctx = {malloc(WORK_BYTES), 0, 0, 2166136261u};
    assert_non_null(ctx.work);
    const int n = for_each_vector(run_one, &ctx);
    free(ctx.work);
    printf("fixed kernels: %d passed, %d failed (%d vectors x fast/ref), checksum %08x\n", ctx.pass, ctx.fail, n,
           (unsigned)ctx.checksum);
    assert_true(n >= 120); /* the suite did not silently shrink */
    assert_int_equal(ctx.fail, 0);
}

/* Every vector runs in the Cortex-M runners' work buffer (cortexm/test_main.c,
 * cortexm/conform_main.c: 24 KiB), fast and reference. */
#define DEVICE_WORK_BYTES 24576
static void fits_device(vec *v, void *vctx)
{
    void *work = vctx;
    for (int variant = 0; variant < 2; variant++) {
        fx_result r;
        const int st = fx_vector_run(&v->c, variant, work, DEVICE_WORK_BYTES, &r);
        if (st != FX_OK) fail_msg("vector %s (variant %d) in %d bytes of work: status %d (%s)", v->id, variant,
                                  DEVICE_WORK_BYTES, st, r.why);
    }
}
static void vectors_fit_the_device_work_buffer(void **state)
{
#if defined(__x86_64__)
    /* the host's x86 SIMD variants take more scratch than any device build; the bound is the
     * devices' (their suites run every vector in this buffer: make targets) */
    skip();
#endif
    void *work = malloc(DEVICE_WORK_BYTES);
    assert_non_null(work);
    for_each_vector(fits_device, work);
    free(work);
}

/* Every kernel of the runner's table has at least one vector. */
typedef struct {
    char seen[64][48];
    int n;
} kernel_set;
static void note_kernel(vec *v, void *vctx)
{
    kernel_set *s = vctx;
    for (int i = 0; i < s->n; i++)
        if (!strcmp(s->seen[i], v->kernel)) return;
    if (s->n < 64) snprintf(s->seen[s->n++], 48, "%s", v->kernel);
}
static void every_kernel_has_vectors(void **state)
{
    kernel_set s;
    memset(&s, 0, sizeof s);
    for_each_vector(note_kernel, &s);
    assert_true(fx_vector_n_kernels() >= 38);
    for (int k = 0; k < fx_vector_n_kernels(); k++) {
        int found = 0;
        for (int i = 0; i < s.n; i++) found |= !strcmp(s.seen[i], fx_vector_kernel(k));
        if (!found) fail_msg("no vector for kernel %s", fx_vector_kernel(k));
    }
}

/* A corrupted vector fails and is named: one changed output value, a wrong
 * rounding id, an input of the wrong size. */
static void corrupted_vectors_are_caught(void **state)
{
    vec v;
    assert_int_equal(vec_load(&v, "conv1d_s16_k3", "conv1d_s16", 5), 0);
    void *work = malloc(WORK_BYTES);
    fx_result r;
    assert_int_equal(fx_vector_run(&v.c, 0, work, WORK_BYTES, &r), FX_OK);
    int16_t *out = (int16_t *)v.files[6].buf;
    out[7] ^= 1;
    assert_int_equal(fx_vector_run(&v.c, 0, work, WORK_BYTES, &r), FX_DIFFER);
    assert_int_equal(r.index, 7);
    out[7] ^= 1;
    int16_t *x = (int16_t *)v.files[1].buf; /* an input value changes some output */
    x[3] = (int16_t)(x[3] ^ 0x4000);
    assert_int_equal(fx_vector_run(&v.c, 1, work, WORK_BYTES, &r), FX_DIFFER);
    x[3] = (int16_t)(x[3] ^ 0x4000);
    int32_t *p = (int32_t *)v.files[0].buf;
    p[1] = 2; /* another rounding mode */
    assert_int_equal(fx_vector_run(&v.c, 0, work, WORK_BYTES, &r), FX_BAD);
    p[1] = MOLA_FIXED_ROUNDING_ID;
    p[2 + 1] += 1; /* T no longer matches the input size */
    assert_int_equal(fx_vector_run(&v.c, 0, work, WORK_BYTES, &r), FX_BAD);
    p[2 + 1] -= 1;
    assert_int_equal(fx_vector_run(&v.c, 0, work, 16, &r), FX_NOWORK);
    v.c.kernel = "no_such_kernel";
    assert_int_equal(fx_vector_run(&v.c, 0, work, WORK_BYTES, &r), FX_UNKNOWN);
    free(work);
    vec_free(&v);
}

/* Every parameter of every vector set to a neighbour or an extreme value: the
 * dispatcher validates before running, so nothing reads or writes out of
 * bounds (ASan/UBSan in `make test SANITIZE=1`) and every run ends with a status. */
typedef struct {
    void *work;
    int runs, rejected;
} mutate_ctx;
static void mutate_params(vec *v, void *vctx)
{
    mutate_ctx *ctx = vctx;
    int32_t *p = (int32_t *)v->files[0].buf;
    for (int i = 2; i < v->c.params.n; i++) {
        const int32_t keep = p[i];
        const int32_t tries[] = {keep > INT32_MIN ? keep - 1 : keep, keep < INT32_MAX ? keep + 1 : keep, 0, -1, 1, 2,
                                 31, -32, 65537, INT32_MAX, INT32_MIN};
        for (size_t t = 0; t < sizeof tries / sizeof *tries; t++) {
            p[i] = tries[t];
            for (int variant = 0; variant < 2; variant++) {
                fx_result r;
                const int st = fx_vector_run(&v->c, variant, ctx->work, WORK_BYTES, &r);
                assert_true(st == FX_OK || st == FX_DIFFER || st == FX_BAD || st == FX_NOWORK);
                ctx->runs++;
                ctx->rejected += st < 0;
            }
        }
        p[i] = keep;
    }
}
static void mutated_parameters_never_crash(void **state)
{
    mutate_ctx ctx = {malloc(WORK_BYTES), 0, 0};
    assert_non_null(ctx.work);
    for_each_vector(mutate_params, &ctx);
    free(ctx.work);
    printf("mutated parameters: %d runs, %d rejected by validation\n", ctx.runs, ctx.rejected);
    assert_true(ctx.rejected > ctx.runs / 2);
}

/* ---- properties ------------------------------------------------------------- */
static uint32_t lcg(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;
    return *s;
}

static void softmax_rows_sum_to_one(void **state)
{
    uint32_t s = 1;
    int32_t x[200];
    int16_t p[200];
    for (int trial = 0; trial < 300; trial++) {
        const int n = 1 + (int)(lcg(&s) % 200);
        const int32_t range = 1 + (int32_t)(lcg(&s) % 100000);
        for (int j = 0; j < n; j++) x[j] = (int32_t)(lcg(&s) % (uint32_t)range) - range / 2;
        int32_t m;
        int e = 0;
        m = (int32_t)(1u << 30) + (int32_t)(lcg(&s) % (1u << 30)); /* a Q31 mantissa */
        e = -(int)(lcg(&s) % 12);
        softmax_q15(p, x, 1, n, m, e);
        int32_t sum = 0, mx = 0;
        for (int j = 0; j < n; j++) {
            assert_true(p[j] >= 0);
            sum += p[j];
            if (p[j] > mx) mx = p[j];
        }
        if (sum < 32768 - n - 1 || sum > 32768 + n) fail_msg("row of %d sums to %d", n, (int)sum);
        /* the largest logit gets the largest probability */
        int jmax = 0;
        for (int j = 1; j < n; j++)
            if (x[j] > x[jmax]) jmax = j;
        assert_int_equal(p[jmax], mx);
    }
}

static void isqrt_exact_on_squares(void **state)
{
    for (uint32_t i = 0; i < 65536; i += 7) {
        assert_int_equal(fx_isqrt32(i * i), i);
        if (i) assert_int_equal(fx_isqrt32(i * i - 1), i - 1);
    }
    assert_int_equal(fx_isqrt32(UINT32_MAX), 65535);
    uint32_t s = 7;
    for (int k = 0; k < 20000; k++) {
        const uint64_t r = lcg(&s); /* < 2^32: r^2 fits */
        const uint64_t r2 = r * r;
        if (fx_isqrt64(r2) != r || (r && fx_isqrt64(r2 - 1) != r - 1)) fail_msg("isqrt64 wrong at %llu", (unsigned long long)r);
    }
    assert_int_equal(fx_isqrt64(UINT64_MAX), UINT32_MAX);
}

static void sin_cos_unit_circle(void **state)
{
    int16_t prev = -1;
    for (uint32_t ph = 0; ph < (1u << 30); ph += 1u << 14) {
        const int32_t sn = fx_sin_q15(ph), cs = fx_cos_q15(ph);
        const int64_t r2 = (int64_t)sn * sn + (int64_t)cs * cs;
        if (r2 < (int64_t)32760 * 32760 || r2 > (int64_t)32772 * 32772) fail_msg("|(sin, cos)| off at phase %u", ph);
        assert_true(sn >= prev); /* non-decreasing on the first quadrant */
        prev = (int16_t)sn;
        assert_int_equal(fx_sin_q15(ph + (1u << 31)), -sn); /* odd symmetry */
    }
    assert_int_equal(fx_sin_q15(0), 0);
    assert_int_equal(fx_sin_q15(1u << 30), 32767);
    assert_int_equal(fx_cos_q15(1u << 31), -32767);
}

/* mbqm is a multiply by m * 2^(e-31), rounded: within one unit of the exact value. */
static void mbqm_close_to_exact(void **state)
{
    uint32_t s = 3;
    for (int k = 0; k < 100000; k++) {
        const int32_t x = (int32_t)lcg(&s) >> (lcg(&s) % 24);
        const int32_t m = (int32_t)(1u << 30) + (int32_t)(lcg(&s) % (1u << 30));
        const int e = -(int)(lcg(&s) % 32);
        /* exact value x*m / 2^(31-e) as long double is fine here: a test, not fixed/ */
        const long double exact = (long double)x * m / ldexpl(1.0L, 31 - e);
        const int32_t got = mbqm(x, m, e);
        if (fabsl((long double)got - exact) > 1.0L) fail_msg("mbqm(%d, %d, %d) = %d, exact %Lf", x, m, e, got, exact);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(oracle_vectors_bit_exact),  cmocka_unit_test(every_kernel_has_vectors),
        cmocka_unit_test(vectors_fit_the_device_work_buffer),
        cmocka_unit_test(corrupted_vectors_are_caught), cmocka_unit_test(mutated_parameters_never_crash),
        cmocka_unit_test(softmax_rows_sum_to_one),
        cmocka_unit_test(isqrt_exact_on_squares),    cmocka_unit_test(sin_cos_unit_circle),
        cmocka_unit_test(mbqm_close_to_exact),
    };
    return cmocka_run_group_tests_name("fixed_kernels", tests, NULL, NULL);
}
