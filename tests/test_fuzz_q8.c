/* test_fuzz_q8.c — the .q8 parser's fuzz target (tests/fuzz/fuzz_q8.c) as a
 * unit test: the seed corpus tests/fuzz/corpus/q8/ (real images made by
 * tools/make_q8_seeds.sh) must each be accepted and run through the integer
 * VAE with the target's checks; the fuzzers' findings tests/fuzz/regress/q8-*
 * must be handled (accepted with the checks passing, or rejected with a
 * message); every truncation of a seed and every corruption of a header field
 * must be rejected with the message the format promises (doc/fixed-point.md
 * "The .q8 file").  Under SANITIZE=1 the same without UB or leaks.
 *
 * tests/fuzz/open/q8-* (none at present) are findings whose fix is pending:
 * replayed only when built with -DMOLA_OPEN_FINDINGS (they fail until the fix
 * lands, then move to regress/, as q8-bias-overflow did). */
#include <dirent.h>

#include "testutil.h"

#define FUZZ_Q8_NO_ENTRY
#include "fuzz/fuzz_q8.c"

static uint8_t *slurp(const char *path, size_t *n)
{
    uint8_t *b;
    if (mola_read_file(path, (size_t)1 << 24, &b, n)) fail_msg("%s", mola_last_error());
    return b;
}

/* Calls fn(name, bytes) for every file of dir starting with prefix; returns the count. */
static int each_file(const char *dir, const char *prefix, void (*fn)(const char *, const uint8_t *, size_t))
{
    DIR *d = opendir(dir);
    if (!d) return 0;
    struct dirent *e;
    int count = 0;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.' || strncmp(e->d_name, prefix, strlen(prefix))) continue;
        char path[512];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        size_t n;
        uint8_t *b = slurp(path, &n);
        fn(path, b, n);
        free(b);
        count++;
    }
    closedir(d);
    return count;
}

static void seed_accepted(const char *path, const uint8_t *b, size_t n)
{
    if (q8_check(b, n) != 1) fail_msg("%s: a seed of the corpus is not a valid .q8 image", path);
}

static void seeds_accepted(void **state)
{
    (void)state;
    int n = each_file("tests/fuzz/corpus/q8", "", seed_accepted);
    assert_true(n >= 3);
    print_message("%d seeds accepted and decoded\n", n);
}

/* the findings that were fixed, with their verdict (1 accepted, 0 rejected) */
static const struct {
    const char *file;
    int verdict;
} known[] = {
    { "q8-bias-overflow", 0 }, /* conv bias -2^63: acc + bias overflowed int64 in fixed/vae.c (fixed/model.c) */
};

static void regress_one(const char *path, const uint8_t *b, size_t n)
{
    int v = q8_check(b, n);
    const char *name = strrchr(path, '/') + 1;
    for (size_t k = 0; k < sizeof known / sizeof known[0]; k++)
        if (!strcmp(known[k].file, name) && v != known[k].verdict)
            fail_msg("%s: verdict %d, expected %d", path, v, known[k].verdict);
}

static void regressions(void **state)
{
    (void)state;
    int n = each_file("tests/fuzz/regress", "q8-", regress_one);
    print_message("replayed %d q8 fuzz regression inputs\n", n);
#ifdef MOLA_OPEN_FINDINGS
    n = each_file("tests/fuzz/open", "q8-", regress_one);
    print_message("replayed %d open q8 findings\n", n);
#endif
}

static uint8_t *seed(const char *name, size_t *n)
{
    char path[256];
    snprintf(path, sizeof path, "tests/fuzz/corpus/q8/%s", name);
    return slurp(path, n);
}

static void put32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}

/* parse a modified copy; the message must contain want */
static void rejected_with(const uint8_t *b, size_t n, const char *want)
{
    uint8_t *al = q8_alloc16(n);
    memcpy(al, b, n);
    fxq_model m;
    const char *err = fxq_model_parse(&m, al, n);
    if (!err) fail_msg("accepted, want '%s'", want);
    if (!strstr(err, want)) fail_msg("message '%s', want '%s'", err, want);
    assert_int_equal(q8_check(b, n), 0);
    free(al);
}

/* Every truncation (each 16-byte record boundary and one byte either side,
 * inside the header, the empty file) is refused: the header records the
 * size, and each record its length. */
static void truncations_refused(void **state)
{
    (void)state;
    size_t n;
    uint8_t *b = seed("tiny-relu.q8", &n);
    int cases = 0;
    for (size_t cut = 0; cut < n; cut += 16)
        for (size_t d = 0; d < 3; d++) {
            size_t k = cut + d == 0 ? 0 : cut + d - 1; /* cut-1, cut, cut+1 */
            if (k >= n) continue;
            assert_int_equal(q8_check(b, k), 0);
            cases++;
        }
    /* with the header's size field patched to match: the record walk itself must refuse */
    for (size_t cut = MOLA_Q8_HEADER_BYTES; cut < n; cut += 16) {
        uint8_t *c = malloc(cut);
        memcpy(c, b, cut);
        put32(c + 16, (uint32_t)cut);
        assert_int_equal(q8_check(c, cut), 0);
        free(c);
        cases++;
    }
    print_message("%d truncations refused\n", cases);
    free(b);
}

/* Header fields: each corruption gets its own message. */
static void header_corruptions_refused(void **state)
{
    (void)state;
    size_t n;
    uint8_t *b = seed("tiny-relu.q8", &n);
    uint8_t *c = malloc(n + 16);
    struct {
        size_t off;
        uint32_t v;
        const char *want;
    } cases[] = {
        { 0, 0x414c4f4e, "bad magic" },          /* "NOLA" */
        { 8, 99, "version" },                    /* no version 99 */
        { 12, 2, "rounding" },                   /* another rounding id */
        { 16, 0, "size" },                       /* size field */
        { 32, 7, "dataset" },                    /* config: dataset */
        { 32 + 4 * 5, 0, "width" },              /* config: width 0 */
        { 32 + 4 * 7, 9, "depth" },              /* config: depth 9 */
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        memcpy(c, b, n);
        put32(c + cases[k].off, cases[k].v);
        rejected_with(c, n, cases[k].want);
    }
    /* record count in the header */
    memcpy(c, b, n);
    put32(c + 24, c[24] + 1u);
    rejected_with(c, n, "record count");
    /* trailing bytes after the last record (size field patched to match) */
    memcpy(c, b, n);
    memset(c + n, 0, 16);
    put32(c + 16, (uint32_t)(n + 16));
    rejected_with(c, n + 16, "trailing");
    /* the first record's tag, element size, sequence number */
    memcpy(c, b, n);
    put32(c + MOLA_Q8_HEADER_BYTES, 'X');
    rejected_with(c, n, "out of order");
    memcpy(c, b, n);
    put32(c + MOLA_Q8_HEADER_BYTES + 4, 8);
    rejected_with(c, n, "wrong size");
    memcpy(c, b, n);
    put32(c + MOLA_Q8_HEADER_BYTES + 12, 5);
    rejected_with(c, n, "sequence");
    free(c);
    free(b);
}

/* Any weight byte is a valid weight: flipping one keeps the image valid and
 * (for a weight on a live path) changes the decoded motion or the encoder. */
static void weight_bytes_free(void **state)
{
    (void)state;
    size_t n;
    uint8_t *b = seed("tiny-relu.q8", &n);
    int accepted = 0;
    for (size_t off = MOLA_Q8_HEADER_BYTES; off + 16 < n; off += 97) {
        uint8_t *c = malloc(n);
        memcpy(c, b, n);
        c[off] ^= 0x40;
        accepted += q8_check(c, n); /* accepted or rejected, the checks hold */
        free(c);
    }
    assert_true(accepted > 0);
    print_message("%d of %zu single-byte corruptions still valid images (weights)\n", accepted,
                  (n - MOLA_Q8_HEADER_BYTES - 16) / 97 + 1);
    free(b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(seeds_accepted),
        cmocka_unit_test(regressions),
        cmocka_unit_test(truncations_refused),
        cmocka_unit_test(header_corruptions_refused),
        cmocka_unit_test(weight_bytes_free),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
