/* test_text.c — caption tokens (ref/text/text.c): tokenizer, lexicon tags,
 * lemmas, the word/TAG format, POS classes of the T2M WordVectorizer, the
 * vocabulary file and the evaluator's token sequence. */
#include <unistd.h>

#include "testutil.h"
#include "text/text.h"

static void expect_tokens(const char *caption, const char *expected)
{
    text_token t[64];
    char buf[2048];
    int n = text_tokenize(t, 64, caption);
    text_format_tokens(buf, sizeof buf, t, n < 64 ? n : 64);
    if (strcmp(buf, expected)) fail_msg("\"%s\"\n  got      %s\n  expected %s", caption, buf, expected);
}

static void tokenizer_tags_like_humanml3d(void **state)
{
    expect_tokens("A person walks forward, then turns left.",
                  "a/DET person/NOUN walk/VERB forward/ADV then/ADV turn/VERB left/ADJ");
    expect_tokens("The man is jogging in a counter-clockwise circle.",
                  "the/DET man/NOUN is/AUX jog/VERB in/ADP a/DET counterclockwise/ADV circle/NOUN");
    expect_tokens("someone raises both arms and waves with the right hand",
                  "someone/PRON raise/VERB both/DET arm/NOUN and/CCONJ wave/VERB with/ADP the/DET "
                  "right/ADJ hand/NOUN");
    expect_tokens("a person's legs kicked twice; he doesn't stop",
                  "a/DET person/NOUN leg/NOUN kick/VERB twice/ADV he/PRON does/AUX stop/VERB");
    expect_tokens("person takes a step back and sits down slowly",
                  "person/NOUN take/VERB a/DET step/NOUN back/ADV and/CCONJ sit/VERB down/ADV "
                  "slowly/ADV");
    /* words of the v2 synth captions: a shorter known word must not win ("toes" is not "to") */
    expect_tokens("someone crouches on the toes, using the left arm; a man boxes and twirls",
                  "someone/PRON crouch/VERB on/ADP the/DET toe/NOUN use/VERB the/DET left/ADJ arm/NOUN a/DET "
                  "man/NOUN box/VERB and/CCONJ twirl/VERB");
    expect_tokens("  12 3 ... ", "");
    /* more words than room: the rest are dropped, the count is what was written */
    text_token t[2];
    assert_int_equal(text_tokenize(t, 2, "a man runs fast"), 2);
    assert_string_equal(t[1].word, "man");
}

static void lemmas(void **state)
{
    const char *cases[][2] = {{"walks", "walk"},   {"walking", "walk"}, {"walked", "walk"},
                              {"jogging", "jog"},  {"dancing", "dance"}, {"stopped", "stop"},
                              {"raised", "raise"}, {"stairs", "stair"}, {"hands", "hand"},
                              {"ran", "run"},      {"feet", "foot"},     {"left", "left"},
                              {"carries", "carry"}, {"crosses", "cross"}, {"lying", "lie"},
                              {"xyzzying", "xyzzying"}, {"glass", "glass"}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char out[TEXT_MAX_WORD];
        text_lemma(out, cases[i][0]);
        if (strcmp(out, cases[i][1])) fail_msg("lemma(%s) = %s, expected %s", cases[i][0], out, cases[i][1]);
    }
}

static void pos_classes(void **state)
{
    /* the WordVectorizer rule: VIP lists first, then the tag, else OTHER */
    assert_int_equal(text_pos_class("walk", "VERB"), POS_ACT_VIP);
    assert_int_equal(text_pos_class("walk", "NOUN"), POS_ACT_VIP);
    assert_int_equal(text_pos_class("left", "ADJ"), POS_LOC_VIP);
    assert_int_equal(text_pos_class("knee", "NOUN"), POS_BODY_VIP);
    assert_int_equal(text_pos_class("ball", "NOUN"), POS_OBJ_VIP);
    assert_int_equal(text_pos_class("sadly", "ADV"), POS_DESC_VIP);
    assert_int_equal(text_pos_class("person", "NOUN"), POS_NOUN);
    assert_int_equal(text_pos_class("and", "CCONJ"), POS_OTHER);
    assert_int_equal(text_pos_class("his", "PRON"), POS_PRON);
    assert_int_equal(text_pos_class("walking", "VERB"), POS_VERB); /* exact match only */
    assert_int_equal(text_pos_of_tag("Desc_VIP"), 13);
    assert_int_equal(text_pos_of_tag("PROPN"), POS_OTHER);
    assert_string_equal(text_pos_name(9), "Loc_VIP");
    assert_string_equal(text_pos_name(99), "OTHER");
    /* all five lists are present with their sizes (12, 13, 10, 35 incl. the repeated dance, 12) */
    const char *words[] = {"curve", "thigh", "basketball", "climb", "angrily"};
    for (int i = 0; i < 5; i++) assert_int_equal(text_vip_list(words[i]), i);
}

static void parse_word_tag_field(void **state)
{
    text_token t[8];
    int n = text_parse_tokens(t, 8, "a/DET Man/NOUN kick/VERB something/PRON", "x.txt");
    assert_int_equal(n, 4);
    assert_string_equal(t[1].word, "man");
    assert_string_equal(t[2].tag, "VERB");
    assert_int_equal(t[2].pos, POS_ACT_VIP);
    assert_int_equal(t[3].pos, POS_PRON);
    assert_int_equal(text_parse_tokens(t, 8, "", "x.txt"), 0);
    assert_int_equal(text_parse_tokens(t, 2, "a/DET b/NOUN c/NOUN", "x.txt"), 2);
    assert_int_equal(text_parse_tokens(t, 2, "a/DET b/NOUN c", "x.txt"), -1); /* checked though dropped */
    /* malformed tokens are errors naming the file */
    assert_int_equal(text_parse_tokens(t, 8, "a/DET man", "x.txt"), -1);
    assert_non_null(strstr(mola_last_error(), "x.txt"));
    assert_non_null(strstr(mola_last_error(), "man"));
    assert_int_equal(text_parse_tokens(t, 8, "/DET", "x.txt"), -1);
    assert_int_equal(text_parse_tokens(t, 8, "a/", "x.txt"), -1);
    assert_int_equal(text_parse_tokens(t, 8, "a/VERYLONGTAGNAME", "x.txt"), -1);
    /* format then parse is the identity */
    char buf[256];
    text_token u[8];
    int m = text_tokenize(u, 8, "a woman hops on her left foot");
    text_format_tokens(buf, sizeof buf, u, m);
    assert_int_equal(text_parse_tokens(t, 8, buf, "round"), m);
    for (int i = 0; i < m; i++) {
        assert_string_equal(t[i].word, u[i].word);
        assert_string_equal(t[i].tag, u[i].tag);
        assert_int_equal(t[i].pos, u[i].pos);
    }
    /* truncation at a token boundary */
    size_t len = text_format_tokens(buf, 12, u, m);
    assert_true(len < 12);
    assert_string_equal(buf, "a/DET");
}

static void vocabulary(void **state)
{
    text_vocab v;
    assert_int_equal(vocab_init(&v), 0);
    const char *corpus[] = {"walk", "a", "person", "walk", "walk", "a", "zebra", "person", "jump"};
    for (size_t i = 0; i < sizeof corpus / sizeof corpus[0]; i++) assert_int_equal(vocab_count(&v, corpus[i]), 0);
    assert_int_equal(vocab_count(&v, "two words"), -1);
    assert_int_equal(vocab_count(&v, ""), -1);
    for (int i = 0; i < 300; i++) {
        char w[16];
        snprintf(w, sizeof w, "w%03d", i);
        assert_int_equal(vocab_count(&v, w), 0);
    }
    assert_int_equal(vocab_finish(&v, 2), 0); /* keep words seen twice or more */
    assert_int_equal(v.n, 6);
    assert_string_equal(v.words[3], "walk"); /* 3 */
    assert_string_equal(v.words[4], "a");    /* 2, alphabetical before person */
    assert_string_equal(v.words[5], "person");
    assert_int_equal(vocab_id(&v, "person"), 5);
    assert_int_equal(vocab_id(&v, "zebra"), VOCAB_UNK);
    assert_int_equal(vocab_id(&v, "zebra"), VOCAB_UNK);
    assert_int_equal(vocab_id(&v, "jump"), VOCAB_UNK);
    assert_int_equal(v.n_unknown, 2);
    char path[] = "/tmp/mola_vocab_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    FILE *f = fopen(path, "w+");
    assert_int_equal(vocab_report_unknown(&v, f, "test"), 2);
    rewind(f);
    char line[256] = {0};
    assert_non_null(fgets(line, sizeof line, f));
    fclose(f);
    assert_non_null(strstr(line, "2 unknown words (3 occurrences): zebra (2), jump (1)"));
    /* save / load round trip */
    assert_int_equal(vocab_save(&v, path), 0);
    text_vocab w;
    assert_int_equal(vocab_load(&w, path), 0);
    assert_int_equal(w.n, v.n);
    for (int i = 0; i < v.n; i++) {
        assert_string_equal(w.words[i], v.words[i]);
        assert_int_equal(w.counts[i], v.counts[i]);
        assert_int_equal(vocab_find(&w, v.words[i]), i);
    }
    /* the evaluator's sequence: sos, tokens (unknown -> unk/OTHER), eos, unk padding */
    text_token t[3];
    text_parse_tokens(t, 3, "a/DET zebra/NOUN walk/VERB", "seq");
    int ids[22], pos[22];
    assert_int_equal(text_t2m_sequence(ids, pos, &w, t, 3, 20), 5);
    int eids[5] = {VOCAB_SOS, 4, VOCAB_UNK, 3, VOCAB_EOS}, epos[5] = {14, POS_DET, 14, POS_ACT_VIP, 14};
    for (int i = 0; i < 5; i++) assert_int_equal(ids[i], eids[i]), assert_int_equal(pos[i], epos[i]);
    for (int i = 5; i < 22; i++) assert_int_equal(ids[i], VOCAB_UNK), assert_int_equal(pos[i], 14);
    text_token many[25];
    for (int i = 0; i < 25; i++) many[i] = t[0];
    assert_int_equal(text_t2m_sequence(ids, pos, &w, many, 25, 20), 22);
    assert_int_equal(ids[21], VOCAB_EOS);
    vocab_free(&w);
    /* broken vocabulary files */
    const char *bad[] = {"unk 0\nsos 0\n", "unk 0\nsos 0\neos 0\nwalk\n", "unk 0\nsos 0\neos 0\nwalk x\n",
                         "unk 0\nsos 0\neos 0\nwalk 1\nwalk 2\n", "sos 0\nunk 0\neos 0\n",
                         "unk 0\nsos 0\neos 0\n\nwalk 1\n", "unk 0\nsos 0\neos 0\nwalk -1\n", ""};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(mola_write_file(path, bad[i], strlen(bad[i])), 0);
        if (vocab_load(&w, path) != -1) fail_msg("bad vocabulary %zu accepted", i);
        assert_non_null(strstr(mola_last_error(), path));
    }
    assert_int_equal(vocab_load(&w, "/nonexistent/vocab.txt"), -1);
    remove(path);
    vocab_free(&v);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(tokenizer_tags_like_humanml3d),
        cmocka_unit_test(lemmas),
        cmocka_unit_test(pos_classes),
        cmocka_unit_test(parse_word_tag_field),
        cmocka_unit_test(vocabulary),
    };
    return cmocka_run_group_tests_name("text", tests, NULL, NULL);
}
