/* text.h — caption tokens shared by the text encoder, the evaluator and the
 * dataset reader (doc/model.md "Tokens", "Files of the dataset").
 *
 * A token is a lower-case word plus a part-of-speech tag.  HumanML3D caption
 * files carry tags made by spaCy ("a/DET man/NOUN kick/VERB ..."), with nouns
 * and verbs lemmatised; for captions without tags text_tokenize() imitates
 * that with a small built-in lexicon.  The evaluator's 15 POS classes are
 * the T2M WordVectorizer's: a word of one of the VIP lists gets its VIP
 * class whatever its tag, any other word the class of its tag, unknown tags
 * OTHER.
 */
#ifndef MOLA_TEXT_H
#define MOLA_TEXT_H

#include <stddef.h>
#include <stdio.h>

#include "mola_text.h" /* the shared tokenizer (arch/) */

#define TEXT_MAX_WORD 48 /* bytes of a token's word, NUL included */
#define TEXT_MAX_TAG 12  /* bytes of a tag name ("VERB", "Desc_VIP"), NUL included */

/* The T2M evaluator's POS classes (doc/model.md "The evaluator and the metrics"). */
enum {
    POS_VERB = 0, POS_NOUN, POS_DET, POS_ADP, POS_NUM, POS_AUX, POS_PRON, POS_ADJ, POS_ADV,
    POS_LOC_VIP, POS_BODY_VIP, POS_OBJ_VIP, POS_ACT_VIP, POS_DESC_VIP, POS_OTHER,
    POS_N_CLASSES /* 15 */
};

typedef struct {
    char word[TEXT_MAX_WORD]; /* lower case; lemma for nouns and verbs */
    char tag[TEXT_MAX_TAG];   /* universal POS tag as written in caption files */
    int pos;                  /* evaluator class 0..14 (text_pos_class(word, tag)) */
} text_token;

/* Name of class c ("VERB" .. "Desc_VIP", "OTHER"); "OTHER" for out of range. */
const char *text_pos_name(int c);
/* Class of a tag name as the POS enumerator has it (VERB..ADV, the VIP
 * names, OTHER); any other tag (CCONJ, SCONJ, PART, PROPN, ...) -> POS_OTHER. */
int text_pos_of_tag(const char *tag);
/* The WordVectorizer rule: VIP list membership of word first (exact match),
 * else text_pos_of_tag(tag). */
int text_pos_class(const char *word, const char *tag);
/* 0..4 for the VIP list holding word (Loc, Body, Obj, Act, Desc), -1 if none. */
int text_vip_list(const char *word);

/* Lemma of a lower-case word for the lexicon and VIP lookups: irregular forms
 * (ran -> run, feet -> foot as spaCy has it), -ies/-es/-s, -ing and -ed with e-restoration and
 * undoubling (jogging -> jog, dancing -> dance, stopped -> stop), kept only
 * when the result is a known word; otherwise the word itself.  "left" is
 * never lemmatised (HumanML3D keeps it).  out has TEXT_MAX_WORD bytes. */
void text_lemma(char *out, const char *word);

/* 1 when the built-in lexicon (or a VIP list) knows the lower-case word or
 * its lemma (text_lemma), so text_tokenize tags it from the lexicon rather
 * than by the fallback rule; 0 otherwise. */
int text_word_known(const char *word);

/* Tokenise a caption without tags with the shared tokenizer (arch/mola_text.h,
 * mola_text_tokenize; the integer engine calls the same code): remove '-', lower-case, split on
 * anything that is not a letter (an apostrophe drops the rest of its word:
 * "person's" -> "person", "don't" -> "do"), tag each word from the built-in
 * lexicon (a word that can be a noun or a verb is a NOUN after a
 * determiner, adjective, number or possessive, else a VERB; unknown words:
 * ADV when ending in -ly, VERB in -ing / -ed, else NOUN) and lemmatise nouns and verbs.  Writes
 * at most max_tokens tokens (later words are dropped) and returns the number
 * written, so the result can be passed on as an array length.  Words longer
 * than TEXT_MAX_WORD-1 are truncated. */
int text_tokenize(text_token *out, int max_tokens, const char *caption);

/* The number of words text_tokenize finds in the caption, none dropped. */
int text_word_count(const char *caption);

/* Parse the token field of a caption line, "word/TAG word/TAG ...", into
 * out (at most max_tokens; later tokens are checked but dropped; returns
 * the number written).  A token without '/' or with an empty word or tag, or a word
 * or tag too long, is an error: -1 with mola_error("%s: ...", name).  The word
 * is lower-cased; an empty field gives 0 tokens. */
int text_parse_tokens(text_token *out, int max_tokens, const char *field, const char *name);

/* Write "word/TAG word/TAG ..." into out (size n, NUL-terminated, truncated
 * at a token boundary if too small).  Returns the length written. */
size_t text_format_tokens(char *out, size_t n, const text_token *tok, int n_tok);

/* ---- vocabulary -------------------------------------------------------- */
/* ids: 0 "unk", 1 "sos", 2 "eos", then words by decreasing corpus count
 * (ties alphabetical).  File format (text, one word a line, line i = id i):
 * "word count\n".  Lookups of unknown words return VOCAB_UNK and are
 * recorded so the caller can report them (vocab_report_unknown). */
#define VOCAB_UNK 0
#define VOCAB_SOS 1
#define VOCAB_EOS 2

typedef struct {
    int n;          /* number of words, specials included */
    int words_cap;  /* allocated entries of words/counts */
    char **words;   /* (n) */
    long *counts;   /* (n) corpus counts (0 for the specials) */
    int *table;     /* open-addressing hash: word index or -1 */
    int cap;        /* table size (power of two) */
    int frozen;     /* 1 after vocab_finish / vocab_load */
    /* unknown words met by vocab_id */
    int n_unknown, unknown_cap;
    char **unknown;
    long *unknown_count;
} text_vocab;

/* Start an empty vocabulary being built (holds the three specials). */
int vocab_init(text_vocab *v);
/* While building: count one occurrence of word (added if new).  0 or -1 (oom,
 * an empty word, a word with whitespace or longer than TEXT_MAX_WORD-1). */
int vocab_count(text_vocab *v, const char *word);
/* Freeze: drop words seen fewer than min_count times, sort as described. */
int vocab_finish(text_vocab *v, long min_count);
/* Id of word (frozen vocabulary); VOCAB_UNK if absent, which is recorded. */
int vocab_id(text_vocab *v, const char *word);
/* Id without recording (const); -1 if absent. */
int vocab_find(const text_vocab *v, const char *word);
/* Print "name: N unknown words (M occurrences): w1 (c1), w2 (c2), ..." (up
 * to 20 words, most frequent first) to f when there are any; returns N. */
int vocab_report_unknown(const text_vocab *v, FILE *f, const char *name);
int vocab_save(const text_vocab *v, const char *path); /* atomic */
/* Load and validate (the specials at 0..2, no duplicates, no empty or
 * malformed lines, counts >= 0). */
int vocab_load(text_vocab *v, const char *path);
void vocab_free(text_vocab *v);

/* The T2M evaluator's token sequence: "sos", up to max_len (20) tokens,
 * "eos", padded with "unk" to max_len + 2.  ids, pos (max_len + 2).  A word
 * missing from the vocabulary becomes unk with class OTHER (the
 * WordVectorizer rule).  Returns sent_len (tokens before the padding). */
int text_t2m_sequence(int *ids, int *pos, text_vocab *v, const text_token *tok, int n_tok,
                      int max_len);

#endif
