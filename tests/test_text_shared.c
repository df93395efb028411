/* test_text_shared.c — the shared C99 tokenizer (arch/mola_text.c) gives the
 * float reference's tokens: against the previous ref implementation
 * (tests/text_tokenize_v0.h) on every caption of the synth corpora the bundled
 * model was trained on (`mola synth --count 5000 --seed 1 --families v1`,
 * `--count 10000 --seed 1 --families v2`, tools/train_bundled.sh) and of the
 * default corpus (`mola synth`: 1000 clips, seed 0, v2), on a list of awkward
 * captions and on random bytes; and the encoder's id sequence
 * (mola_text_caption_ids) against ref/text/textenc.c textenc_sequence with the
 * bundled model's vocabulary. */
#include "testutil.h"
#include "text/text.h"
#include "text_tokenize_v0.h"
#include "text/textenc.h"
#include "infer/model.h"
#include "data/synth.h"

/* Fails the test unless v0, the ref wrapper and the arch tokenizer agree on caption. */
static void same_tokens(const char *caption, int max_tokens)
{
    text_token a[80], b[80];
    mola_text_token c[80];
    long words = -1;
    int na = v0_tokenize(a, max_tokens, caption), nb = text_tokenize(b, max_tokens, caption);
    int nc = mola_text_tokenize(c, max_tokens, caption, strlen(caption), &words);
    if (na != nb || na != nc) fail_msg("\"%.200s\": %d tokens (v0), %d (ref), %d (arch)", caption, na, nb, nc);
    if (words < nc || (nc < max_tokens && words != nc)) fail_msg("\"%.200s\": %ld words for %d tokens", caption, words, nc);
    for (int i = 0; i < na; i++) {
        if (strcmp(a[i].word, b[i].word) || strcmp(a[i].tag, b[i].tag) || a[i].pos != b[i].pos ||
            strcmp(a[i].word, c[i].word) || strcmp(a[i].tag, mola_text_tag_name(c[i].tag)) || a[i].pos != c[i].pos)
            fail_msg("\"%.200s\" token %d: v0 %s/%s/%d, ref %s/%s/%d, arch %s/%s/%d", caption, i, a[i].word, a[i].tag,
                     a[i].pos, b[i].word, b[i].tag, b[i].pos, c[i].word, mola_text_tag_name(c[i].tag), c[i].pos);
        /* the lexicon functions agree too, on every word met */
        char l0[TEXT_MAX_WORD], l1[TEXT_MAX_WORD];
        v0_lemma(l0, a[i].word);
        mola_text_lemma(l1, a[i].word);
        if (strcmp(l0, l1) || v0_word_known(a[i].word) != mola_text_word_known(a[i].word) ||
            v0_vip_list(a[i].word) != mola_text_vip_list(a[i].word))
            fail_msg("\"%s\": lemma %s / %s, known %d / %d", a[i].word, l0, l1, v0_word_known(a[i].word),
                     mola_text_word_known(a[i].word));
    }
}

static long corpus_captions(int version, long count, uint64_t seed)
{
    synth_clip *c = malloc(sizeof *c);
    assert_non_null(c);
    long n = 0;
    for (long i = 0; i < count; i++) {
        synth_make_clip(c, version, seed, i);
        for (int k = 0; k < SYNTH_CAPTIONS; k++) {
            if (!c->captions[k][0]) continue;
            same_tokens(c->captions[k], 64);
            n++;
        }
    }
    free(c);
    return n;
}

static void corpus_same_tokens(void **state)
{
    (void)state;
    long n1 = corpus_captions(SYNTH_V1, 5000, 1), n2 = corpus_captions(SYNTH_V2, 10000, 1),
         n0 = corpus_captions(SYNTH_V2, 1000, 0);
    print_message("same tokens on %ld v1 + %ld v2 + %ld default-corpus captions\n", n1, n2, n0);
    assert_true(n1 >= 5000 && n2 >= 10000 && n0 >= 1000);
}

/* case, punctuation, unknown words, over-long captions and words, non-ASCII bytes, empty / blank */
static const char *const AWKWARD[] = {
    "", " ", "\t\n\r ", "...", "12 3 ... 4.5", "-", "---", "'", "''", "n't", "'s", "a'", "'a", "don''t",
    "DON'T STOP", "A PERSON WALKS FORWARD.", "a PeRsOn JoGgInG", "WalkS", "LEFT", "Left-handed",
    "a person walks forward, then turns left.", "a person... walks!!! forward??? (then) [turns] {left}; \"ok\"",
    "someone's doing it: jumping/hopping, kicking&punching", "w07 x2 3d t-pose a1b2c3",
    "the man zorbles and flibbers quickly", "zorbling zorbled zorblies zorbless",
    "a person cartwheels, somersaults and moonwalks", "hello ninety degrees", "a person jogs in a counter-clockwise circle",
    "toes using goes does did lying dove stairs", "ies es s ing ed ied ss", "seeing fleeing bed red shed",
    "stopping stopped hopping hopped skipped", "cafe caf\xc3\xa9 na\xc3\xafve r\xc3\xa9sum\xc3\xa9 walks", "\xe9t\xe9 \xff\xfe walk",
    "\xe2\x80\x9c" "a person\xe2\x80\x9d walks \xe2\x80\x94 then turns", "\x01\x02walk\x7f run\x80jump",
    "supercalifragilisticexpialidociousandevenlongerthanfortyseven letters walk",
    "a-----b c--d walking-forward left-right",
    "it is it's its it'll they're we've i'm you'd",
    "one two three four five six seven eight nine ten eleven twelve twenty hundred",
    "a person walks forward then turns left and walks back then sits down slowly and stands up quickly "
    "then jumps twice and waves with the right hand and kicks with the left foot and spins around",
};

static void awkward_same_tokens(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof AWKWARD / sizeof AWKWARD[0]; i++)
        for (int max = 0; max <= 64; max += (max < 4 ? 1 : 20)) same_tokens(AWKWARD[i], max);
    /* an over-long caption: 3000 words */
    char *big = malloc(3000 * 8 + 1);
    assert_non_null(big);
    big[0] = 0;
    for (int i = 0; i < 3000; i++) strcat(big, i % 3 ? "runs " : "a man ");
    same_tokens(big, 64);
    long words;
    mola_text_token t[4];
    assert_int_equal(mola_text_tokenize(t, 4, big, strlen(big), &words), 4);
    assert_int_equal(words, 4000); /* 1000 x "a man" + 2000 x "runs" */
    /* len bounds the caption: nothing past it is read */
    assert_int_equal(mola_text_tokenize(t, 4, "walk run", 4, &words), 1);
    assert_int_equal(words, 1);
    assert_int_equal(mola_text_tokenize(t, 4, "walk\0run", 8, &words), 1); /* a NUL ends it too */
    assert_int_equal(mola_text_tokenize(t, 4, "xyz", 0, &words), 0);
    assert_int_equal(words, 0);
    /* "don't" at the end of the bytes: the 't' after the apostrophe is not read */
    assert_int_equal(mola_text_tokenize(t, 4, "don't", 4, NULL), 1);
    assert_string_equal(t[0].word, "don");
    free(big);
}

static void random_bytes_same_tokens(void **state)
{
    (void)state;
    uint64_t s = 12345;
    char buf[200];
    static const char alphabet[] = "aeinorstlwkgpdy -'.,AEZ\xc3\xa9\t";
    for (int it = 0; it < 20000; it++) {
        int n = 0, len = (int)((s >> 33) % 120);
        for (; n < len; n++) {
            s = s * 6364136223846793005u + 1442695040888963407u;
            unsigned r = (unsigned)(s >> 40);
            /* mostly letters and separators, some arbitrary bytes */
            buf[n] = (char)(r % 8 ? alphabet[(r >> 3) % (sizeof alphabet - 1)] : (char)(1 + (r >> 3) % 255));
        }
        buf[n] = 0;
        same_tokens(buf, (int)(s >> 60) * 5);
        s = s * 6364136223846793005u + 1442695040888963407u;
    }
}

/* the vocabulary of a model as arch/ reads it: the words in id order, NUL-separated */
static size_t vocab_blob(char *out, size_t cap, const evaluator *ev)
{
    size_t k = 0;
    for (int i = 0; i < ev->cfg.vocab; i++) {
        size_t n = strlen(ev->vocab_words[i]) + 1;
        assert_true(k + n <= cap);
        memcpy(out + k, ev->vocab_words[i], n);
        k += n;
    }
    return k;
}

static void same_sequence(const evaluator *ev, const char *blob, size_t size, const char *caption)
{
    text_token tok[64];
    int L = ev->cfg.max_tokens, ids[64], pos[64], nu_ref, nu = -1;
    int32_t ids2[64], pos2[64];
    long words;
    int n = text_tokenize(tok, 64, caption);
    int len = textenc_sequence(ids, pos, ev, tok, n, &nu_ref, NULL, 0);
    int len2 = mola_text_caption_ids(ids2, pos2, L, caption, strlen(caption), blob, size, &nu, &words);
    if (len != len2) fail_msg("\"%.100s\": sequence of %d (ref), %d (arch)", caption, len, len2);
    for (int i = 0; i < L; i++)
        if (ids[i] != ids2[i] || pos[i] != pos2[i])
            fail_msg("\"%.100s\" position %d: ref %d/%d, arch %d/%d", caption, i, ids[i], pos[i], ids2[i], pos2[i]);
    /* the unknown count of ref is over the first L-2 words too */
    if (nu != nu_ref) fail_msg("\"%.100s\": %d unknown words (ref), %d (arch)", caption, nu_ref, nu);
    if (words < n) fail_msg("\"%.100s\": %ld words, ref tokenised %d", caption, words, n);
}

static void caption_ids_like_textenc(void **state)
{
    (void)state;
    mola_model m;
    if (mola_model_load(&m, "models/mola-small.safetensors", 0)) fail_msg("%s", mola_last_error());
    assert_non_null(m.textenc);
    const evaluator *ev = &m.textenc->ev;
    static char blob[1 << 20];
    size_t size = vocab_blob(blob, sizeof blob, ev);
    assert_int_equal(mola_text_vocab_find(blob, size, "unk"), 0);
    assert_int_equal(mola_text_vocab_find(blob, size, "eos"), 2);
    assert_int_equal(mola_text_vocab_find(blob, size, ev->vocab_words[ev->cfg.vocab - 1]), ev->cfg.vocab - 1);
    assert_int_equal(mola_text_vocab_find(blob, size, "zorbles"), -1);
    assert_int_equal(mola_text_vocab_find(blob, size, ""), -1);
    /* a vocab cut inside its last word does not find it */
    assert_int_equal(mola_text_vocab_find(blob, size - 1, ev->vocab_words[ev->cfg.vocab - 1]), -1);
    for (size_t i = 0; i < sizeof AWKWARD / sizeof AWKWARD[0]; i++) same_sequence(ev, blob, size, AWKWARD[i]);
    synth_clip *c = malloc(sizeof *c);
    for (long i = 0; i < 600; i++) {
        synth_make_clip(c, i % 2 ? SYNTH_V1 : SYNTH_V2, 1, i);
        for (int k = 0; k < SYNTH_CAPTIONS; k++) same_sequence(ev, blob, size, c->captions[k]);
    }
    free(c);
    int32_t ids[3], pos[3];
    assert_int_equal(mola_text_caption_ids(ids, pos, 2, "walk", 4, blob, size, NULL, NULL), -1);
    /* L = 3: sos, one word, eos */
    assert_int_equal(mola_text_caption_ids(ids, pos, 3, "walk run", 8, blob, size, NULL, NULL), 3);
    assert_true(ids[0] == 1 && ids[1] == mola_text_vocab_find(blob, size, "walk") && ids[2] == 2);
    assert_true(pos[0] == MOLA_POS_OTHER && pos[1] == MOLA_POS_ACT_VIP && pos[2] == MOLA_POS_OTHER);
    mola_model_free(&m);
}

int main(void)
{
    (void)v0_pos_name;
    (void)v0_pos_of_tag;
    (void)v0_pos_class;
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(awkward_same_tokens),
        cmocka_unit_test(random_bytes_same_tokens),
        cmocka_unit_test(caption_ids_like_textenc),
        cmocka_unit_test(corpus_same_tokens),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
