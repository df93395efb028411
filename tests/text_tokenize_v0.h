/* text_tokenize_v0.h — the float reference's tokenizer, lexicon and lemmatiser as they were
 * before the shared C99 one (arch/mola_text.c) replaced them (ref/text/text.c of main 35c6b15,
 * functions renamed v0_* and made static).  Kept only as the oracle of tests/test_text.c and
 * tests/fuzz/fuzz_tokenizer.c: the shared tokenizer must give these tokens on every caption.
 * Include it in one translation unit (it has static state: the lexicon hash). */
#ifndef MOLA_TEXT_TOKENIZE_V0_H
#define MOLA_TEXT_TOKENIZE_V0_H
#include <ctype.h>
#include <stdio.h>
#include <string.h>

#include "text/text.h"

/* ---- POS classes and the VIP lists of the T2M WordVectorizer ----------- */

static const char *const POS_NAMES[POS_N_CLASSES] = {
    "VERB", "NOUN", "DET", "ADP", "NUM", "AUX", "PRON", "ADJ", "ADV",
    "Loc_VIP", "Body_VIP", "Obj_VIP", "Act_VIP", "Desc_VIP", "OTHER"};

/* spec evaluator.md / the text-to-motion word_vectorizer (checked against it) */
static const char *const VIP_LISTS[5] = {
    /* Loc_VIP */
    "left right clockwise counterclockwise anticlockwise forward back backward up down straight curve",
    /* Body_VIP */
    "arm chin foot feet face hand mouth leg waist eye knee shoulder thigh",
    /* Obj_VIP */
    "stair dumbbell chair window floor car ball handrail baseball basketball",
    /* Act_VIP */
    "walk run swing pick bring kick put squat throw hop dance jump turn stumble dance stop sit lift "
    "lower raise wash stand kneel stroll rub bend balance flap jog shuffle lean rotate spin spread climb",
    /* Desc_VIP */
    "slowly carefully fast careful slow quickly happy angry sad happily angrily sadly"};

static const char *v0_pos_name(int c) { return c >= 0 && c < POS_N_CLASSES ? POS_NAMES[c] : "OTHER"; }

static int v0_pos_of_tag(const char *tag)
{
    for (int c = 0; c < POS_N_CLASSES; c++)
        if (!strcmp(tag, POS_NAMES[c])) return c;
    return POS_OTHER;
}

/* 1 when word is one of the space-separated words of list */
static int in_list(const char *list, const char *word)
{
    size_t n = strlen(word);
    if (n == 0) return 0;
    for (const char *p = list; *p;) {
        const char *e = strchr(p, ' ');
        size_t k = e ? (size_t)(e - p) : strlen(p);
        if (k == n && !memcmp(p, word, n)) return 1;
        if (!e) break;
        p = e + 1;
    }
    return 0;
}

static int v0_vip_list(const char *word)
{
    for (int i = 0; i < 5; i++)
        if (in_list(VIP_LISTS[i], word)) return i;
    return -1;
}

static int v0_pos_class(const char *word, const char *tag)
{
    int vip = v0_vip_list(word);
    return vip >= 0 ? POS_LOC_VIP + vip : v0_pos_of_tag(tag);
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

/* Lexicon hash: built once (text functions are called from one thread first). */
#define LEX_CAP 2048
static struct {
    char word[24];
    int mask;
} lex_table[LEX_CAP];
static int lex_ready = 0;

static unsigned hash_str(const char *s)
{
    unsigned h = 2166136261u;
    for (; *s; s++) h = (h ^ (unsigned char)*s) * 16777619u;
    return h;
}

static void lex_add(const char *w, size_t n, int mask)
{
    char buf[24];
    if (n == 0 || n >= sizeof buf) return;
    memcpy(buf, w, n);
    buf[n] = 0;
    unsigned h = hash_str(buf) & (LEX_CAP - 1);
    while (lex_table[h].word[0] && strcmp(lex_table[h].word, buf)) h = (h + 1) & (LEX_CAP - 1);
    if (!lex_table[h].word[0]) memcpy(lex_table[h].word, buf, n + 1);
    lex_table[h].mask |= mask;
}

static void lex_add_list(const char *list, int mask)
{
    for (const char *p = list; *p;) {
        const char *e = strchr(p, ' ');
        size_t k = e ? (size_t)(e - p) : strlen(p);
        lex_add(p, k, mask);
        if (!e) break;
        p = e + 1;
    }
}

static void lex_init(void)
{
    if (lex_ready) return;
    for (size_t i = 0; i < sizeof LEXICON / sizeof LEXICON[0]; i++)
        lex_add_list(LEXICON[i].words, LEXICON[i].mask);
    /* every VIP word is known: body and object words are nouns, actions
     * nouns/verbs, descriptions adverbs or adjectives (already listed) */
    lex_add_list(VIP_LISTS[1], L_NOUN);
    lex_add_list(VIP_LISTS[2], L_NOUN);
    lex_add_list(VIP_LISTS[3], L_VERB);
    lex_ready = 1;
}

static int lex_mask(const char *w)
{
    lex_init();
    if (strlen(w) >= 24) return 0;
    unsigned h = hash_str(w) & (LEX_CAP - 1);
    while (lex_table[h].word[0]) {
        if (!strcmp(lex_table[h].word, w)) return lex_table[h].mask;
        h = (h + 1) & (LEX_CAP - 1);
    }
    return 0;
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

static int known_word(const char *w) { return lex_mask(w) != 0 || v0_vip_list(w) >= 0; }

/* Try candidate base + suffix; on success copy it into out and return 1. */
static int try_base(char *out, const char *w, size_t keep, const char *suffix)
{
    char buf[TEXT_MAX_WORD];
    size_t s = strlen(suffix);
    if (keep == 0 || keep + s >= sizeof buf) return 0;
    memcpy(buf, w, keep);
    memcpy(buf + keep, suffix, s + 1);
    if (!known_word(buf)) return 0;
    memcpy(out, buf, keep + s + 1);
    return 1;
}

static void v0_lemma(char *out, const char *word)
{
    size_t n = strlen(word);
    if (n >= TEXT_MAX_WORD) n = TEXT_MAX_WORD - 1;
    memcpy(out, word, n);
    out[n] = 0;
    if (!strcmp(out, "left")) return; /* HumanML3D keeps "left" (not "leave") */
    for (size_t i = 0; i < sizeof IRREGULAR / sizeof IRREGULAR[0]; i++)
        if (!strcmp(out, IRREGULAR[i][0])) {
            snprintf(out, TEXT_MAX_WORD, "%s", IRREGULAR[i][1]);
            return;
        }
    if (known_word(out)) return;
    char w[TEXT_MAX_WORD];
    memcpy(w, out, n + 1);
#define ENDS(suf) (n > strlen(suf) && !strcmp(w + n - strlen(suf), suf))
    if (ENDS("ies") && try_base(out, w, n - 3, "y")) return;
    if (ENDS("es") && try_base(out, w, n - 2, "")) return;
    if (ENDS("s") && !ENDS("ss") && try_base(out, w, n - 1, "")) return;
    if (ENDS("ing") && n > 4) {
        if (try_base(out, w, n - 3, "")) return;
        if (try_base(out, w, n - 3, "e")) return;
        if (n > 5 && w[n - 4] == w[n - 5] && try_base(out, w, n - 4, "")) return; /* jogging */
        if (w[n - 4] == 'y' && try_base(out, w, n - 4, "ie")) return;          /* lying */
    }
    if (ENDS("ied") && try_base(out, w, n - 3, "y")) return;
    if (ENDS("ed") && n > 3) {
        if (try_base(out, w, n - 2, "")) return;
        if (try_base(out, w, n - 1, "")) return; /* raised */
        if (n > 4 && w[n - 3] == w[n - 4] && try_base(out, w, n - 3, "")) return; /* stopped */
    }
#undef ENDS
}

static int v0_word_known(const char *word)
{
    char base[TEXT_MAX_WORD];
    if (known_word(word)) return 1;
    v0_lemma(base, word);
    return known_word(base);
}

/* ---- tokenising -------------------------------------------------------- */

static void set_token(text_token *t, const char *word, const char *tag)
{
    snprintf(t->word, sizeof t->word, "%s", word);
    snprintf(t->tag, sizeof t->tag, "%s", tag);
    t->pos = v0_pos_class(t->word, t->tag);
}

/* Tag of one word given the previous word's mask (context for NOUN|VERB). */
static const char *choose_tag(char *lemma, const char *w, int prev_mask)
{
    int m = lex_mask(w);
    char base[TEXT_MAX_WORD];
    v0_lemma(base, w);
    int inflected = strcmp(base, w) != 0;
    if (inflected && !m) {
        /* an inflected form takes the noun/verb readings of its lemma */
        int mb = lex_mask(base);
        m = (mb & (L_NOUN | L_VERB)) ? mb & (L_NOUN | L_VERB) : mb;
    }
    snprintf(lemma, TEXT_MAX_WORD, "%s", w);
    if (!m) {
        size_t n = strlen(w);
        if (n > 2 && !strcmp(w + n - 2, "ly")) return "ADV";
        if (n > 4 && (!strcmp(w + n - 3, "ing") || !strcmp(w + n - 2, "ed"))) return "VERB";
        return "NOUN";
    }
    const char *tag;
    if ((m & L_NOUN) && (m & L_VERB)) {
        int after_det = prev_mask & (L_DET | L_ADJ | L_NUM | L_POSS | L_ADP);
        tag = after_det ? "NOUN" : "VERB";
    } else if (m & L_VERB) tag = "VERB";
    else if (m & L_NOUN) tag = "NOUN";
    else if (m & L_AUX) tag = "AUX";
    else if (m & L_DET) tag = "DET";
    else if (m & L_PRON) tag = "PRON";
    else if (m & L_ADP) tag = "ADP";
    else if (m & L_NUM) tag = "NUM";
    else if (m & L_ADV) tag = "ADV";
    else if (m & L_ADJ) tag = "ADJ";
    else if (m & L_CCONJ) tag = "CCONJ";
    else if (m & L_SCONJ) tag = "SCONJ";
    else tag = "PART";
    /* spaCy lemmatises nouns and verbs only (and HumanML3D keeps "left") */
    if ((!strcmp(tag, "NOUN") || !strcmp(tag, "VERB")) && inflected) snprintf(lemma, TEXT_MAX_WORD, "%s", base);
    return tag;
}

static int v0_tokenize(text_token *out, int max_tokens, const char *caption)
{
    int count = 0, prev_mask = 0;
    const char *p = caption;
    while (*p) {
        /* skip to a letter */
        while (*p && !isalpha((unsigned char)*p)) p++;
        if (!*p) break;
        char w[TEXT_MAX_WORD];
        size_t n = 0;
        int cut = 0;
        for (; *p; p++) {
            unsigned char c = (unsigned char)*p;
            if (c == '-') continue; /* HumanML3D removes '-' before tagging */
            if (c == '\'') {
                /* "person's" -> "person"; "doesn't" -> "does" (spaCy's split) */
                if (!cut && n > 1 && w[n - 1] == 'n' && tolower((unsigned char)p[1]) == 't') n--;
                cut = 1;
            }
            else if (!isalpha(c)) break;
            if (!cut && c != '\'' && n + 1 < sizeof w) w[n++] = (char)tolower(c);
        }
        w[n] = 0;
        if (n == 0) continue;
        char lemma[TEXT_MAX_WORD];
        const char *tag = choose_tag(lemma, w, prev_mask);
        if (count < max_tokens) set_token(&out[count], lemma, tag);
        /* noun-phrase context for the next word: after a determiner, number,
         * possessive or a preposition other than "to", kept across adjectives
         * and adverbs ("a counterclockwise circle") */
        int m = lex_mask(w);
        if (m & (L_DET | L_NUM | L_POSS) || ((m & L_ADP) && strcmp(w, "to")))
            prev_mask = L_DET;
        else if (!((m & (L_ADJ | L_ADV)) && !(m & (L_NOUN | L_VERB)) && prev_mask == L_DET))
            prev_mask = m ? m : L_NOUN;
        count++;
    }
    return count < max_tokens ? count : max_tokens;
}
#endif
