/* mola_text.c — the caption tokenizer, lexicon and lemmatiser (mola_text.h).
 *
 * The lexicon is kept as the readable space-separated word lists below and
 * searched by a linear scan (no table built at run time: no static state, no
 * RAM): about 7 KB of list bytes per lookup, a few lookups per word — some
 * 10^5 instructions for a 20-word caption on a microcontroller, against the
 * 10^9 of a generation.  Only memcmp / memcpy / memset of the C library are
 * used (doc/porting.md "What the library needs").
 */
#include "mola_text.h"

#include <string.h>

/* ---- bytes ------------------------------------------------------------- */

/* Length of s, capped at MOLA_TEXT_MAX_WORD: every word here is shorter, so a longer string
 * matches none of them.  (Bounded, so the compiler does not make it a call of strlen, which
 * the library does not need: doc/porting.md "What the library needs".) */
static size_t text_len(const char *s)
{
    size_t n = 0;
    while (n < MOLA_TEXT_MAX_WORD && s[n]) n++;
    return n;
}

static int text_eq(const char *a, const char *b)
{
    size_t n = text_len(a);
    return n == text_len(b) && !memcmp(a, b, n);
}

/* ASCII only: the C locale's isalpha / tolower, whatever the platform's locale */
static int is_letter(unsigned char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z'); }
static char lower(unsigned char c) { return (char)(c >= 'A' && c <= 'Z' ? c + ('a' - 'A') : c); }

/* copy the first n bytes of s into out (MOLA_TEXT_MAX_WORD bytes), NUL-terminated, n capped */
static void copy_word(char *out, const char *s, size_t n)
{
    if (n >= MOLA_TEXT_MAX_WORD) n = MOLA_TEXT_MAX_WORD - 1;
    memcpy(out, s, n);
    out[n] = 0;
}

/* 1 when word (n bytes) is one of the space-separated words of list */
static int in_list(const char *list, const char *word, size_t n)
{
    if (n == 0) return 0;
    for (const char *p = list; *p;) {
        size_t k = 0;
        while (p[k] && p[k] != ' ') k++;
        if (k == n && !memcmp(p, word, n)) return 1;
        if (!p[k]) break;
        p += k + 1;
    }
    return 0;
}

/* ---- tags, POS classes and the VIP lists of the T2M WordVectorizer ------ */

static const char *const TAG_NAMES[MOLA_TAG_N] = {"VERB", "NOUN", "DET", "ADP",   "NUM",   "AUX",
                                                  "PRON", "ADJ",  "ADV", "CCONJ", "SCONJ", "PART"};

/* the text-to-motion word_vectorizer's lists (utils/word_vectorizer.py of T2M) */
static const char *const VIP_LISTS[5] = {
    /* Loc_VIP */
    "left right clockwise counterclockwise anticlockwise forward back backward up down straight curve",
    /* Body_VIP */
    "arm chin foot feet face hand mouth leg waist eye knee shoulder thigh",
    /* Obj_VIP */
    "stair dumbbell chair window floor car ball handrail baseball basketball",
    /* Act_VIP */
    ("walk run swing pick bring kick put squat throw hop dance jump turn stumble dance stop sit lift "
     "lower raise wash stand kneel stroll rub bend balance flap jog shuffle lean rotate spin spread climb"),
    /* Desc_VIP */
    "slowly carefully fast careful slow quickly happy angry sad happily angrily sadly"};

const char *mola_text_tag_name(int tag) { return tag >= 0 && tag < MOLA_TAG_N ? TAG_NAMES[tag] : "X"; }

static int vip_of(const char *word, size_t n)
{
    for (int i = 0; i < 5; i++)
        if (in_list(VIP_LISTS[i], word, n)) return i;
    return -1;
}

int mola_text_vip_list(const char *word) { return vip_of(word, text_len(word)); }

int mola_text_pos_class(const char *word, int tag)
{
    int vip = mola_text_vip_list(word);
    if (vip >= 0) return MOLA_POS_LOC_VIP + vip;
    return tag >= MOLA_TAG_VERB && tag <= MOLA_TAG_ADV ? tag : MOLA_POS_OTHER;
}

/* ---- the lexicon ------------------------------------------------------- */
/* Tag masks; a word may have several (NOUN|VERB is resolved by context). */
enum { L_VERB = 1, L_NOUN = 2, L_DET = 4, L_ADP = 8, L_NUM = 16, L_AUX = 32, L_PRON = 64,
       L_ADJ = 128, L_ADV = 256, L_CCONJ = 512, L_SCONJ = 1024, L_PART = 2048, L_POSS = 4096 };

static const struct {
    int mask;
    const char *words;
} LEXICON[] = {
    {L_DET, "a an the this that these those each every some any another all no either neither"},
    {L_DET | L_PRON, "both"},
    {L_ADP, "in on at to from for with by of over under into onto through across along towards toward "
            "behind above below beside besides about after before between against like near past "
            "upon within without during throughout beneath among via per around off out"},
    {L_NUM, "one two three four five six seven eight nine ten eleven twelve twenty hundred"},
    {L_AUX, "is are was were be been being am has have had does did can could will would should may "
            "might must shall"},
    {L_PRON, "he she it they him them himself herself itself themselves someone something somebody "
             "anyone anything everything nothing who whom which what i you we me us"},
    {L_PRON | L_POSS, "his her its their my your our"},
    {L_CCONJ, "and or but nor"},
    {L_SCONJ, "while as if because until though although since when whilst"},
    {L_PART, "not"},
    {L_ADV, "then again very back forward forwards away slowly quickly carefully fast also still "
            "together once twice thrice repeatedly briefly sideways backwards upward upwards downward "
            "downwards quite really just only almost slightly rapidly gently gradually continuously "
            "constantly finally later soon here there where how now too so even ever never always far "
            "apart aside ahead overhead outward inward outwards inwards up down clockwise "
            "counterclockwise anticlockwise happily angrily sadly first afterwards simultaneously "
            "alternately vigorously energetically steadily casually quietly loudly suddenly briskly leisurely "
            "deeply"},
    {L_ADJ | L_ADV, "overhand underhand"},
    {L_ADJ, "left right big small large little high low other wide narrow quick slow happy sad angry "
            "careful long short full half several same entire whole straight front upper next last "
            "previous few many much more most circular heavy light imaginary invisible deep tall ready "
            "open closed different single double various high low diagonal easy friendly"},
    {L_NOUN, "person man woman guy lady boy girl child kid human figure body arm hand leg foot head "
             "knee shoulder hip waist chest torso elbow wrist finger toe chin face mouth eye thigh neck "
             "ankle heel side direction ground floor ball chair stair time motion movement position "
             "place line way air spot room object box table wall door car window handrail dumbbell "
             "baseball basketball rope pose posture stance distance degree angle path square pattern "
             "center centre middle jack pushup situp curve clock weight bar beam fist moment quarter second "
             "hello ninety"},
    {L_NOUN | L_VERB,
     "walk run jog jump hop skip leap turn spin twist wave kick punch squat bow lean stretch reach "
     "swing shake clap throw catch step march stomp pace dance balance stumble fall trip slip move "
     "start stop end finish play look face circle point hug roll slide rest lunge flip dodge drink "
     "salute brush cross touch hit drop toss wipe pass shoot lap pause lift rub climb crawl lower "
     "kneel sit stand seat jab strike dash race retreat loop halt twirl wind box"},
    {L_VERB, "rotate pivot crouch rise raise bend extend pick put place hold carry bring push pull drag "
             "stamp tiptoe shuffle stroll stride sway rock bounce go come begin continue keep repeat "
             "return make take get use perform do grab tilt nod glide swim fly gesture scratch dribble "
             "lie lay wait stay remain appear seem try want sidestep straighten flap spread wash open "
             "close stagger limp duck bend"},
};
#define N_LEXICON (sizeof LEXICON / sizeof LEXICON[0])

/* Tag mask of a word (n bytes): the union of its lists; every VIP word is
 * known too: body and object words are nouns, actions verbs (descriptions and
 * locations are already listed as adverbs or adjectives). */
static int lex_mask_n(const char *w, size_t n)
{
    int m = 0;
    if (n >= 24) return 0; /* no list word is that long */
    for (size_t i = 0; i < N_LEXICON; i++)
        if (in_list(LEXICON[i].words, w, n)) m |= LEXICON[i].mask;
    if (in_list(VIP_LISTS[1], w, n) || in_list(VIP_LISTS[2], w, n)) m |= L_NOUN;
    if (in_list(VIP_LISTS[3], w, n)) m |= L_VERB;
    return m;
}

static int lex_mask(const char *w) { return lex_mask_n(w, text_len(w)); }

static int known_word(const char *w)
{
    size_t n = text_len(w);
    return lex_mask_n(w, n) != 0 || vip_of(w, n) >= 0;
}

/* ---- lemmas ------------------------------------------------------------ */

static const char *const IRREGULAR[][2] = {
    {"ran", "run"}, {"feet", "foot"}, {"stood", "stand"}, {"sat", "sit"}, {"threw", "throw"},
    {"thrown", "throw"}, {"brought", "bring"}, {"bent", "bend"}, {"spun", "spin"},
    {"knelt", "kneel"}, {"took", "take"}, {"taken", "take"}, {"went", "go"}, {"gone", "go"},
    {"came", "come"}, {"fell", "fall"}, {"fallen", "fall"}, {"held", "hold"}, {"began", "begin"},
    {"begun", "begin"}, {"swung", "swing"}, {"rose", "rise"}, {"risen", "rise"}, {"lay", "lie"},
    {"caught", "catch"}, {"made", "make"}, {"got", "get"}, {"kept", "keep"}, {"leapt", "leap"},
    {"men", "man"}, {"women", "woman"}, {"children", "child"}, {"stepped", "step"},
    {"stairs", "stair"}, {"lying", "lie"}, {"dove", "dive"}, {"did", "do"}, {"done", "do"},
    {"does", "do"}, {"goes", "go"}, {"flew", "fly"}, {"hit", "hit"}, {"put", "put"},
    /* the suffix rules would find a shorter known word first ("to", "us") */
    {"toes", "toe"}, {"using", "use"}};

/* Try w[0..keep) + suffix; when it is a known word copy it into out and return 1. */
static int try_base(char *out, const char *w, size_t keep, const char *suffix)
{
    char buf[MOLA_TEXT_MAX_WORD];
    size_t s = text_len(suffix);
    if (keep == 0 || keep + s >= sizeof buf) return 0;
    memcpy(buf, w, keep);
    memcpy(buf + keep, suffix, s + 1);
    if (!known_word(buf)) return 0;
    memcpy(out, buf, keep + s + 1);
    return 1;
}

/* 1 when the word w (n bytes) ends with suf and is longer than it */
static int ends(const char *w, size_t n, const char *suf)
{
    size_t k = text_len(suf);
    return n > k && !memcmp(w + n - k, suf, k);
}

void mola_text_lemma(char *out, const char *word)
{
    size_t n = 0;
    while (n < MOLA_TEXT_MAX_WORD - 1 && word[n]) n++;
    copy_word(out, word, n);
    if (text_eq(out, "left")) return; /* HumanML3D keeps "left" (not "leave") */
    for (size_t i = 0; i < sizeof IRREGULAR / sizeof IRREGULAR[0]; i++)
        if (text_eq(out, IRREGULAR[i][0])) {
            copy_word(out, IRREGULAR[i][1], text_len(IRREGULAR[i][1]));
            return;
        }
    if (known_word(out)) return;
    char w[MOLA_TEXT_MAX_WORD];
    memcpy(w, out, n + 1);
    if (ends(w, n, "ies") && try_base(out, w, n - 3, "y")) return;
    if (ends(w, n, "es") && try_base(out, w, n - 2, "")) return;
    if (ends(w, n, "s") && !ends(w, n, "ss") && try_base(out, w, n - 1, "")) return;
    if (ends(w, n, "ing") && n > 4) {
        if (try_base(out, w, n - 3, "")) return;
        if (try_base(out, w, n - 3, "e")) return;
        if (n > 5 && w[n - 4] == w[n - 5] && try_base(out, w, n - 4, "")) return; /* jogging */
        if (w[n - 4] == 'y' && try_base(out, w, n - 4, "ie")) return;          /* lying */
    }
    if (ends(w, n, "ied") && try_base(out, w, n - 3, "y")) return;
    if (ends(w, n, "ed") && n > 3) {
        if (try_base(out, w, n - 2, "")) return;
        if (try_base(out, w, n - 1, "")) return;                                   /* raised */
        if (n > 4 && w[n - 3] == w[n - 4] && try_base(out, w, n - 3, "")) return; /* stopped */
    }
}

int mola_text_word_known(const char *word)
{
    char base[MOLA_TEXT_MAX_WORD];
    if (known_word(word)) return 1;
    mola_text_lemma(base, word);
    return known_word(base);
}

/* ---- tokenising -------------------------------------------------------- */

/* Tag of the word w (mask m) given the context mask prev_mask; lemma gets the
 * token's word (the lemma for nouns and verbs, as spaCy gives it). */
static int choose_tag(char *lemma, const char *w, int m, int prev_mask)
{
    char base[MOLA_TEXT_MAX_WORD];
    size_t n = text_len(w);
    mola_text_lemma(base, w);
    int inflected = !text_eq(base, w);
    if (inflected && !m) {
        /* an inflected form takes the noun/verb readings of its lemma */
        int mb = lex_mask(base);
        m = (mb & (L_NOUN | L_VERB)) ? mb & (L_NOUN | L_VERB) : mb;
    }
    copy_word(lemma, w, n);
    if (!m) {
        if (ends(w, n, "ly") && n > 2) return MOLA_TAG_ADV;
        if (n > 4 && (ends(w, n, "ing") || ends(w, n, "ed"))) return MOLA_TAG_VERB;
        return MOLA_TAG_NOUN;
    }
    int tag;
    if ((m & L_NOUN) && (m & L_VERB)) tag = prev_mask & (L_DET | L_ADJ | L_NUM | L_POSS | L_ADP) ? MOLA_TAG_NOUN : MOLA_TAG_VERB;
    else if (m & L_VERB) tag = MOLA_TAG_VERB;
    else if (m & L_NOUN) tag = MOLA_TAG_NOUN;
    else if (m & L_AUX) tag = MOLA_TAG_AUX;
    else if (m & L_DET) tag = MOLA_TAG_DET;
    else if (m & L_PRON) tag = MOLA_TAG_PRON;
    else if (m & L_ADP) tag = MOLA_TAG_ADP;
    else if (m & L_NUM) tag = MOLA_TAG_NUM;
    else if (m & L_ADV) tag = MOLA_TAG_ADV;
    else if (m & L_ADJ) tag = MOLA_TAG_ADJ;
    else if (m & L_CCONJ) tag = MOLA_TAG_CCONJ;
    else if (m & L_SCONJ) tag = MOLA_TAG_SCONJ;
    else tag = MOLA_TAG_PART;
    /* spaCy lemmatises nouns and verbs only (and HumanML3D keeps "left") */
    if ((tag == MOLA_TAG_NOUN || tag == MOLA_TAG_VERB) && inflected) copy_word(lemma, base, text_len(base));
    return tag;
}

/* Read one word starting at the letter *pp (before end): letters lower-cased,
 * '-' removed, an apostrophe ends the word's letters ("person's" -> "person",
 * "doesn't" -> "does": spaCy's split), at most MOLA_TEXT_MAX_WORD-1 bytes kept.
 * Advances *pp past the word; returns its length. */
static size_t read_word(char *w, const char **pp, const char *end)
{
    const char *p = *pp;
    size_t n = 0;
    int cut = 0;
    for (; p < end && *p; p++) {
        unsigned char c = (unsigned char)*p;
        if (c == '-') continue; /* HumanML3D removes '-' before tagging */
        if (c == '\'') {
            unsigned char next = p + 1 < end ? (unsigned char)p[1] : 0;
            if (!cut && n > 1 && w[n - 1] == 'n' && lower(next) == 't') n--;
            cut = 1;
        } else if (!is_letter(c))
            break;
        if (!cut && c != '\'' && n + 1 < MOLA_TEXT_MAX_WORD) w[n++] = lower(c);
    }
    w[n] = 0;
    *pp = p;
    return n;
}

int mola_text_tokenize(mola_text_token *out, int max_tokens, const char *caption, size_t len, long *n_words)
{
    long count = 0;
    int written = 0, prev_mask = 0;
    const char *p = caption, *end = caption + len;
    while (p < end && *p) {
        while (p < end && *p && !is_letter((unsigned char)*p)) p++; /* skip to a letter */
        if (p == end || !*p) break;
        char w[MOLA_TEXT_MAX_WORD];
        if (read_word(w, &p, end) == 0) continue;
        int m = lex_mask(w);
        if (written < max_tokens) {
            mola_text_token *t = &out[written++];
            t->tag = (uint8_t)choose_tag(t->word, w, m, prev_mask);
            t->pos = (uint8_t)mola_text_pos_class(t->word, t->tag);
        }
        /* noun-phrase context for the next word: after a determiner, number,
         * possessive or a preposition other than "to", kept across adjectives
         * and adverbs ("a counterclockwise circle") */
        if (m & (L_DET | L_NUM | L_POSS) || ((m & L_ADP) && !text_eq(w, "to")))
            prev_mask = L_DET;
        else if (!((m & (L_ADJ | L_ADV)) && !(m & (L_NOUN | L_VERB)) && prev_mask == L_DET))
            prev_mask = m ? m : L_NOUN;
        count++;
    }
    if (n_words) *n_words = count;
    return written;
}

/* ---- vocabulary and the encoder's sequence ------------------------------ */

int mola_text_vocab_find(const char *vocab, size_t size, const char *word)
{
    size_t i = 0;
    int id = 0;
    while (i < size) {
        /* compare the vocab word at i with word byte by byte, up to the vocab word's NUL */
        size_t k = 0;
        while (i + k < size && vocab[i + k] && vocab[i + k] == word[k]) k++;
        const int same = i + k < size && !vocab[i + k] && !word[k];
        while (i + k < size && vocab[i + k]) k++;
        if (i + k == size) return -1; /* the last word has no NUL inside size */
        if (same && k > 0) return id;
        i += k + 1;
        id++;
    }
    return -1;
}

int mola_text_caption_ids(int32_t *ids, int32_t *pos, int L, const char *caption, size_t len, const char *vocab,
                          size_t vocab_size, int *n_unk, long *n_words)
{
    enum { UNK = 0, SOS = 1, EOS = 2 }; /* the vocab's first three words (ref/text/textenc.c checks them) */
    mola_text_token tok[MOLA_TEXT_SCAN_TOKENS];
    if (L < 3 || L > MOLA_TEXT_SCAN_TOKENS + 2) return -1;
    /* the tags of a word depend on the words before it only: reading L-2 gives the same tokens */
    int n = mola_text_tokenize(tok, L - 2, caption, len, n_words), unk = 0;
    ids[0] = SOS;
    pos[0] = MOLA_POS_OTHER;
    for (int i = 0; i < n; i++) {
        int id = mola_text_vocab_find(vocab, vocab_size, tok[i].word);
        ids[1 + i] = id < 0 ? UNK : id;
        pos[1 + i] = id < 0 ? MOLA_POS_OTHER : tok[i].pos;
        unk += id < 0;
    }
    ids[n + 1] = EOS;
    pos[n + 1] = MOLA_POS_OTHER;
    for (int i = n + 2; i < L; i++) {
        ids[i] = UNK;
        pos[i] = MOLA_POS_OTHER;
    }
    if (n_unk) *n_unk = unk;
    return n + 2;
}
