/* text.c — caption tokens, the built-in POS lexicon, the vocabulary (text.h). */
#include "text.h"

#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include "io/util.h"

/* ---- tokens: the shared C99 tokenizer (arch/mola_text.c) --------------- */
/* Both engines read captions with arch/'s tokenizer, lexicon and lemmatiser;
 * these are its float-reference faces with tag names as strings. */

_Static_assert(TEXT_MAX_WORD == MOLA_TEXT_MAX_WORD, "ref and arch tokens have the same word size");
_Static_assert((int)POS_N_CLASSES == (int)MOLA_POS_N_CLASSES && (int)POS_OTHER == (int)MOLA_POS_OTHER &&
                   (int)POS_LOC_VIP == (int)MOLA_POS_LOC_VIP,
               "ref and arch number the POS classes alike");

static const char *const POS_NAMES[POS_N_CLASSES] = {
    "VERB", "NOUN", "DET", "ADP", "NUM", "AUX", "PRON", "ADJ", "ADV",
    "Loc_VIP", "Body_VIP", "Obj_VIP", "Act_VIP", "Desc_VIP", "OTHER"};

const char *text_pos_name(int c) { return c >= 0 && c < POS_N_CLASSES ? POS_NAMES[c] : "OTHER"; }

int text_pos_of_tag(const char *tag)
{
    for (int c = 0; c < POS_N_CLASSES; c++)
        if (!strcmp(tag, POS_NAMES[c])) return c;
    return POS_OTHER;
}

int text_vip_list(const char *word) { return mola_text_vip_list(word); }

int text_pos_class(const char *word, const char *tag)
{
    int vip = text_vip_list(word);
    return vip >= 0 ? POS_LOC_VIP + vip : text_pos_of_tag(tag);
}

void text_lemma(char *out, const char *word) { mola_text_lemma(out, word); }

int text_word_known(const char *word) { return mola_text_word_known(word); }

int text_tokenize(text_token *out, int max_tokens, const char *caption)
{
    mola_text_token buf[64], *t = buf;
    int cap = max_tokens > 0 ? max_tokens : 0;
    if (cap > 64 && !(t = malloc(sizeof *t * (size_t)cap))) { /* then the first 64 only */
        t = buf;
        cap = 64;
    }
    int n = mola_text_tokenize(t, cap, caption, strlen(caption), NULL);
    for (int i = 0; i < n; i++) {
        memcpy(out[i].word, t[i].word, sizeof out[i].word);
        snprintf(out[i].tag, sizeof out[i].tag, "%s", mola_text_tag_name(t[i].tag));
        out[i].pos = t[i].pos;
    }
    if (t != buf) free(t);
    return n;
}

/* Every word of the caption counted, not only those a caller keeps (the
 * warning about an over-long caption reports the real count). */
int text_word_count(const char *caption)
{
    long n = 0;
    mola_text_tokenize(NULL, 0, caption, strlen(caption), &n);
    return n > INT_MAX ? INT_MAX : (int)n;
}

int text_parse_tokens(text_token *out, int max_tokens, const char *field, const char *name)
{
    int count = 0;
    const char *p = field;
    for (;;) {
        while (*p == ' ' || *p == '\t') p++;
        if (!*p || *p == '\n' || *p == '\r') break;
        const char *s = p;
        while (*p && *p != ' ' && *p != '\t' && *p != '\n' && *p != '\r') p++;
        size_t len = (size_t)(p - s);
        const char *slash = NULL;
        for (const char *q = s; q < p; q++)
            if (*q == '/') slash = q;
        if (!slash || slash == s || slash == p - 1) {
            mola_error("%s: token \"%.*s\" is not word/TAG", name, (int)(len > 60 ? 60 : len), s);
            return -1;
        }
        size_t wl = (size_t)(slash - s), tl = (size_t)(p - slash - 1);
        if (wl >= TEXT_MAX_WORD || tl >= TEXT_MAX_TAG) {
            mola_error("%s: token \"%.*s\" too long", name, (int)(len > 60 ? 60 : len), s);
            return -1;
        }
        if (count < max_tokens) {
            text_token *t = &out[count];
            for (size_t i = 0; i < wl; i++) t->word[i] = (char)tolower((unsigned char)s[i]);
            t->word[wl] = 0;
            memcpy(t->tag, slash + 1, tl);
            t->tag[tl] = 0;
            t->pos = text_pos_class(t->word, t->tag);
        }
        count++;
    }
    return count < max_tokens ? count : max_tokens;
}

size_t text_format_tokens(char *out, size_t n, const text_token *tok, int n_tok)
{
    size_t len = 0;
    if (n == 0) return 0;
    out[0] = 0;
    for (int i = 0; i < n_tok; i++) {
        size_t need = strlen(tok[i].word) + 1 + strlen(tok[i].tag) + (i ? 1 : 0);
        if (len + need + 1 > n) break;
        len += (size_t)snprintf(out + len, n - len, "%s%s/%s", i ? " " : "", tok[i].word, tok[i].tag);
    }
    return len;
}

/* ---- vocabulary -------------------------------------------------------- */

static unsigned hash_str(const char *s)
{
    unsigned h = 2166136261u;
    for (; *s; s++) h = (h ^ (unsigned char)*s) * 16777619u;
    return h;
}

static int vocab_rehash(text_vocab *v, int cap)
{
    int *t = malloc(sizeof(int) * (size_t)cap);
    if (!t) {
        mola_error("vocabulary: out of memory");
        return -1;
    }
    for (int i = 0; i < cap; i++) t[i] = -1;
    for (int i = 0; i < v->n; i++) {
        unsigned h = hash_str(v->words[i]) & (unsigned)(cap - 1);
        while (t[h] >= 0) h = (h + 1) & (unsigned)(cap - 1);
        t[h] = i;
    }
    free(v->table);
    v->table = t;
    v->cap = cap;
    return 0;
}

int vocab_find(const text_vocab *v, const char *word)
{
    if (!v->table) return -1;
    unsigned h = hash_str(word) & (unsigned)(v->cap - 1);
    while (v->table[h] >= 0) {
        if (!strcmp(v->words[v->table[h]], word)) return v->table[h];
        h = (h + 1) & (unsigned)(v->cap - 1);
    }
    return -1;
}

static int valid_word(const char *w)
{
    size_t n = strlen(w);
    if (n == 0 || n >= TEXT_MAX_WORD) return 0;
    for (size_t i = 0; i < n; i++)
        if (isspace((unsigned char)w[i]) || (unsigned char)w[i] < 32) return 0;
    return 1;
}

/* Append a word (no duplicate check). */
static int vocab_append(text_vocab *v, const char *w, long count)
{
    int *cap_words = &v->words_cap;
    if (v->n == *cap_words) {
        int nc = *cap_words ? *cap_words * 2 : 64;
        char **nw = realloc(v->words, sizeof(char *) * (size_t)nc);
        if (!nw) goto oom;
        v->words = nw;
        long *ncn = realloc(v->counts, sizeof(long) * (size_t)nc);
        if (!ncn) goto oom;
        v->counts = ncn;
        *cap_words = nc;
    }
    v->words[v->n] = strdup(w);
    if (!v->words[v->n]) goto oom;
    v->counts[v->n] = count;
    v->n++;
    if (v->n * 2 > v->cap && vocab_rehash(v, v->cap ? v->cap * 2 : 128)) return -1;
    else if (v->cap && v->n * 2 <= v->cap) {
        /* insert the new word into the table */
        int i = v->n - 1;
        unsigned h = hash_str(w) & (unsigned)(v->cap - 1);
        while (v->table[h] >= 0) h = (h + 1) & (unsigned)(v->cap - 1);
        v->table[h] = i;
    }
    return 0;
oom:
    mola_error("vocabulary: out of memory");
    return -1;
}

int vocab_init(text_vocab *v)
{
    memset(v, 0, sizeof *v);
    if (vocab_append(v, "unk", 0) || vocab_append(v, "sos", 0) || vocab_append(v, "eos", 0)) {
        vocab_free(v);
        return -1;
    }
    return 0;
}

int vocab_count(text_vocab *v, const char *word)
{
    if (v->frozen) {
        mola_error("vocabulary: vocab_count after vocab_finish");
        return -1;
    }
    if (!valid_word(word)) {
        mola_error("vocabulary: invalid word \"%.40s\"", word);
        return -1;
    }
    int i = vocab_find(v, word);
    if (i >= 0) {
        if (i > VOCAB_EOS) v->counts[i]++;
        return 0;
    }
    return vocab_append(v, word, 1);
}

typedef struct {
    char *w;
    long c;
} ventry;

static int cmp_ventry(const void *a, const void *b)
{
    const ventry *x = a, *y = b;
    if (x->c != y->c) return x->c > y->c ? -1 : 1;
    return strcmp(x->w, y->w);
}

int vocab_finish(text_vocab *v, long min_count)
{
    int m = v->n - 3;
    ventry *e = malloc(sizeof(ventry) * (size_t)(m > 0 ? m : 1));
    if (!e) {
        mola_error("vocabulary: out of memory");
        return -1;
    }
    int k = 0;
    for (int i = 3; i < v->n; i++) {
        if (v->counts[i] >= min_count) {
            e[k].w = v->words[i];
            e[k].c = v->counts[i];
            k++;
        } else
            free(v->words[i]);
    }
    qsort(e, (size_t)k, sizeof *e, cmp_ventry);
    for (int i = 0; i < k; i++) {
        v->words[3 + i] = e[i].w;
        v->counts[3 + i] = e[i].c;
    }
    free(e);
    v->n = 3 + k;
    v->frozen = 1;
    int cap = 128;
    while (cap < 2 * v->n) cap *= 2;
    return vocab_rehash(v, cap);
}

int vocab_id(text_vocab *v, const char *word)
{
    int i = vocab_find(v, word);
    if (i >= 0) return i;
    /* record the unknown word */
    for (int k = 0; k < v->n_unknown; k++)
        if (!strcmp(v->unknown[k], word)) {
            v->unknown_count[k]++;
            return VOCAB_UNK;
        }
    if (v->n_unknown == v->unknown_cap) {
        int nc = v->unknown_cap ? v->unknown_cap * 2 : 16;
        char **nu = realloc(v->unknown, sizeof(char *) * (size_t)nc);
        if (!nu) return VOCAB_UNK;
        v->unknown = nu;
        long *ncn = realloc(v->unknown_count, sizeof(long) * (size_t)nc);
        if (!ncn) return VOCAB_UNK;
        v->unknown_count = ncn;
        v->unknown_cap = nc;
    }
    char *d = strdup(word);
    if (!d) return VOCAB_UNK;
    v->unknown[v->n_unknown] = d;
    v->unknown_count[v->n_unknown] = 1;
    v->n_unknown++;
    return VOCAB_UNK;
}

int vocab_report_unknown(const text_vocab *v, FILE *f, const char *name)
{
    if (v->n_unknown == 0) return 0;
    long total = 0;
    int *order = malloc(sizeof(int) * (size_t)v->n_unknown);
    for (int i = 0; i < v->n_unknown; i++) total += v->unknown_count[i];
    fprintf(f, "%s: %d unknown words (%ld occurrences):", name, v->n_unknown, total);
    if (order) {
        for (int i = 0; i < v->n_unknown; i++) order[i] = i;
        /* selection of the 20 most frequent */
        int shown = v->n_unknown < 20 ? v->n_unknown : 20;
        for (int i = 0; i < shown; i++) {
            int best = i;
            for (int j = i + 1; j < v->n_unknown; j++)
                if (v->unknown_count[order[j]] > v->unknown_count[order[best]]) best = j;
            int t = order[i];
            order[i] = order[best];
            order[best] = t;
            fprintf(f, "%s %s (%ld)", i ? "," : "", v->unknown[order[i]], v->unknown_count[order[i]]);
        }
        if (v->n_unknown > shown) fprintf(f, ", ...");
        free(order);
    }
    fputc('\n', f);
    return v->n_unknown;
}

int vocab_save(const text_vocab *v, const char *path)
{
    mola_out o;
    if (mola_out_open(&o, path)) return -1;
    for (int i = 0; i < v->n; i++) fprintf(o.fp, "%s %ld\n", v->words[i], v->counts[i]);
    return mola_out_commit(&o);
}

int vocab_load(text_vocab *v, const char *path)
{
    uint8_t *data;
    size_t size;
    memset(v, 0, sizeof *v);
    if (mola_read_file(path, (size_t)256 << 20, &data, &size)) return -1;
    int line = 0;
    char *p = (char *)data, *end = p + size;
    while (p < end) {
        char *nl = memchr(p, '\n', (size_t)(end - p));
        char *e = nl ? nl : end;
        line++;
        if (e > p && e[-1] == '\r') e[-1] = 0, e--;
        *e = 0;
        char *sp = strchr(p, ' ');
        char *num_end = NULL;
        long c = -1;
        if (sp) {
            *sp = 0;
            errno = 0;
            c = strtol(sp + 1, &num_end, 10);
            if (errno || num_end == sp + 1 || *num_end) c = -1;
        }
        if (!sp || c < 0 || !valid_word(p)) {
            mola_error("%s:%d: expected \"word count\"", path, line);
            goto fail;
        }
        if (vocab_find(v, p) >= 0) {
            mola_error("%s:%d: duplicate word \"%.40s\"", path, line, p);
            goto fail;
        }
        static const char *const specials[3] = {"unk", "sos", "eos"};
        if (line <= 3 && strcmp(p, specials[line - 1])) {
            mola_error("%s:%d: expected the special word \"%s\" here", path, line, specials[line - 1]);
            goto fail;
        }
        if (vocab_append(v, p, c)) goto fail;
        p = nl ? nl + 1 : end;
    }
    if (v->n < 3) {
        mola_error("%s: vocabulary without the unk/sos/eos lines", path);
        goto fail;
    }
    free(data);
    v->frozen = 1;
    return 0;
fail:
    free(data);
    vocab_free(v);
    return -1;
}

void vocab_free(text_vocab *v)
{
    for (int i = 0; i < v->n; i++) free(v->words[i]);
    for (int i = 0; i < v->n_unknown; i++) free(v->unknown[i]);
    free(v->words), free(v->counts), free(v->table), free(v->unknown), free(v->unknown_count);
    memset(v, 0, sizeof *v);
}

int text_t2m_sequence(int *ids, int *pos, text_vocab *v, const text_token *tok, int n_tok,
                      int max_len)
{
    int k = 0;
    ids[k] = VOCAB_SOS, pos[k] = POS_OTHER, k++;
    for (int i = 0; i < n_tok && i < max_len; i++, k++) {
        int id = vocab_id(v, tok[i].word);
        ids[k] = id;
        pos[k] = id == VOCAB_UNK ? POS_OTHER : tok[i].pos;
    }
    ids[k] = VOCAB_EOS, pos[k] = POS_OTHER, k++;
    int sent_len = k;
    for (; k < max_len + 2; k++) ids[k] = VOCAB_UNK, pos[k] = POS_OTHER;
    return sent_len;
}
