/* fuzz_manifest.c — libFuzzer target for conform_manifest_parse (conform/conform.c, parser only).
 * Properties checked beyond "no crash, no leak, no UB" (ASan/UBSan):
 *  - a rejection records a message naming the input, and leaves no vectors;
 *  - an accepted manifest has at least one output per vector, relative paths
 *    without "..", finite non-negative tolerances and unique ids.
 * fuzz-sources: ref/io/util.c */
#define CONFORM_PARSER_ONLY
#include "../../conform/conform.c"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    conform_manifest m;
    mola_clear_error();
    if (conform_manifest_parse(&m, (const char *)data, size, "fuzz.tsv") != 0) {
        if (!strstr(mola_last_error(), "fuzz.tsv")) abort();
        if (m.v || m.n) abort();
        return 0;
    }
    for (int i = 0; i < m.n; i++) {
        const conform_vector *v = &m.v[i];
        if (v->n_out < 1 || v->n_out > CONFORM_MAX_FILES || v->n_in > CONFORM_MAX_FILES) abort();
        if (!(v->atol >= 0) || !(v->rtol >= 0) || !isfinite(v->atol) || !isfinite(v->rtol)) abort();
        for (int k = 0; k < v->n_in + v->n_out; k++) {
            const char *p = k < v->n_in ? v->in[k].path : v->out[k - v->n_in].path;
            const size_t n = strlen(p);
            if (p[0] == '/' || strncmp(p, "../", 3) == 0 || strcmp(p, "..") == 0 || strstr(p, "/../") ||
                (n >= 3 && strcmp(p + n - 3, "/..") == 0))
                abort();
        }
        for (int j = 0; j < i; j++)
            if (strcmp(m.v[j].id, v->id) == 0) abort();
    }
    conform_manifest_free(&m);
    return 0;
}
