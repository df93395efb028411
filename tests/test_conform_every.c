/* test_conform_every.c — the two detection properties of the golden suite
 *, for every case rather than a sample:
 *
 *  - every file of vectors/MANIFEST.tsv (inputs, models, expected outputs of
 *    both engines: each distinct path once), with one byte changed in a copy
 *    of vectors/ (a different offset per file, headers included), makes the
 *    runner fail a vector that lists it, by name, naming the file ("SHA-256
 *    of PATH differs"); the byte restored, that vector passes again (checked
 *    for a sample, the full suite runs in tests/cli_conform.sh);
 *  - every float kernel of the runner's table (conform_kernels: conv1d,
 *    linear, layernorm, sigmoid, silu, swiglu) swapped for a copy with one
 *    changed constant makes every vector of that kernel fail, by name, and
 *    no vector of another kernel.  (The fixed-point kernels are perturbed by
 *    relinking patched copies in tests/cli_conform.sh.)
 *
 * In process through conform_run (conform/conform.h), report into a memory
 * stream, so the 700 runs take seconds. */
#include <unistd.h>

#include "testutil.h"

#include "../conform/conform.h"
#include "kernels/kernels.h"

static char g_copy[256];      /* the copy of vectors/ */
static conform_manifest g_man; /* the manifest of the copy */
static char *g_report;
static size_t g_report_n;

static int setup(void **state)
{
    (void)state;
    snprintf(g_copy, sizeof g_copy, "/tmp/mola_conform_every.%d", (int)getpid());
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s' && cp -R vectors '%s'", g_copy, g_copy);
    if (system(cmd) != 0) return -1;
    uint8_t *text;
    size_t n;
    if (mola_read_file("vectors/MANIFEST.tsv", (size_t)1 << 26, &text, &n)) return -1;
    int rc = conform_manifest_parse(&g_man, (const char *)text, n, "vectors/MANIFEST.tsv");
    free(text);
    return rc;
}

static int teardown(void **state)
{
    (void)state;
    conform_manifest_free(&g_man);
    free(g_report);
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_copy);
    return system(cmd) == 0 ? 0 : -1;
}

/* Run the vectors of dir matching filter (engine NULL: both); the report in g_report. */
static int run(const char *dir, const char *engine, const char *filter, int *passed, int *failed)
{
    free(g_report);
    g_report = NULL;
    FILE *f = open_memstream(&g_report, &g_report_n);
    assert_non_null(f);
    conform_options o = { engine, filter, 0, f };
    int rc = conform_run(dir, &o, passed, failed);
    fclose(f);
    return rc;
}

/* Does the report have the line "FAIL <id> ..." (with need in it, if not NULL)? */
static int failed_line(const char *id, const char *need)
{
    char head[160];
    snprintf(head, sizeof head, "FAIL %s ", id);
    for (const char *p = g_report; p && (p = strstr(p, head)); p++) {
        if (p != g_report && p[-1] != '\n') continue;
        const char *end = strchr(p, '\n');
        if (!need) return 1;
        const char *q = strstr(p, need);
        if (q && (!end || q < end)) return 1;
    }
    return 0;
}

static void flip_byte(const char *path, long off)
{
    FILE *f = fopen(path, "r+b");
    assert_non_null(f);
    assert_int_equal(fseek(f, off, SEEK_SET), 0);
    int c = fgetc(f);
    assert_true(c != EOF);
    assert_int_equal(fseek(f, off, SEEK_SET), 0);
    assert_int_equal(fputc(c ^ 0x01, f), c ^ 0x01);
    assert_int_equal(fclose(f), 0);
}

/* Every distinct file, one byte changed: the first vector listing it fails by
 * name, naming the file; restored, every 25th passes again. */
static void every_file_byte_changed(void **state)
{
    (void)state;
    int files = 0, rechecked = 0;
    for (int i = 0; i < g_man.n; i++) {
        const conform_vector *v = &g_man.v[i];
        for (int k = 0; k < v->n_in + v->n_out; k++) {
            const conform_file *cf = k < v->n_in ? &v->in[k] : &v->out[k - v->n_in];
            /* first occurrence of this path in the manifest: v is its first user */
            int seen = 0;
            for (int j = 0; j <= i && !seen; j++) {
                const conform_vector *u = &g_man.v[j];
                for (int q = 0; q < u->n_in + u->n_out && !seen; q++) {
                    if (j == i && q >= k) break;
                    const conform_file *uf = q < u->n_in ? &u->in[q] : &u->out[q - u->n_in];
                    seen = strcmp(uf->path, cf->path) == 0;
                }
            }
            if (seen) continue;
            char path[600];
            snprintf(path, sizeof path, "%s/%s", g_copy, cf->path);
            FILE *f = fopen(path, "rb");
            assert_non_null(f);
            fseek(f, 0, SEEK_END);
            const long size = ftell(f);
            fclose(f);
            assert_true(size > 0);
            /* an offset that walks over headers and data: Knuth's multiplicative hash of the index */
            const long off = (long)(((uint64_t)files * 2654435761u) % (uint64_t)size);
            flip_byte(path, off);
            int p, fl;
            assert_int_equal(run(g_copy, v->engine, v->id, &p, &fl), 0);
            char need[300];
            snprintf(need, sizeof need, "SHA-256 of %s differs", cf->path);
            if (fl < 1 || !failed_line(v->id, need))
                fail_msg("%s (byte %ld): vector %s not failed by name: %.300s", cf->path, off, v->id, g_report);
            flip_byte(path, off); /* restored */
            if (files % 25 == 0) {
                assert_int_equal(run(g_copy, v->engine, v->id, &p, &fl), 0);
                if (failed_line(v->id, NULL)) fail_msg("%s restored: %s still fails: %.300s", cf->path, v->id, g_report);
                rechecked++;
            }
            files++;
        }
    }
    print_message("%d files, one byte changed in each: each failed its first vector by name (%d rechecked after "
                  "restoring)\n",
                  files, rechecked);
    assert_true(files >= 700);
}

/* ---- one changed constant per float kernel of the runner's table ---- */

/* conv1d whose accumulation starts from 1.0002 * bias + ... : the output times 1.0002 */
static void conv1d_p(float *out, const float *inp, const float *weight, const float *bias, int Cin, int B, int T,
                     int Cout, int K, int stride, int pad, int dilation, float *scratch)
{
    conv1d(out, inp, weight, bias, Cin, B, T, Cout, K, stride, pad, dilation, scratch);
    const int To = conv1d_out_len(T, K, stride, pad, dilation);
    for (size_t i = 0; i < (size_t)Cout * B * To; i++) out[i] *= 1.0002f;
}
static void linear_p(float *out, const float *inp, const float *weight, const float *bias, int N, int Din,
                     int Dout)
{
    linear(out, inp, weight, bias, N, Din, Dout);
    for (size_t i = 0; i < (size_t)N * Dout; i++) out[i] *= 1.0002f;
}
/* eps 1e-5 -> 1e-2 (1e-3 is within layernorm_n1's tolerance: its variance ~9 and offset 5) */
static void layernorm_p(float *out, const float *inp, const float *gamma, const float *beta, int N, int D,
                        float eps)
{
    (void)eps;
    layernorm(out, inp, gamma, beta, N, D, 1e-2f);
}
/* the 1 of 1 / (1 + exp(-x)) becomes 1.0002 */
static void sigmoid_p(float *out, const float *inp, size_t n)
{
    for (size_t i = 0; i < n; i++) out[i] = 1.0f / (1.0002f + expf(-inp[i]));
}
static void silu_p(float *out, const float *inp, size_t n)
{
    for (size_t i = 0; i < n; i++) out[i] = inp[i] / (1.0002f + expf(-inp[i]));
}
static void swiglu_p(float *out, const float *inp, int N, int H)
{
    for (int r = 0; r < N; r++)
        for (int i = 0; i < H; i++) {
            const float a = inp[(size_t)r * 2 * H + i], g = inp[(size_t)r * 2 * H + H + i];
            out[(size_t)r * H + i] = a * (g / (1.0002f + expf(-g)));
        }
}

static void every_float_kernel_perturbed(void **state)
{
    (void)state;
    static const char *const stages[] = { "conv1d", "linear", "layernorm", "sigmoid", "silu", "swiglu" };
    int p, f;
    assert_int_equal(run("vectors", "float", "float.kernel.", &p, &f), 0);
    assert_int_equal(f, 0);
    const int total = p;
    for (int s = 0; s < 6; s++) {
        conform_kernels_reset();
        switch (s) {
        case 0: conform_kernels.conv1d = conv1d_p; break;
        case 1: conform_kernels.linear = linear_p; break;
        case 2: conform_kernels.layernorm = layernorm_p; break;
        case 3: conform_kernels.sigmoid = sigmoid_p; break;
        case 4: conform_kernels.silu = silu_p; break;
        default: conform_kernels.swiglu = swiglu_p; break;
        }
        assert_int_equal(run("vectors", "float", "float.kernel.", &p, &f), 0);
        conform_kernels_reset();
        int mine_n = 0, mine_failed = 0;
        for (int i = 0; i < g_man.n; i++) {
            const conform_vector *v = &g_man.v[i];
            if (strncmp(v->id, "float.kernel.", 13)) continue;
            const int mine = strcmp(v->stage, stages[s]) == 0, fails = failed_line(v->id, NULL);
            mine_n += mine;
            mine_failed += mine && fails;
            /* every vector of this kernel fails, no vector of another kernel does */
            if (!mine && fails) fail_msg("%s perturbed: %s (stage %s) failed too", stages[s], v->id, v->stage);
            if (mine && !fails) fail_msg("%s perturbed: %s passed", stages[s], v->id);
        }
        print_message("%-9s one constant changed: %d of its %d vectors fail by name, the other %d pass\n",
                      stages[s], mine_failed, mine_n, total - mine_n);
        assert_true(mine_failed >= 1);
        assert_int_equal(f, mine_failed);
        assert_int_equal(p + f, total);
    }
    assert_int_equal(run("vectors", "float", "float.kernel.", &p, &f), 0);
    assert_int_equal(f, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(every_file_byte_changed),
        cmocka_unit_test(every_float_kernel_perturbed),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
