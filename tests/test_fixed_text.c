/* test_fixed_text.c — the integer text encoder (fixed/textenc.c, fixed/kernels_gru.c;
 * doc/fixed-point.md "The integer text encoder"):
 *  - gru_step_s16 (the dispatcher: linear_s16's fast variant) gives exactly the integers
 *    of gru_step_s16_ref on drawn states, pre-activations and weights, the extremes
 *    included; the gates against their float definitions (sigmoid, tanh) within 2^-13;
 *  - the bundled float model quantised with its text encoder: the integer embedding
 *    of captions against the float encoder's, SQNR >= 35 dB each; the same integers
 *    twice (arena filled with garbage in between); bad token sequences, a small
 *    arena, a model without the part refused;
 *  - the text part's CRC: one flipped byte in it refused ("part text: CRC mismatch");
 *    resealed, its sizes and vocabulary corrupted are refused by the parser. */
#include <math.h>

#include "testutil.h"

#include "../fixed/fixed_kernels.h"
#include "../fixed/model.h"
#include "data/dataset.h"
#include "infer/model.h"
#include "../quant/quantize.h"

#define FUZZ_Q8_NO_ENTRY
#include "fuzz/fuzz_q8.c"

static uint8_t *g_img;
static size_t g_n;
static mola_model g_m;

static int setup(void **state)
{
    (void)state;
    if (mola_model_load(&g_m, "models/mola-small.safetensors", 0)) return -1;
    /* the bundled .q8 holds the text part (tools/make_bundled_q8.sh) */
    fxq_model q;
    if (mola_q8_load("models/mola-small.q8", &q, &g_img)) return -1;
    g_n = q.file_bytes;
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    free(g_img);
    mola_model_free(&g_m);
    return 0;
}

static uint32_t lcg(uint32_t *s) { return *s = *s * 1664525u + 1013904223u; }

static void gru_twins(void **state)
{
    (void)state;
    enum { H = 40 };
    static int8_t w[3 * H * H];
    static int64_t b[3 * H];
    static int32_t mu[3 * H], sh[3 * H];
    int16_t h[H], gi[3 * H], o1[H], o2[H];
    uint8_t scratch[4096] __attribute__((aligned(16)));
    assert_true(gru_step_s16_buffer_size(H) <= sizeof scratch);
    uint32_t s = 7;
    int32_t sm, se, tm, te;
    mola_quantize_multiplier(1.4426950408889634 * 32.0, &sm, &se); /* 2^-11 log2(e) 2^16 */
    mola_quantize_multiplier(1.4426950408889634 * 64.0, &tm, &te);
    for (int rep = 0; rep < 200; rep++) {
        const int ext = rep % 10 == 0; /* the extremes: full-scale weights, states, pre-activations */
        for (int i = 0; i < 3 * H * H; i++) w[i] = ext ? (i & 1 ? 127 : -128) : (int8_t)(lcg(&s) >> 24);
        for (int o = 0; o < 3 * H; o++) {
            b[o] = (int64_t)(int32_t)lcg(&s) >> (ext ? 0 : 8);
            mu[o] = (int32_t)(0x40000000u | (lcg(&s) >> 2));
            sh[o] = -(int32_t)(lcg(&s) % 20) - 2;
            gi[o] = ext ? (o & 1 ? 32767 : -32768) : (int16_t)(lcg(&s) >> 16);
        }
        for (int i = 0; i < H; i++) h[i] = ext ? (i & 2 ? 32767 : -32768) : (int16_t)(lcg(&s) >> 16);
        const fx_gru_params p = { { w, b, mu, sh, -32768, 32767 }, sm, se, tm, te };
        gru_step_s16(o1, h, gi, &p, H, scratch);
        gru_step_s16_ref(o2, h, gi, &p, H, scratch);
        assert_memory_equal(o1, o2, sizeof o1);
    }
    /* the gates against their float definitions */
    for (int32_t x = -40000; x <= 40000; x += 37) {
        const double r = x / 2048.0;
        const double sg = fx_sigmoid_q15(x, sm, se) / 32768.0, th = fx_tanh_q15(x, tm, te) / 32768.0;
        if (fabs(sg - 1 / (1 + exp(-r))) > 1.0 / 8192 || fabs(th - tanh(r)) > 1.0 / 8192)
            fail_msg("x %d: sigmoid %.6f / %.6f, tanh %.6f / %.6f", x, sg, 1 / (1 + exp(-r)), th, tanh(r));
    }
}

static const char *captions[] = {
    "a person walks forward then turns left",
    "someone jumps twice",
    "A MAN WAVES HIS RIGHT HAND!!!",
    "the person zorbles the quux",  /* unknown words: unk */
    "a human walks forward and then walks backward and then turns around and jumps and waves and walks "
    "forward again slowly and sits down", /* longer than max_tokens */
};

static void embedding_sqnr(void **state)
{
    (void)state;
    uint8_t *b = aligned_alloc(16, (g_n + 15) / 16 * 16);
    memcpy(b, g_img, g_n);
    fxq_model q;
    assert_null(fxq_model_parse(&q, b, g_n));
    assert_true(q.parts & MOLA_Q8_PART_TEXT);
    const int D = q.cfg.dit_dim;
    float x[512];
    int32_t y[512], y2[512];
    for (size_t k = 0; k < sizeof captions / sizeof captions[0]; k++) {
        mola_quiet = 1;
        assert_int_equal(mola_text_encode(&g_m, x, captions[k]), 0);
        assert_int_equal(mola_q8_text_embed(&q, "m.q8", captions[k], y), 0);
        mola_quiet = 0;
        double sx = 0, se = 0;
        for (int i = 0; i < D; i++) {
            const double d = x[i] - y[i] / 65536.0;
            sx += (double)x[i] * x[i];
            se += d * d;
        }
        const double sqnr = 10 * log10(sx / (se + 1e-30));
        print_message("\"%.40s\": SQNR %.1f dB\n", captions[k], sqnr);
        assert_true(sqnr >= 35.0);
    }
    /* the same integers twice; bad inputs refused */
    const size_t asz = fxq_text_arena_size(&q);
    uint8_t *arena = aligned_alloc(16, (asz + 15) / 16 * 16 + 16);
    int32_t ids[22] = { 1, 5, 6, 7, 2 }, pos[22] = { 14, 1, 0, 3, 14 };
    assert_int_equal(fxq_text_encode(&q, y, ids, pos, 5, arena, asz), 0);
    memset(arena, 0xA5, asz);
    assert_int_equal(fxq_text_encode(&q, y2, ids, pos, 5, arena, asz), 0);
    assert_memory_equal(y, y2, sizeof(int32_t) * (size_t)D);
    assert_int_equal(fxq_text_encode(&q, y, ids, pos, 0, arena, asz), -1);
    assert_int_equal(fxq_text_encode(&q, y, ids, pos, q.text.max_tokens + 1, arena, asz), -1);
    assert_int_equal(fxq_text_encode(&q, y, ids, pos, 5, arena, asz - 16), -1);
    assert_int_equal(fxq_text_encode(&q, y, ids, pos, 5, arena + 8, asz), -1); /* misaligned */
    ids[2] = q.text.vocab;
    assert_int_equal(fxq_text_encode(&q, y, ids, pos, 5, arena, asz), -1);
    ids[2] = 6;
    pos[3] = q.text.pos_dim;
    assert_int_equal(fxq_text_encode(&q, y, ids, pos, 5, arena, asz), -1);
    assert_int_equal(fxq_text_word_index(&q, "unk"), 0);
    assert_int_equal(fxq_text_word_index(&q, "eos"), 2);
    assert_int_equal(fxq_text_word_index(&q, "zorble"), -1);
    free(arena);
    free(b);
}

static uint32_t get32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static void text_part_integrity(void **state)
{
    (void)state;
    uint8_t *b = aligned_alloc(16, (g_n + 15) / 16 * 16);
    fxq_model q;
    memcpy(b, g_img, g_n);
    assert_null(fxq_model_parse(&q, b, g_n));
    const size_t t0 = g_n - q.text_bytes; /* the text part is the last */
    uint32_t pb[MOLA_Q8_N_PARTS];
    for (int i = 0; i < MOLA_Q8_N_PARTS; i++) pb[i] = get32(b + MOLA_Q8_HEADER_BYTES + 8 * i);
    assert_int_equal(pb[4], q.text_bytes);
    for (size_t off = t0; off < g_n; off += 997) {
        b[off] ^= 0x20;
        const char *err = fxq_model_parse(&q, b, g_n);
        assert_non_null(err);
        assert_string_equal(err, "part text: CRC mismatch");
        b[off] ^= 0x20;
    }
    /* resealed: the parser's own checks of the text records */
    struct {
        size_t off;
        uint32_t v;
        const char *want;
    } cases[] = {
        { t0 + 16 + 4, 0, "text encoder sizes" },       /* P[1] vocab 0 */
        { t0 + 16 + 16, 1000, "text encoder sizes" },   /* P[4] hidden beyond MOLA_Q8_MAX_TEXT_HIDDEN */
        { t0 + 16, 19, "another kind" },                /* P[0] */
        { t0 + 16 + 4 * 6, 0xFFFFFFFFu, "gate" },       /* sigmoid multiplier < 0 */
        { t0 + 16 + 128 + 16, 0, "vocabulary" },        /* the first word empty */
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        memcpy(b, g_img, g_n);
        for (int j = 0; j < 4; j++) b[cases[k].off + (size_t)j] = (uint8_t)(cases[k].v >> (8 * j));
        assert_int_equal(fxq_model_seal(b, g_n, pb), 0);
        const char *err = fxq_model_parse(&q, b, g_n);
        if (!err || !strstr(err, cases[k].want)) fail_msg("case %zu: '%s', want '%s'", k, err ? err : "accepted", cases[k].want);
    }
    /* the fuzz target's checks on the whole image (tests/fuzz/fuzz_q8.c: the text part's
     * arena rules and determinism included), and resealed after a flip in the text part */
    assert_int_equal(q8_check(g_img, g_n), 1);
    memcpy(b, g_img, g_n);
    b[t0 + 16 + 128 + 16 + 200] ^= 0x40; /* inside the vocabulary or the word table */
    q8_check_resealed(b, g_n);
    /* without the text bit the records are left over; with it but no denoiser: refused */
    memcpy(b, g_img, g_n);
    const uint32_t parts = get32(b + 20);
    for (int j = 0; j < 4; j++) b[20 + j] = (uint8_t)((parts & ~(uint32_t)MOLA_Q8_PART_TEXT) >> (8 * j));
    assert_int_equal(fxq_model_seal(b, g_n, pb), 0);
    assert_non_null(fxq_model_parse(&q, b, g_n));
    free(b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(gru_twins),
        cmocka_unit_test(embedding_sqnr),
        cmocka_unit_test(text_part_integrity),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
