/* test_textenc.c — ref/text/textenc.c and its model-file integration: a text
 * encoder added to a model file loads with mola_model_load, encodes a
 * caption exactly as the evaluator's text forward over the expected token
 * ids, reads unknown words as unk (a warning, not a failure), survives
 * mola_model_save, and every malformed piece (vocab, metadata, tensors) is
 * an error naming it. */
#include "testutil.h"

#include <unistd.h>

#include "infer/model.h"
#include "train/model_init.h"
#include "text/textenc.h"
#include "train/train_match.h"

#define BASE "vectors/ref/small/model.safetensors"

static const char *words[] = { "unk", "sos", "eos", "a", "person", "walk", "forward", "then", "turn", "left" };
enum { NW = 10, WD = 6, HID = 8 };
static evaluator ev; /* the text side, random weights */
static int dim;      /* the base model's dit_dim */
static char path[256];

static int setup(void **state)
{
    (void)state;
    mola_model m;
    if (mola_model_load(&m, BASE, 0)) return -1;
    dim = m.cfg.dit_dim;
    mola_model_free(&m);
    evaluator_config c;
    textenc_config(&c, WD, HID, dim, NW);
    if (evaluator_init(&ev, &c)) return -1;
    tm_init_weights(&ev, 9);
    size_t len = 0;
    for (int i = 0; i < NW; i++) len += strlen(words[i]) + 1;
    ev.vocab_text = malloc(len);
    ev.vocab_words = malloc(NW * sizeof(char *));
    for (int i = 0, k = 0; i < NW; i++) {
        ev.vocab_words[i] = ev.vocab_text + k;
        strcpy(ev.vocab_text + k, words[i]);
        k += (int)strlen(words[i]) + 1;
    }
    snprintf(path, sizeof path, "/tmp/mola_test_textenc_%d.safetensors", (int)getpid());
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    evaluator_free(&ev);
    unlink(path);
    return 0;
}

/* The base model plus the text encoder, with optional damage: a metadata
 * value replaced (vocab / cfg non-NULL), a tensor left out or an extra one. */
static void write_model(const char *vocab, const char *cfg, const char *skip, const char *extra, int reshape)
{
    safetensors st;
    if (st_open(&st, BASE)) fail_msg("%s", mola_last_error());
    st_writer *w = st_writer_new();
    for (int i = 0; i < st.n; i++)
        assert_int_equal(st_writer_add(w, st.tensors[i].name, st.tensors[i].dtype, st.tensors[i].ndim,
                                       st.tensors[i].shape, st.tensors[i].data), 0);
    for (int i = 0; i < st.n_meta; i++) assert_int_equal(st_writer_meta(w, st.meta_keys[i], st.meta_values[i]), 0);
    st_close(&st);
    for (int i = 0; i < ev.n_tensors; i++) {
        const evaluator_tensor *e = &ev.tensors[i];
        char name[96];
        if (!strcmp(e->name, "word_vectors")) snprintf(name, sizeof name, "text_encoder.word_emb");
        else if (!strncmp(e->name, "text_encoder.", 13)) snprintf(name, sizeof name, "%s", e->name);
        else continue;
        if (skip && !strcmp(skip, name)) continue;
        int64_t shape[3] = { e->shape[0], e->shape[1], e->shape[2] };
        if (reshape && !strcmp(name, "text_encoder.input_emb.weight")) shape[0] = shape[0] - 1; /* wrong shape */
        size_t n = 1;
        for (int k = 0; k < e->ndim; k++) n *= (size_t)shape[k];
        assert_true(n <= e->size);
        assert_int_equal(st_writer_add(w, name, NPY_F32, e->ndim, shape, ev.params + e->offset), 0);
    }
    if (extra) {
        int64_t s1[1] = { 2 };
        float z[2] = { 0, 0 };
        assert_int_equal(st_writer_add(w, extra, NPY_F32, 1, s1, z), 0);
    }
    char vj[512] = "[", cj[160];
    for (int i = 0; i < NW; i++) snprintf(vj + strlen(vj), sizeof vj - strlen(vj), "%s\"%s\"", i ? "," : "", words[i]);
    strcat(vj, "]");
    snprintf(cj, sizeof cj, "{\"word_dim\":%d,\"pos_dim\":15,\"hidden\":%d,\"dim\":%d,\"max_tokens\":22}", WD, HID, dim);
    if (!vocab || *vocab) assert_int_equal(st_writer_meta(w, "vocab", vocab ? vocab : vj), 0);
    if (!cfg || *cfg) assert_int_equal(st_writer_meta(w, "text_encoder", cfg ? cfg : cj), 0);
    assert_int_equal(st_writer_save(w, path), 0);
    st_writer_free(w);
}

static void encode_ids(float *out, const int *ids, const int *pos, int len)
{
    evaluator_text_acts a;
    assert_int_equal(evaluator_text_acts_init(&a, &ev.cfg, 1), 0);
    int L = ev.cfg.max_tokens, idp[22], pp[22];
    for (int i = 0; i < L; i++) {
        idp[i] = i < len ? ids[i] : 0;
        pp[i] = i < len ? pos[i] : POS_OTHER;
    }
    assert_int_equal(evaluator_text_forward_ids(&ev, &a, out, idp, pp, &len, 1, L), 0);
    evaluator_text_acts_free(&a);
}

static void test_encode_matches_forward(void **state)
{
    (void)state;
    write_model(NULL, NULL, NULL, NULL, 0);
    mola_model m;
    if (mola_model_load(&m, path, 0)) fail_msg("%s", mola_last_error());
    assert_true(m.has_text_encoder && m.textenc);
    float *got = calloc((size_t)dim, sizeof(float)), *want = calloc((size_t)dim, sizeof(float));
    assert_int_equal(mola_text_encode(&m, got, "A person walks forward."), 0);
    /* sos a/DET person/NOUN walk/VERB forward/ADV eos; walk is an Act_VIP?  the class comes from text.h */
    text_token tok[8];
    int n = text_tokenize(tok, 8, "A person walks forward.");
    assert_int_equal(n, 4);
    int ids[6] = { 1, 3, 4, 5, 6, 2 }, pos[6] = { POS_OTHER, tok[0].pos, tok[1].pos, tok[2].pos, tok[3].pos, POS_OTHER };
    encode_ids(want, ids, pos, 6);
    assert_memory_equal(got, want, (size_t)dim * sizeof(float));
    /* different captions give different embeddings */
    float *other = calloc((size_t)dim, sizeof(float));
    assert_int_equal(mola_text_encode(&m, other, "a person turns left"), 0);
    assert_true(tu_rel_err(other, want, (size_t)dim) > 1e-3);
    /* an unknown word: unk with class OTHER, a warning, no failure */
    assert_int_equal(mola_text_encode(&m, got, "a person zorbles forward"), 0);
    int ids2[6] = { 1, 3, 4, 0, 6, 2 };
    n = text_tokenize(tok, 8, "a person zorbles forward");
    int pos2[6] = { POS_OTHER, tok[0].pos, tok[1].pos, POS_OTHER, tok[3].pos, POS_OTHER };
    encode_ids(want, ids2, pos2, 6);
    assert_memory_equal(got, want, (size_t)dim * sizeof(float));
    int nu;
    char names[64];
    int sid[22], spos[22];
    assert_int_equal(textenc_sequence(sid, spos, &m.textenc->ev, tok, n, &nu, names, sizeof names), 6);
    assert_int_equal(nu, 1);
    assert_string_equal(names, "zorbles");
    /* mola_model_save keeps the text encoder */
    char p2[300];
    snprintf(p2, sizeof p2, "%s.saved", path);
    if (mola_model_save(&m, p2, m.parts & ~MOLA_PART_DISC, NULL, 0)) fail_msg("%s", mola_last_error());
    mola_model m2;
    if (mola_model_load(&m2, p2, 0)) fail_msg("%s", mola_last_error());
    assert_true(m2.has_text_encoder);
    assert_int_equal(mola_text_encode(&m2, other, "a person walks forward"), 0);
    assert_int_equal(mola_text_encode(&m, want, "a person walks forward"), 0);
    assert_memory_equal(other, want, (size_t)dim * sizeof(float));
    mola_model_free(&m2);
    unlink(p2);
    mola_model_free(&m);
    /* a model without one: an error naming the remedy */
    assert_int_equal(mola_model_load(&m, BASE, 0), 0);
    assert_true(!m.has_text_encoder);
    mola_clear_error();
    assert_int_equal(mola_text_encode(&m, got, "a person walks"), -1);
    assert_non_null(strstr(mola_last_error(), "train-text"));
    mola_model_free(&m);
    free(got);
    free(want);
    free(other);
}

static void test_bad_files(void **state)
{
    (void)state;
    char cj_dim[160], cj_pos[160];
    snprintf(cj_dim, sizeof cj_dim, "{\"word_dim\":%d,\"pos_dim\":15,\"hidden\":%d,\"dim\":%d,\"max_tokens\":22}", WD, HID,
             dim + 1);
    snprintf(cj_pos, sizeof cj_pos, "{\"word_dim\":%d,\"pos_dim\":14,\"hidden\":%d,\"dim\":%d,\"max_tokens\":22}", WD, HID,
             dim);
    static const char dup[] = "[\"unk\",\"sos\",\"eos\",\"a\",\"person\",\"walk\",\"forward\",\"then\",\"turn\",\"a\"]";
    static const char noun[] = "[\"sos\",\"unk\",\"eos\",\"a\",\"person\",\"walk\",\"forward\",\"then\",\"turn\",\"left\"]";
    static const char shortv[] = "[\"unk\",\"sos\",\"eos\",\"a\"]";
    static const char space[] = "[\"unk\",\"sos\",\"eos\",\"a b\",\"person\",\"walk\",\"forward\",\"then\",\"turn\",\"left\"]";
    struct {
        const char *vocab, *cfg, *skip, *extra;
        int reshape;
        const char *msg;
    } cases[] = {
        { "{\"a\":1}", NULL, NULL, NULL, 0, "vocab must be a JSON array" },
        { "[\"unk\", ", NULL, NULL, NULL, 0, "" },
        { noun, NULL, NULL, NULL, 0, "must start with \"unk\", \"sos\", \"eos\"" },
        { dup, NULL, NULL, NULL, 0, "\"a\" twice" },
        { shortv, NULL, NULL, NULL, 0, "text_encoder.word_emb" },
        { space, NULL, NULL, NULL, 0, "entry 3 is not a word" },
        { "", NULL, NULL, NULL, 0, "without the \"vocab\" metadata" },
        { NULL, "", NULL, NULL, 0, "without the \"text_encoder\" metadata" },
        { NULL, cj_dim, NULL, NULL, 0, "does not match the denoiser width" },
        { NULL, cj_pos, NULL, NULL, 0, "pos_dim 14" },
        { NULL, "[1]", NULL, NULL, 0, "not a JSON object" },
        { NULL, NULL, "text_encoder.hidden", NULL, 0, "text_encoder.hidden" },
        { NULL, NULL, "text_encoder.word_emb", NULL, 0, "text_encoder.word_emb" },
        { NULL, NULL, NULL, "text_encoder.extra", 0, "unexpected tensor text_encoder.extra" },
        { NULL, NULL, NULL, NULL, 1, "text_encoder.input_emb.weight" },
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        write_model(cases[i].vocab, cases[i].cfg, cases[i].skip, cases[i].extra, cases[i].reshape);
        mola_model m;
        mola_clear_error();
        assert_int_equal(mola_model_load(&m, path, 0), -1);
        if (!strstr(mola_last_error(), cases[i].msg)) fail_msg("case %zu: '%s'", i, mola_last_error());
        if (!strstr(mola_last_error(), path)) fail_msg("case %zu: no path in '%s'", i, mola_last_error());
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_encode_matches_forward),
        cmocka_unit_test(test_bad_files),
    };
    return cmocka_run_group_tests_name("textenc", tests, setup, teardown);
}
