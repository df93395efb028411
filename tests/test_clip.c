/* test_clip.c — CLIP's text side in C (ref/text/clip.h; doc/text.md, "CLIP text encoder"):
 *  - the tokenizer equals tools/clip_torch.py's reimplementation of
 *    clip.tokenize (real merges) on every caption of vectors/ref/clip/;
 *  - the small random text encoder equals the PyTorch mirror (<= 1e-4) and
 *    its tokenizer (the first 486 merges);
 *  - the causal attention and QuickGELU kernels equal their naive twins, the
 *    rows-from-q0 form equals the rows of the full one;
 *  - the cleaning steps on hand-checked cases (html.unescape, whitespace,
 *    final sigma);
 *  - malformed merges, files and random bytes are errors naming the input,
 *    never a crash (a random-bytes test of the tokenizer and of clip_parse). */
#include "testutil.h"

#include <dirent.h>

#include "text/clip.h"
#include "kernels/kernels.h"

#define V "vectors/ref/clip/"

static clip_tokenizer tok;     /* the real merges */
static uint8_t *tok_file;      /* tokenizer.safetensors */
static safetensors tok_st;

static int setup(void **state)
{
    (void)state;
    size_t n;
    if (mola_read_file(V "tokenizer.safetensors", (size_t)1 << 24, &tok_file, &n)) return -1;
    if (st_parse(&tok_st, tok_file, n, V "tokenizer.safetensors")) return -1;
    snprintf(tok_st.path, sizeof tok_st.path, "%s", V "tokenizer.safetensors");
    return clip_tokenizer_from_st(&tok, &tok_st);
}

static int teardown(void **state)
{
    (void)state;
    clip_tokenizer_free(&tok);
    st_close(&tok_st);
    free(tok_file);
    return 0;
}

/* The NUL-separated captions of a uint8 .npy: pointers into t's data. */
static int split_captions(tensor *t, const char *rel, const char **caps, int max)
{
    char path[256];
    snprintf(path, sizeof path, "vectors/%s", rel);
    if (npy_read(path, t)) fail_msg("%s", mola_last_error());
    assert_int_equal(t->dtype, NPY_U8);
    char *s = t->data;
    int n = 0;
    for (int64_t i = 0, start = 0; i < t->size; i++)
        if (s[i] == 0) {
            assert_true(n < max);
            caps[n++] = s + start;
            start = i + 1;
        }
    return n;
}

static const int32_t *load_i32(const char *rel, tensor *t, int rows, int cols)
{
    char path[256];
    snprintf(path, sizeof path, "vectors/%s", rel);
    if (npy_read(path, t)) fail_msg("%s", mola_last_error());
    assert_int_equal(t->dtype, NPY_I32);
    assert_int_equal(t->ndim, 2);
    assert_int_equal(t->shape[0], rows);
    assert_int_equal(t->shape[1], cols);
    return t->data;
}

static void tokenizer_matches_python(void **state)
{
    (void)state;
    static const char *caps[1024];
    tensor tc = { 0 }, tt = { 0 };
    const int n = split_captions(&tc, "ref/clip/captions.npy", caps, 1024);
    assert_true(n >= 300);
    const int32_t *want = load_i32("ref/clip/tokens.npy", &tt, n, 77);
    int cut = 0, nonascii = 0;
    for (int i = 0; i < n; i++) {
        int32_t ids[77];
        int k = clip_tokenize(&tok, ids, 77, caps[i], strlen(caps[i]), "caption");
        if (k < 0) fail_msg("caption %d: %s", i, mola_last_error());
        cut += k > 75;
        for (const char *p = caps[i]; *p; p++) nonascii += (unsigned char)*p >= 0x80;
        for (int j = 0; j < 77; j++)
            if (ids[j] != want[i * 77 + j])
                fail_msg("caption %d \"%.60s\": token %d is %d, python says %d", i, caps[i], j, (int)ids[j],
                         (int)want[i * 77 + j]);
    }
    assert_true(cut >= 5);    /* captions past 77 tokens are in the set */
    assert_true(nonascii > 0);
    print_message("%d captions equal (%d cut at 77 tokens)\n", n, cut);
    tensor_free(&tc), tensor_free(&tt);
}

static void framing(void **state)
{
    (void)state;
    int32_t ids[77];
    assert_int_equal(clip_tokenize(&tok, ids, 77, "", 0, "t"), 0);
    assert_int_equal(ids[0], 49406);
    assert_int_equal(ids[1], 49407);
    assert_int_equal(ids[2], 0);
    assert_int_equal(tok.sot, 49406);
    assert_int_equal(tok.n_merges, 48894);
    /* "x": one byte symbol with </w>: id 256 + its bytes_to_unicode position ('x' = 120 - 33) */
    assert_int_equal(clip_tokenize(&tok, ids, 77, "x", 1, "t"), 1);
    assert_int_equal(ids[1], 256 + 120 - 33);
    /* a tiny context: [sot, eot] whatever the caption */
    int32_t two[2];
    assert_true(clip_tokenize(&tok, two, 2, "a person walks", 14, "t") >= 1);
    assert_int_equal(two[0], 49406);
    assert_int_equal(two[1], 49407);
    /* refused: invalid UTF-8 (overlong, surrogate, cut), too long */
    const char *bad[] = { "\xc0\xaf", "\xed\xa0\x80", "abc\xe2\x82", "\xff", "\xf4\x90\x80\x80" };
    for (int i = 0; i < 5; i++) {
        assert_int_equal(clip_tokenize(&tok, ids, 77, bad[i], strlen(bad[i]), "--text"), -1);
        assert_non_null(strstr(mola_last_error(), "--text: not valid UTF-8"));
    }
    char *big = malloc(CLIP_MAX_TEXT_BYTES + 2);
    memset(big, 'a', CLIP_MAX_TEXT_BYTES + 1);
    assert_int_equal(clip_tokenize(&tok, ids, 77, big, CLIP_MAX_TEXT_BYTES + 1, "--text"), -1);
    free(big);
}

/* Decode ASCII-with-\u-escapes test strings into code points. */
static size_t cps(uint32_t *out, const char *s)
{
    size_t n = 0;
    while (*s) {
        if (s[0] == '\\' && s[1] == 'u') {
            out[n++] = (uint32_t)strtoul((char[]){ s[2], s[3], s[4], s[5], 0 }, NULL, 16);
            s += 6;
        } else {
            out[n++] = (unsigned char)*s++;
        }
    }
    return n;
}

static void expect_step(size_t (*fn)(uint32_t *, const uint32_t *, size_t), const char *in, const char *want)
{
    uint32_t a[256], b[512], w[256];
    size_t n = cps(a, in), nw = cps(w, want);
    size_t m = fn(b, a, n);
    if (m != nw || memcmp(b, w, m * sizeof *b)) fail_msg("\"%s\": got %zu code points, want \"%s\"", in, m, want);
}

/* Cases checked by hand against Python 3.11's html.unescape, str.strip / regex \s and str.lower. */
static void cleaning_steps(void **state)
{
    (void)state;
    expect_step(clip_unescape, "&amp;amp; &lt;&gt", "&amp; <>");
    expect_step(clip_unescape, "&notit; &ampx &am &;", "\\u00acit; &x &am &;");
    expect_step(clip_unescape, "&#0;&#13;&#150;&#x110000;&#55296;&#1;|", "\\ufffd\r\\u2013\\ufffd\\ufffd|");
    expect_step(clip_unescape, "&#x41&#X42;&#65 &#x; &#;", "ABA &#x; &#;");
    expect_step(clip_unescape, "&NotNestedGreaterGreater;", "\\u2aa2\\u0338");
    expect_step(clip_strip_ws, " \\u001c a \t\n b\\u001cc \\u3000", "a b\\u001cc");
    expect_step(clip_lower, "A\\u03a3 \\u03a3A A\\u03a3.B \\u03a3", "a\\u03c2 \\u03c3a a\\u03c3.b \\u03c3");
    expect_step(clip_lower, "\\u0130X\\u212a", "i\\u0307xk");
    expect_step(clip_lower, "A'\\u03a3", "a'\\u03c2");
}

static void merges_refused(void **state)
{
    (void)state;
    clip_tokenizer t;
    struct {
        const char *text, *needle;
    } cases[] = {
        { "t h\nth e</w>\n", "" },              /* fine */
        { "t h\nthe\n", "line 2 is not two symbols" },
        { "t h\nq zz\n", "line 2 uses a symbol" },
        { "t h\nt h\n", "line 2 repeats" },
        { "t  h\n", "line 1 is not two" },
        { "\n", "line 1 is not two" },
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
        const int rc = clip_tokenizer_init(&t, (const uint8_t *)cases[i].text, strlen(cases[i].text), "m.txt");
        if (!cases[i].needle[0]) {
            assert_int_equal(rc, 0);
            assert_int_equal(t.n_merges, 2);
            int32_t ids[8];
            assert_int_equal(clip_tokenize(&t, ids, 8, "the", 3, "t"), 1);
            assert_int_equal(ids[1], 513); /* "th" + "e</w>" is merge 1 */
            clip_tokenizer_free(&t);
            continue;
        }
        assert_int_equal(rc, -1);
        if (!strstr(mola_last_error(), cases[i].needle) || !strstr(mola_last_error(), "m.txt"))
            fail_msg("case %zu: %s", i, mola_last_error());
    }
}

static void kernels_causal(void **state)
{
    (void)state;
    enum { N = 9, D = 16, H = 4 };
    float qkv[N * 3 * D], a[N * D], b[N * D], c[N * D], s[N * N];
    uint64_t r = 7;
    for (int i = 0; i < N * 3 * D; i++) {
        r = r * 6364136223846793005ULL + 1442695040888963407ULL;
        qkv[i] = (float)((double)(r >> 40) / (1 << 24) * 4 - 2);
    }
    attention_causal_naive(a, qkv, N, D, H, 0, s);
    attention_causal(b, qkv, N, D, H, 0, s);
    assert_close(b, a, N * D, 1e-6);
    attention_causal(c, qkv, N, D, H, 6, s); /* rows 6..8 */
    assert_close(c, a + 6 * D, 3 * D, 1e-6);
    /* row 0 attends only to itself: its output is its value */
    for (int d = 0; d < D; d++) assert_float_equal(a[d], qkv[2 * D + d], 1e-6);
    float g1[N * D], g2[N * D];
    quick_gelu_naive(g1, qkv, N * D);
    quick_gelu(g2, qkv, N * D);
    assert_close(g2, g1, N * D, 1e-6);
    assert_float_equal(g1[0], qkv[0] / (1 + expf(-1.702f * qkv[0])), 1e-6);
}

static void small_model_matches_torch(void **state)
{
    (void)state;
    clip_model m;
    if (clip_load(&m, V "small.safetensors")) fail_msg("%s", mola_last_error());
    assert_int_equal(m.cfg.vocab, 1000);
    static const char *caps[16];
    tensor tc = { 0 }, tt = { 0 }, te = { 0 };
    const int n = split_captions(&tc, "ref/clip/small_captions.npy", caps, 16);
    const int32_t *want = load_i32("ref/clip/small_tokens.npy", &tt, n, 77);
    const float *emb = tu_load("ref/clip/small_emb.npy", &te);
    for (int i = 0; i < n; i++) {
        float out[128];
        int32_t ids[77];
        if (clip_encode_text(&m, out, ids, caps[i], "--text")) fail_msg("%s", mola_last_error());
        assert_memory_equal(ids, want + i * 77, sizeof ids);
        assert_close(out, emb + i * 128, 128, 1e-4);
    }
    /* the ids of a caption with a literal <|endoftext|>: the first largest id is the row */
    float o1[128], o2[128], *s = malloc(clip_encode_buffer_size(&m.cfg, 77) * sizeof *s);
    int32_t ids[77] = { 998, 5, 999, 7, 999 }, ids2[77] = { 998, 5, 999, 8, 3, 4 };
    assert_int_equal(clip_encode_tokens(&m, o1, ids, s), 0);
    assert_int_equal(clip_encode_tokens(&m, o2, ids2, s), 0);
    assert_memory_equal(o1, o2, sizeof o1); /* positions after the row do not matter */
    ids[3] = 1000;
    assert_int_equal(clip_encode_tokens(&m, o1, ids, s), -1);
    assert_non_null(strstr(mola_last_error(), "outside [0, 1000)"));
    assert_int_equal(clip_encode_text(&m, o1, NULL, " &nbsp; \t", "--text"), -1);
    assert_non_null(strstr(mola_last_error(), "--text: blank caption"));
    free(s);
    tensor_free(&tc), tensor_free(&tt), tensor_free(&te);
    clip_free(&m);
}

/* A copy of small.safetensors with one tensor left out, reshaped, or one added, or metadata changed. */
static int rewrite(const char *out, const char *skip, const char *reshape, const char *extra, const char *cfg)
{
    safetensors st;
    if (st_open(&st, V "small.safetensors")) return -1;
    st_writer *w = st_writer_new();
    for (int i = 0; i < st.n; i++) {
        const st_tensor *t = &st.tensors[i];
        if (skip && !strcmp(t->name, skip)) continue;
        int64_t shape[8];
        memcpy(shape, t->shape, sizeof shape);
        int nd = t->ndim;
        if (reshape && !strcmp(t->name, reshape)) shape[0] = 1, shape[1] = t->size, nd = 2;
        st_writer_add(w, t->name, t->dtype, nd, shape, t->data);
    }
    if (extra) {
        float z = 0;
        int64_t one = 1;
        st_writer_add(w, extra, NPY_F32, 1, &one, &z);
    }
    for (int i = 0; i < st.n_meta; i++)
        st_writer_meta(w, st.meta_keys[i], cfg && !strcmp(st.meta_keys[i], "clip_config") ? cfg : st.meta_values[i]);
    int rc = st_writer_save(w, out);
    st_writer_free(w);
    st_close(&st);
    return rc;
}

static void files_refused(void **state)
{
    (void)state;
    const char *p = "/tmp/mola_test_clip.safetensors";
    struct {
        const char *skip, *reshape, *extra, *cfg, *needle;
    } cases[] = {
        { "transformer.resblocks.1.mlp.c_fc.bias", NULL, NULL, NULL, "missing tensor transformer.resblocks.1.mlp.c_fc.bias" },
        { NULL, "text_projection", NULL, NULL, "tensor text_projection is not float32 of shape (32, 128)" },
        { NULL, NULL, "visual.proj", NULL, "unexpected tensor visual.proj" },
        { NULL, NULL, "transformer.resblocks.2.ln_1.weight", NULL, "unexpected tensor transformer.resblocks.2" },
        { "tokenizer.bpe_merges", NULL, NULL, NULL, "missing tensor tokenizer.bpe_merges" },
        { NULL, NULL, NULL, "{\"vocab_size\":1001,\"context_length\":77,\"width\":32,\"heads\":4,\"layers\":2,\"embed_dim\":128}",
          "vocab_size 1001" },
        { NULL, NULL, NULL, "{\"vocab_size\":1000,\"context_length\":77,\"width\":32,\"heads\":3,\"layers\":2,\"embed_dim\":128}",
          "not a multiple of heads" },
        { NULL, NULL, NULL, "{\"vocab_size\":1000}", "context_length" },
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
        clip_model m;
        assert_int_equal(rewrite(p, cases[i].skip, cases[i].reshape, cases[i].extra, cases[i].cfg), 0);
        assert_int_equal(clip_load(&m, p), -1);
        if (!strstr(mola_last_error(), cases[i].needle) || !strstr(mola_last_error(), p))
            fail_msg("case %zu: %s", i, mola_last_error());
    }
    clip_model m;
    assert_int_equal(clip_load(&m, "vectors/ref/small/model.safetensors"), -1);
    assert_non_null(strstr(mola_last_error(), "not a CLIP text file"));
    assert_int_equal(clip_load(&m, "/nonexistent/clip.safetensors"), -1);
    assert_non_null(strstr(mola_last_error(), "/nonexistent/clip.safetensors"));
    remove(p);
}

static uint64_t rng_next(uint64_t *s)
{
    *s += 0x9E3779B97F4A7C15ULL;
    uint64_t z = *s;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* Random bytes into the tokenizer: an error naming the input, or ids that are framed and in range. */
static void random_bytes_tokenizer(void **state)
{
    (void)state;
    static const char *const alphabet[] = { "a", "b", " ", "&", "#", ";", "x", "1", "'", "s", "S", "<|", ">", "\t",
                                            "\xc3\xa9", "\xce\xa3", "\xc5\xbf", "\xe2\x80\x99", "endoftext", "amp",
                                            "\xcc\x81", "\xe4\xba\xba", "\xf0\x9f\x98\x80", "lt;" };
    enum { NA = sizeof alphabet / sizeof *alphabet };
    uint64_t s = 22;
    int ok = 0;
    for (int it = 0; it < 3000; it++) {
        char buf[1200];
        const int want = (int)(rng_next(&s) % 200);
        int n = 0;
        for (int i = 0; i < want; i++) { /* a third raw bytes, the rest pieces of captions */
            uint64_t r = rng_next(&s);
            const char *piece = alphabet[r % NA];
            if (it % 3 == 0) buf[n++] = (char)(r >> 8);
            else memcpy(buf + n, piece, strlen(piece)), n += (int)strlen(piece);
        }
        int32_t ids[77];
        mola_clear_error();
        const int k = clip_tokenize(&tok, ids, 77, buf, (size_t)n, "random");
        if (k < 0) {
            assert_non_null(strstr(mola_last_error(), "random"));
            continue;
        }
        ok++;
        assert_int_equal(ids[0], tok.sot);
        const int kept = k < 75 ? k : 75;
        assert_int_equal(ids[1 + kept], tok.eot);
        for (int j = 1; j <= kept; j++) assert_true(ids[j] >= 0 && ids[j] <= tok.eot);
        for (int j = 2 + kept; j < 77; j++) assert_int_equal(ids[j], 0);
    }
    assert_true(ok > 1000);
}

/* Random damage to small.safetensors: clip_parse refuses with the name, or loads a model that encodes. */
static void random_bytes_file(void **state)
{
    (void)state;
    uint8_t *file;
    size_t n;
    if (mola_read_file(V "small.safetensors", (size_t)1 << 24, &file, &n)) fail_msg("%s", mola_last_error());
    uint8_t *buf = malloc(n);
    const uint64_t hlen = file[0] | (uint64_t)file[1] << 8 | (uint64_t)file[2] << 16;
    uint64_t s = 5;
    int refused = 0;
    for (int it = 0; it < 300; it++) {
        memcpy(buf, file, n);
        size_t len = n;
        const int flips = 1 + (int)(rng_next(&s) % 4);
        for (int f = 0; f < flips; f++) {
            /* mostly the header (where the structure is), sometimes anywhere */
            const size_t at = (rng_next(&s) % 4) ? 8 + rng_next(&s) % hlen : rng_next(&s) % n;
            buf[at] = (uint8_t)rng_next(&s);
        }
        if (it % 10 == 0) len = rng_next(&s) % n;
        clip_model m;
        mola_clear_error();
        if (clip_parse(&m, buf, len, "damaged.safetensors")) {
            assert_non_null(strstr(mola_last_error(), "damaged.safetensors"));
            refused++;
            continue;
        }
        float out[128];
        (void)clip_encode_text(&m, out, NULL, "a person walks", "--text"); /* may be refused: never crash */
        clip_free(&m);
    }
    assert_true(refused > 100);
    free(buf);
    free(file);
}

/* Replay tests/fuzz/regress/clip_tokenizer-* (first byte even: a caption with
 * the real merges; odd: a merges text) and clip_file-* (a CLIP file). */
static void fuzz_regressions(void **state)
{
    (void)state;
    DIR *d = opendir("tests/fuzz/regress");
    if (!d) skip();
    struct dirent *e;
    int count = 0;
    while ((e = readdir(d))) {
        const int is_tok = !strncmp(e->d_name, "clip_tokenizer-", 15), is_file = !strncmp(e->d_name, "clip_file-", 10);
        if (!is_tok && !is_file) continue;
        char path[512];
        snprintf(path, sizeof path, "tests/fuzz/regress/%s", e->d_name);
        uint8_t *b;
        size_t n;
        if (mola_read_file(path, (size_t)1 << 24, &b, &n)) fail_msg("%s", mola_last_error());
        int32_t ids[77];
        mola_clear_error();
        if (is_tok && n && !(b[0] & 1)) {
            if (clip_tokenize(&tok, ids, 77, (const char *)b + 1, n - 1, path) < 0)
                assert_non_null(strstr(mola_last_error(), path));
        } else if (is_tok && n) {
            clip_tokenizer t;
            if (clip_tokenizer_init(&t, b + 1, n - 1, path) == 0) clip_tokenizer_free(&t);
            else assert_non_null(strstr(mola_last_error(), path));
        } else if (is_file) {
            clip_model m;
            if (clip_parse(&m, b, n, path) == 0) clip_free(&m);
            else assert_non_null(strstr(mola_last_error(), path));
        }
        free(b);
        count++;
    }
    closedir(d);
    print_message("replayed %d CLIP fuzz regression inputs\n", count);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(tokenizer_matches_python), cmocka_unit_test(framing),
        cmocka_unit_test(cleaning_steps),           cmocka_unit_test(merges_refused),
        cmocka_unit_test(kernels_causal),           cmocka_unit_test(small_model_matches_torch),
        cmocka_unit_test(files_refused),            cmocka_unit_test(random_bytes_tokenizer),
        cmocka_unit_test(random_bytes_file),        cmocka_unit_test(fuzz_regressions),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
