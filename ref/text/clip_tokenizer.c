/* clip_tokenizer.c — clip.tokenize(text, truncate=True) of OpenAI's CLIP
 * (clip/simple_tokenizer.py, clip/clip.py; doc/text.md, "CLIP text encoder").
 *
 * The pipeline, on code points:
 *   html.unescape twice, str.strip            clip_unescape, clip_strip_ws
 *   re.sub(r'\s+', ' '), str.strip             clip_strip_ws
 *   str.lower (with the Final_Sigma rule)      clip_lower
 *   the split pattern                          clip_split
 *   UTF-8 bytes -> bytes_to_unicode symbols, the last with "</w>", then BPE by
 *   merge rank                                 bpe_word
 *   [sot] + ids + [eot], cut to the context with eot last, zero padding
 * ftfy.fix_text, which the release runs first, is not reproduced
 * (doc/differences.md).  The tables come from tools/gen_clip_tables.py.
 */
#include <stdlib.h>
#include <string.h>

#include "clip.h"
#include "io/util.h"

/* ---- table look-ups ------------------------------------------------------- */

static int in_sorted(const uint32_t *a, int n, uint32_t cp)
{
    int lo = 0, hi = n - 1;
    while (lo <= hi) {
        int mid = (lo + hi) / 2;
        if (a[mid] == cp) return mid;
        if (a[mid] < cp) lo = mid + 1;
        else hi = mid - 1;
    }
    return -1;
}

/* 1 when cp lies in one of the [start, end) ranges (sorted, disjoint). */
static int in_ranges(const uint32_t *start, const uint32_t *end, int n, uint32_t cp)
{
    int lo = 0, hi = n - 1;
    while (lo <= hi) {
        int mid = (lo + hi) / 2;
        if (cp < start[mid]) hi = mid - 1;
        else if (cp >= end[mid]) lo = mid + 1;
        else return 1;
    }
    return 0;
}

int clip_class_of(uint32_t cp)
{
    if (cp >= 0x110000) return CLIP_NONE;
    int lo = 0, hi = clip_class_n - 1; /* the last run starting at or before cp */
    while (lo < hi) {
        int mid = (lo + hi + 1) / 2;
        if (clip_class_start[mid] <= cp) lo = mid;
        else hi = mid - 1;
    }
    return clip_class_kind[lo];
}

static int is_pyspace(uint32_t cp) { return in_sorted(clip_isspace, clip_isspace_n, cp) >= 0; }

/* ---- html.unescape ------------------------------------------------------- */

static int is_digit(uint32_t c) { return c >= '0' && c <= '9'; }
static int hex_val(uint32_t c)
{
    if (is_digit(c)) return (int)(c - '0');
    if (c >= 'a' && c <= 'f') return (int)(c - 'a' + 10);
    if (c >= 'A' && c <= 'F') return (int)(c - 'A' + 10);
    return -1;
}

/* html._replace_charref for a number: its replacement (0 or 1 code point). */
static size_t numeric_ref(uint32_t *out, uint32_t num)
{
    int k = in_sorted(clip_charref_num, clip_charref_n, num);
    if (k >= 0) {
        out[0] = clip_charref_value[k];
        return 1;
    }
    if ((num >= 0xD800 && num <= 0xDFFF) || num > 0x10FFFF) {
        out[0] = 0xFFFD;
        return 1;
    }
    if (in_sorted(clip_invalid_cp, clip_invalid_cp_n, num) >= 0) return 0;
    out[0] = num;
    return 1;
}

/* The entity named by the first n bytes of s, or -1 (clip_entity_name is sorted bytewise). */
static int entity_find(const char *s, size_t n)
{
    int lo = 0, hi = clip_entity_n - 1;
    while (lo <= hi) {
        int mid = (lo + hi) / 2;
        const char *e = clip_entity_name[mid];
        const size_t le = strlen(e); /* s may hold NUL (a name character): compare lengths, not strncmp */
        int c = memcmp(e, s, le < n ? le : n);
        if (c == 0) c = le < n ? -1 : le > n ? 1 : 0; /* a prefix sorts first */
        if (c == 0) return mid;
        if (c < 0) lo = mid + 1;
        else hi = mid - 1;
    }
    return -1;
}

/* Append the UTF-8 string s as code points (the generated values are valid UTF-8). */
static size_t put_utf8(uint32_t *out, const char *s)
{
    size_t k = 0;
    const unsigned char *p = (const unsigned char *)s;
    while (*p) {
        uint32_t c = *p;
        int extra = c >= 0xF0 ? 3 : c >= 0xE0 ? 2 : c >= 0xC0 ? 1 : 0;
        c &= extra == 3 ? 0x07 : extra == 2 ? 0x0F : extra == 1 ? 0x1F : 0x7F;
        p++;
        for (int i = 0; i < extra; i++) c = c << 6 | (*p++ & 0x3F);
        out[k++] = c;
    }
    return k;
}

/* A name character of html's pattern [^\t\n\f <&#;]. */
static int name_char(uint32_t c) { return !(c == '\t' || c == '\n' || c == '\f' || c == ' ' || c == '<' || c == '&' || c == '#' || c == ';'); }

/* One match of &(#[0-9]+;?|#[xX][0-9a-fA-F]+;?|[^\t\n\f <&#;]{1,32};?) at in[i] == '&':
 * writes the replacement to out, returns the number of input code points used
 * (0: no match, the '&' stays). */
static size_t charref(uint32_t *out, size_t *nout, const uint32_t *in, size_t n, size_t i)
{
    size_t j = i + 1;
    *nout = 0;
    if (j < n && in[j] == '#') {
        uint32_t num = 0;
        size_t k = j + 1;
        if (k < n && is_digit(in[k])) {
            for (; k < n && is_digit(in[k]); k++) /* saturate: any value above 0x10FFFF means U+FFFD */
                num = num > 0x10FFFF ? 0x110000 : num * 10 + (in[k] - '0');
        } else if (k + 1 < n && (in[k] == 'x' || in[k] == 'X') && hex_val(in[k + 1]) >= 0) {
            for (k++; k < n && hex_val(in[k]) >= 0; k++)
                num = num > 0x10FFFF ? 0x110000 : num * 16 + (uint32_t)hex_val(in[k]);
        } else {
            return 0;
        }
        if (k < n && in[k] == ';') k++;
        *nout = numeric_ref(out, num);
        return k - i;
    }
    size_t k = j;
    while (k < n && k - j < 32 && name_char(in[k])) k++;
    if (k == j) return 0;
    if (k < n && in[k] == ';') k++;
    /* the name s = in[j..k); entity names are ASCII: only its ASCII prefix can match */
    char s[34];
    size_t len = k - j, ascii = 0;
    while (ascii < len && in[j + ascii] < 0x80) {
        s[ascii] = (char)in[j + ascii];
        ascii++;
    }
    int e = ascii == len ? entity_find(s, len) : -1;
    size_t used = len;
    for (size_t x = len - 1; e < 0 && x >= 2 && x < len; x--) /* the longest known prefix */
        if (x <= ascii && (e = entity_find(s, x)) >= 0) used = x;
    if (e < 0) { /* '&' + s unchanged */
        out[0] = '&';
        memcpy(out + 1, in + j, len * sizeof *in);
        *nout = len + 1;
        return k - i;
    }
    size_t w = put_utf8(out, clip_entity_value[e]);
    memcpy(out + w, in + j + used, (len - used) * sizeof *in);
    *nout = w + len - used;
    return k - i;
}

size_t clip_unescape(uint32_t *out, const uint32_t *in, size_t n)
{
    // out (<= n), in (n): a replacement is never longer than its reference ("&gt" -> 1, "&xx" -> <= 2)
    size_t o = 0;
    for (size_t i = 0; i < n;) {
        size_t used = 0, w = 0;
        if (in[i] == '&') used = charref(out + o, &w, in, n, i);
        if (used == 0) {
            out[o++] = in[i++];
        } else {
            o += w;
            i += used;
        }
    }
    return o;
}

/* ---- whitespace and case --------------------------------------------------- */

size_t clip_strip_ws(uint32_t *out, const uint32_t *in, size_t n)
{
    // str.strip (str.isspace), re.sub(r'\s+', ' ') (the regex module's \s), str.strip
    size_t a = 0, b = n, o = 0;
    while (a < b && is_pyspace(in[a])) a++;
    while (b > a && is_pyspace(in[b - 1])) b--;
    for (size_t i = a; i < b; i++) {
        if (clip_class_of(in[i]) == CLIP_SPACE) { /* one space for the whole run */
            if (i == a || clip_class_of(in[i - 1]) != CLIP_SPACE) out[o++] = ' ';
        } else {
            out[o++] = in[i];
        }
    }
    a = 0;
    while (a < o && is_pyspace(out[a])) a++;
    while (o > a && is_pyspace(out[o - 1])) o--;
    memmove(out, out + a, (o - a) * sizeof *out);
    return o - a;
}

static int is_ci(uint32_t c) { return in_ranges(clip_ci_start, clip_ci_end, clip_ci_n, c); }
static int is_cased(uint32_t c) { return in_ranges(clip_cased_start, clip_cased_end, clip_cased_n, c); }

/* Python's handle_capital_sigma: U+03A3 at in[i] lowers to final U+03C2 when
 * a cased letter precedes it and none follows (case-ignorable ones skipped). */
static uint32_t lower_sigma(const uint32_t *in, size_t n, size_t i)
{
    size_t j = i;
    while (j > 0 && is_ci(in[j - 1])) j--;
    if (j == 0 || !is_cased(in[j - 1])) return 0x3C3;
    j = i + 1;
    while (j < n && is_ci(in[j])) j++;
    return j == n || !is_cased(in[j]) ? 0x3C2 : 0x3C3;
}

size_t clip_lower(uint32_t *out, const uint32_t *in, size_t n)
{
    // out (<= 2n): U+0130 is the one code point whose lower case is two
    size_t o = 0;
    for (size_t i = 0; i < n; i++) {
        uint32_t c = in[i];
        if (c == 0x130) {
            out[o++] = 'i';
            out[o++] = 0x307;
        } else if (c == 0x3A3) {
            out[o++] = lower_sigma(in, n, i);
        } else {
            int k = in_sorted(clip_lower_from, clip_lower_n, c);
            out[o++] = k >= 0 ? clip_lower_to[k] : c;
        }
    }
    return o;
}

/* ---- the split pattern ------------------------------------------------------ */

/* IGNORECASE on lower-cased text: U+017F (long s) is the one code point that
 * also matches the pattern's 's' (tools/gen_clip_tables.py checked all). */
static uint32_t fold(uint32_t c) { return c == 0x17F ? 's' : (c >= 'A' && c <= 'Z') ? c + 32 : c; }

static size_t match_lit(const uint32_t *cp, size_t n, size_t i, const char *lit)
{
    size_t k = 0;
    for (; lit[k]; k++)
        if (i + k >= n || fold(cp[i + k]) != (uint32_t)(unsigned char)lit[k]) return 0;
    return k;
}

int clip_split(const uint32_t *cp, size_t n, size_t *pos, size_t *start, size_t *len)
{
    // <\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+
    static const char *const lits[] = { "<|startoftext|>", "<|endoftext|>", "'s", "'t", "'re", "'ve", "'m", "'ll", "'d" };
    for (size_t i = *pos; i < n; i++) {
        size_t m = 0;
        for (size_t k = 0; k < sizeof lits / sizeof *lits && !m; k++) m = match_lit(cp, n, i, lits[k]);
        int cls = clip_class_of(cp[i]);
        if (!m && cls == CLIP_LETTER) {
            m = 1;
            while (i + m < n && clip_class_of(cp[i + m]) == CLIP_LETTER) m++;
        } else if (!m && cls == CLIP_NUMBER) {
            m = 1;
        } else if (!m && cls == CLIP_OTHER) {
            m = 1;
            while (i + m < n && clip_class_of(cp[i + m]) == CLIP_OTHER) m++;
        }
        if (m) { /* a space, or U+0345 (matched by no alternative), is skipped */
            *start = i, *len = m, *pos = i + m;
            return 1;
        }
    }
    *pos = n;
    return 0;
}

/* ---- the vocabulary and the merges ------------------------------------------ */

static uint32_t hash_bytes(const char *s, size_t n)
{
    uint32_t h = 2166136261u; /* FNV-1a */
    for (size_t i = 0; i < n; i++) h = (h ^ (unsigned char)s[i]) * 16777619u;
    return h;
}

static uint32_t hash_pair(uint64_t k)
{
    k ^= k >> 33, k *= 0xff51afd7ed558ccdULL, k ^= k >> 33;
    return (uint32_t)k;
}

/* The id of the symbol string s[0..n), or -1. */
static int sym_find(const clip_tokenizer *t, const char *s, size_t n)
{
    for (uint32_t h = hash_bytes(s, n) & t->sym_mask;; h = (h + 1) & t->sym_mask) {
        uint32_t v = t->sym_slot[h];
        if (!v) return -1;
        const uint32_t id = v - 1, a = t->str_off[id], b = t->str_off[id + 1];
        if (b - a == n && !memcmp(t->strs + a, s, n)) return (int)id;
    }
}

static void sym_insert(clip_tokenizer *t, int id)
{
    const uint32_t a = t->str_off[id], b = t->str_off[id + 1];
    uint32_t h = hash_bytes(t->strs + a, b - a) & t->sym_mask;
    while (t->sym_slot[h]) h = (h + 1) & t->sym_mask;
    t->sym_slot[h] = (uint32_t)id + 1;
}

/* The rank of the merge (a, b), or -1. */
static int pair_find(const clip_tokenizer *t, int a, int b)
{
    const uint64_t k = (uint64_t)(uint32_t)a << 32 | (uint32_t)b;
    for (uint32_t h = hash_pair(k) & t->pair_mask;; h = (h + 1) & t->pair_mask) {
        if (!t->pair_rank[h]) return -1;
        if (t->pair_key[h] == k) return t->pair_rank[h] - 1;
    }
}

/* bytes_to_unicode: bytes 33-126, 161-172, 174-255 map to themselves, in this
 * order; the other 68 bytes follow, to 256, 257, ... */
static int b2u_kept(int b) { return (b >= 33 && b <= 126) || (b >= 161 && b <= 172) || (b >= 174 && b <= 255); }

static void b2u_order(uint32_t *cps)
{
    int n = 0, extra = 0;
    for (int b = 0; b < 256; b++)
        if (b2u_kept(b)) cps[n++] = (uint32_t)b;
    for (int b = 0; b < 256; b++)
        if (!b2u_kept(b)) cps[n++] = 256 + (uint32_t)extra++;
}

static size_t utf8_put(char *out, uint32_t c)
{
    if (c < 0x80) {
        out[0] = (char)c;
        return 1;
    }
    if (c < 0x800) {
        out[0] = (char)(0xC0 | c >> 6), out[1] = (char)(0x80 | (c & 0x3F));
        return 2;
    }
    if (c < 0x10000) {
        out[0] = (char)(0xE0 | c >> 12), out[1] = (char)(0x80 | (c >> 6 & 0x3F)), out[2] = (char)(0x80 | (c & 0x3F));
        return 3;
    }
    out[0] = (char)(0xF0 | c >> 18), out[1] = (char)(0x80 | (c >> 12 & 0x3F));
    out[2] = (char)(0x80 | (c >> 6 & 0x3F)), out[3] = (char)(0x80 | (c & 0x3F));
    return 4;
}

void clip_tokenizer_free(clip_tokenizer *t)
{
    free(t->strs), free(t->str_off), free(t->sym_slot), free(t->pair_key), free(t->pair_rank);
    memset(t, 0, sizeof *t);
}

/* The 512 byte symbols (the 256 of bytes_to_unicode, then the same with "</w>"). */
static size_t byte_symbols(clip_tokenizer *t, size_t o)
{
    uint32_t order[256];
    b2u_order(order);
    for (int pass = 0; pass < 2; pass++)
        for (int i = 0; i < 256; i++) {
            const int id = pass * 256 + i;
            t->str_off[id] = (uint32_t)o;
            o += utf8_put(t->strs + o, order[i]);
            if (pass) memcpy(t->strs + o, "</w>", 4), o += 4;
        }
    /* byte b's symbol: the kept bytes first (order[i] == b), then the 68
     * remapped ones in byte order (order[i] == 256 + k for the k-th of them) */
    for (int i = 0; i < 256; i++)
        if (order[i] < 256) t->byte_id[order[i]] = i;
    for (int x = 0, k = 0; x < 256; x++)
        if (!b2u_kept(x)) t->byte_id[x] = 256 - 68 + k++;
    return o;
}

static int add_merge(clip_tokenizer *t, const uint8_t *line, size_t len, int r, size_t *o, const char *name)
{
    const uint8_t *sp = memchr(line, ' ', len);
    if (!sp || sp == line || sp + 1 == line + len || memchr(sp + 1, ' ', (size_t)(line + len - sp - 1))) {
        mola_error("%s: merge line %d is not two symbols separated by one space", name, r + 1);
        return -1;
    }
    const size_t la = (size_t)(sp - line), lb = len - la - 1;
    const int a = sym_find(t, (const char *)line, la), b = sym_find(t, (const char *)sp + 1, lb);
    if (a < 0 || b < 0) {
        mola_error("%s: merge line %d uses a symbol that no earlier line makes", name, r + 1);
        return -1;
    }
    const int id = CLIP_N_BYTES * 2 + r;
    memcpy(t->strs + *o, line, la);
    memcpy(t->strs + *o + la, sp + 1, lb);
    t->str_off[id] = (uint32_t)*o;
    t->str_off[id + 1] = (uint32_t)(*o + la + lb);
    if (sym_find(t, t->strs + *o, la + lb) >= 0 || pair_find(t, a, b) >= 0) {
        mola_error("%s: merge line %d repeats an earlier merge or symbol", name, r + 1);
        return -1;
    }
    *o += la + lb;
    sym_insert(t, id);
    const uint64_t k = (uint64_t)(uint32_t)a << 32 | (uint32_t)b;
    uint32_t h = hash_pair(k) & t->pair_mask;
    while (t->pair_rank[h]) h = (h + 1) & t->pair_mask;
    t->pair_key[h] = k, t->pair_rank[h] = r + 1;
    return 0;
}

int clip_tokenizer_init(clip_tokenizer *t, const uint8_t *merges, size_t n, const char *name)
{
    memset(t, 0, sizeof *t);
    if (n > ((size_t)1 << 28)) {
        mola_error("%s: merges text of %zu bytes is too large", name, n);
        return -1;
    }
    int lines = 0;
    for (size_t i = 0; i < n; i++) lines += merges[i] == '\n';
    if (n && merges[n - 1] != '\n') lines++;
    const size_t nsym = (size_t)CLIP_N_BYTES * 2 + (size_t)lines;
    uint32_t cap = 1;
    while (cap < 2 * nsym + 2) cap <<= 1;
    t->strs = malloc(n + 512 * 6 + 1);
    t->str_off = calloc(nsym + 1, sizeof *t->str_off);
    t->sym_slot = calloc(cap, sizeof *t->sym_slot);
    t->pair_key = calloc(cap, sizeof *t->pair_key);
    t->pair_rank = calloc(cap, sizeof *t->pair_rank);
    if (!t->strs || !t->str_off || !t->sym_slot || !t->pair_key || !t->pair_rank) {
        clip_tokenizer_free(t);
        mola_error("%s: out of memory for the tokenizer", name);
        return -1;
    }
    t->sym_mask = t->pair_mask = cap - 1;
    size_t o = byte_symbols(t, 0);
    t->str_off[CLIP_N_BYTES * 2] = (uint32_t)o;
    for (int id = 0; id < CLIP_N_BYTES * 2; id++) sym_insert(t, id);
    size_t p = 0;
    for (int r = 0; r < lines; r++) {
        const uint8_t *nl = memchr(merges + p, '\n', n - p);
        const size_t len = nl ? (size_t)(nl - (merges + p)) : n - p;
        if (add_merge(t, merges + p, len, r, &o, name)) {
            clip_tokenizer_free(t);
            return -1;
        }
        p += len + 1;
    }
    t->n_merges = lines;
    t->sot = CLIP_N_BYTES * 2 + lines;
    t->eot = t->sot + 1;
    return 0;
}

/* ---- BPE ------------------------------------------------------------------- */

/* SimpleTokenizer.bpe on the symbol ids w (n): repeatedly merge every
 * occurrence, left to right, of the adjacent pair of lowest rank.  Returns the
 * new length. */
static int bpe_word(const clip_tokenizer *t, int32_t *w, int n)
{
    while (n > 1) {
        int best = -1;
        for (int i = 0; i + 1 < n; i++) {
            int r = pair_find(t, w[i], w[i + 1]);
            if (r >= 0 && (best < 0 || r < best)) best = r;
        }
        if (best < 0) break;
        const int32_t sym = CLIP_N_BYTES * 2 + best; /* the merged symbol's id */
        int o = 0;
        for (int i = 0; i < n;) {
            if (i + 1 < n && pair_find(t, w[i], w[i + 1]) == best) {
                w[o++] = sym;
                i += 2;
            } else {
                w[o++] = w[i++];
            }
        }
        n = o;
    }
    return n;
}

/* Strict UTF-8 (no overlong forms, surrogates or values above U+10FFFF):
 * the code point count, or -1 with the byte offset of the first error. */
static long utf8_decode(uint32_t *out, const unsigned char *s, size_t n, size_t *bad)
{
    size_t i = 0, k = 0;
    while (i < n) {
        uint32_t c = s[i];
        int extra = c < 0x80 ? 0 : (c & 0xE0) == 0xC0 ? 1 : (c & 0xF0) == 0xE0 ? 2 : (c & 0xF8) == 0xF0 ? 3 : -1;
        if (extra < 0 || (size_t)extra >= n - i) goto fail;
        c &= extra == 0 ? 0x7F : extra == 1 ? 0x1F : extra == 2 ? 0x0F : 0x07;
        for (int e = 1; e <= extra; e++) {
            if ((s[i + e] & 0xC0) != 0x80) goto fail;
            c = c << 6 | (s[i + e] & 0x3F);
        }
        static const uint32_t min[4] = { 0, 0x80, 0x800, 0x10000 };
        if (c < min[extra] || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF)) goto fail;
        out[k++] = c;
        i += (size_t)extra + 1;
    }
    return (long)k;
fail:
    *bad = i;
    return -1;
}

/* Append the BPE ids of piece cp (n) to ids (at most room); returns how many were appended. */
static int encode_piece(const clip_tokenizer *t, int32_t *ids, int room, const uint32_t *cp, size_t n,
                        char *bytes, int32_t *w)
{
    size_t nb = 0;
    for (size_t i = 0; i < n; i++) nb += utf8_put(bytes + nb, cp[i]);
    /* the cache of SimpleTokenizer: the two special strings are their own ids */
    if (nb == 15 && !memcmp(bytes, "<|startoftext|>", 15)) return room > 0 ? (ids[0] = t->sot, 1) : 0;
    if (nb == 13 && !memcmp(bytes, "<|endoftext|>", 13)) return room > 0 ? (ids[0] = t->eot, 1) : 0;
    for (size_t i = 0; i < nb; i++) w[i] = t->byte_id[(unsigned char)bytes[i]];
    w[nb - 1] += CLIP_N_BYTES; /* the last symbol ends the word: "</w>" */
    int m = bpe_word(t, w, (int)nb);
    if (m > room) m = room;
    memcpy(ids, w, (size_t)m * sizeof *ids);
    return m;
}

int clip_tokenize(const clip_tokenizer *t, int32_t *ids, int context, const char *text, size_t len,
                  const char *name)
{
    if (context < 2) {
        mola_error("%s: context of %d tokens, at least 2 needed", name, context);
        return -1;
    }
    if (len > CLIP_MAX_TEXT_BYTES) {
        mola_error("%s: caption of %zu bytes, longer than the %d this tokenizer takes", name, len,
                   CLIP_MAX_TEXT_BYTES);
        return -1;
    }
    uint32_t *a = malloc((2 * len + 1) * sizeof *a), *b = malloc((2 * len + 1) * sizeof *b);
    char *bytes = malloc(8 * len + 1);
    int32_t *w = malloc((8 * len + 1) * sizeof *w);
    if (!a || !b || !bytes || !w) {
        free(a), free(b), free(bytes), free(w);
        mola_error("%s: out of memory", name);
        return -1;
    }
    size_t bad = 0;
    long n = utf8_decode(a, (const unsigned char *)text, len, &bad);
    if (n < 0) {
        free(a), free(b), free(bytes), free(w);
        mola_error("%s: not valid UTF-8 at byte %zu", name, bad);
        return -1;
    }
    /* basic_clean (ftfy aside), whitespace_clean, lower */
    size_t m = clip_unescape(b, a, (size_t)n);
    m = clip_unescape(a, b, m);
    m = clip_strip_ws(b, a, m);
    m = clip_lower(a, b, m);
    const int room = context - 2;
    int count = 0;
    memset(ids, 0, (size_t)context * sizeof *ids);
    ids[0] = t->sot;
    size_t pos = 0, start, plen;
    /* room + 1 ids are enough to know whether the caption was cut */
    while (count <= room && clip_split(a, m, &pos, &start, &plen))
        count += encode_piece(t, ids + 1 + count, room + 1 - count, a + start, plen, bytes, w);
    const int kept = count < room ? count : room;
    ids[1 + kept] = t->eot;
    for (int i = 2 + kept; i < context; i++) ids[i] = 0;
    free(a), free(b), free(bytes), free(w);
    return count;
}
