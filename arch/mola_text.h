/* mola_text.h — the caption tokenizer, lexicon and lemmatiser of the built-in
 * text encoder, shared by both engines (doc/text.md "Tokens").
 *
 * A caption becomes lower-case words, each with a part-of-speech tag from a
 * small built-in lexicon and the T2M WordVectorizer's POS class (the VIP
 * lists first, then the tag), nouns and verbs lemmatised as spaCy does for
 * HumanML3D's caption files.  The float reference (ref/text/text.c text_tokenize)
 * and the integer port (the device's caption-driven program) call this one
 * code, so both engines read the same tokens.
 *
 * C99, no floating point, no malloc, no locale: a letter is an ASCII letter
 * (the C locale's isalpha), any other byte (digits, punctuation, bytes >= 128
 * of UTF-8) separates words.  No static state: reentrant.
 */
#ifndef MOLA_TEXT_ARCH_H
#define MOLA_TEXT_ARCH_H

#include <stddef.h>
#include <stdint.h>

#define MOLA_TEXT_MAX_WORD 48   /* bytes of a token's word, NUL included */
#define MOLA_TEXT_MAX_TOKENS 22 /* the text encoder's sequence: sos, <= 20 words, eos */
#define MOLA_TEXT_SCAN_TOKENS 64 /* words mola_text_caption_ids tokenises (and counts) at most */

/* The T2M evaluator's POS classes (models/evaluator_wrapper.py's POS_enumerator order). */
enum {
    MOLA_POS_VERB = 0, MOLA_POS_NOUN, MOLA_POS_DET, MOLA_POS_ADP, MOLA_POS_NUM, MOLA_POS_AUX,
    MOLA_POS_PRON, MOLA_POS_ADJ, MOLA_POS_ADV, MOLA_POS_LOC_VIP, MOLA_POS_BODY_VIP, MOLA_POS_OBJ_VIP,
    MOLA_POS_ACT_VIP, MOLA_POS_DESC_VIP, MOLA_POS_OTHER,
    MOLA_POS_N_CLASSES /* 15 */
};

/* The universal POS tags the tokenizer gives; 0..8 equal the classes VERB..ADV. */
enum {
    MOLA_TAG_VERB = 0, MOLA_TAG_NOUN, MOLA_TAG_DET, MOLA_TAG_ADP, MOLA_TAG_NUM, MOLA_TAG_AUX,
    MOLA_TAG_PRON, MOLA_TAG_ADJ, MOLA_TAG_ADV, MOLA_TAG_CCONJ, MOLA_TAG_SCONJ, MOLA_TAG_PART,
    MOLA_TAG_N /* 12 */
};

typedef struct {
    char word[MOLA_TEXT_MAX_WORD]; /* lower case; lemma for nouns and verbs; NUL-terminated */
    uint8_t tag;                   /* MOLA_TAG_* */
    uint8_t pos;                   /* MOLA_POS_* (mola_text_pos_class(word, tag)) */
} mola_text_token;

/* "VERB" .. "PART"; "X" for out of range. */
const char *mola_text_tag_name(int tag);
/* 0..4 for the VIP list holding word (Loc, Body, Obj, Act, Desc), -1 if none (exact match). */
int mola_text_vip_list(const char *word);
/* The WordVectorizer rule: the VIP class of word if it is on a VIP list, else the class of
 * the tag (VERB..ADV), MOLA_POS_OTHER for CCONJ / SCONJ / PART / out of range. */
int mola_text_pos_class(const char *word, int tag);

/* Lemma of a lower-case word (NUL-terminated, any length; the first MOLA_TEXT_MAX_WORD-1
 * bytes are read): irregular forms (ran -> run, feet -> foot as spaCy has it), -ies/-es/-s,
 * -ing and -ed with e-restoration and undoubling (jogging -> jog, dancing -> dance,
 * stopped -> stop), kept only when the result is a known word; otherwise the word itself.
 * "left" is never lemmatised (HumanML3D keeps it).  out has MOLA_TEXT_MAX_WORD bytes. */
void mola_text_lemma(char *out, const char *word);
/* 1 when the lexicon (or a VIP list) knows the lower-case word or its lemma. */
int mola_text_word_known(const char *word);

/* Tokenise caption (len bytes, or up to its first NUL): remove '-', lower-case, split on
 * anything that is not an ASCII letter (an apostrophe drops the rest of its word:
 * "person's" -> "person", "don't" -> "do"), tag each word from the lexicon (a word that
 * can be a noun or a verb is a NOUN after a determiner, adjective, number or possessive,
 * else a VERB; unknown words: ADV when ending in -ly, VERB in -ing / -ed, else NOUN) and
 * lemmatise nouns and verbs.  Writes at most max_tokens tokens (later words are dropped;
 * max_tokens >= 0) and returns the number written.  Words longer than
 * MOLA_TEXT_MAX_WORD-1 bytes are truncated.  *n_words (may be NULL): every word of the
 * caption, written or not. */
int mola_text_tokenize(mola_text_token *out, int max_tokens, const char *caption, size_t len, long *n_words);

/* vocab: the words in id order, each NUL-terminated, size bytes in all
 * ("unk\0sos\0eos\0walk\0...").  Id of word, or -1 (also for a word only reached past
 * size).  Linear scan: about size byte comparisons per lookup. */
int mola_text_vocab_find(const char *vocab, size_t size, const char *word);

/* The text encoder's input, as ref/text/textenc.c textenc_sequence() makes it: ids[0] = 1 (sos),
 * the ids of the first L-2 tokens, 2 (eos), padded with 0 (unk) to L; pos[i] = the class of
 * each word token, MOLA_POS_OTHER for sos, eos, padding and a word missing from vocab (read
 * as unk, the WordVectorizer rule).  Returns the sequence length (tokens before the padding,
 * n + 2).  *n_unk (may be NULL): words read as unk; *n_words (may be NULL): the caption's
 * words (all of them, see mola_text_tokenize).  ids, pos (L); 3 <= L <= MOLA_TEXT_SCAN_TOKENS + 2
 * (else -1).  Stack: MOLA_TEXT_SCAN_TOKENS tokens (3.2 KiB). */
int mola_text_caption_ids(int32_t *ids, int32_t *pos, int L, const char *caption, size_t len, const char *vocab,
                          size_t vocab_size, int *n_unk, long *n_words);

#endif
