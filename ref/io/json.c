/* json.c — a strict RFC 8259 JSON reader for safetensors headers and model
 * configs, plus the small string builder the writers use.
 *
 * Limits (hostile-input rules): nesting depth 64, strings 16 MiB,
 * at most 2^21 values, duplicate object keys rejected (checked by sorting, so a header with a
 * million keys costs n log n, not n^2), "\u0000" rejected because strings
 * are handed out NUL-terminated.  Every error names the input and the byte
 * offset. */
#include "io.h"
#include "util.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define JSON_MAX_DEPTH 64
#define JSON_MAX_STRING ((size_t)16 << 20)
/* Values per document: bounds memory (~80 bytes a value) for a hostile
 * 100 MB safetensors header; real headers hold a few thousand. */
#define JSON_MAX_VALUES (1L << 21)

typedef struct {
    const char *text;
    size_t n, pos;
    const char *name;
    int failed;
    long values;
} jparser;

static int jfail(jparser *p, const char *what)
{
    if (!p->failed) mola_error("%s: JSON error at byte %zu: %s", p->name, p->pos, what);
    p->failed = 1;
    return -1;
}

static void jws(jparser *p)
{
    while (p->pos < p->n) {
        char c = p->text[p->pos];
        if (c != ' ' && c != '\t' && c != '\n' && c != '\r') break;
        p->pos++;
    }
}

void json_free(json *j)
{
    if (!j) return;
    free(j->string);
    if (j->type == JSON_ARRAY || j->type == JSON_OBJECT) {
        for (int i = 0; i < j->n; i++) {
            json_free(&j->items[i]);
            if (j->keys) free(j->keys[i]);
        }
    }
    free(j->items);
    free(j->keys);
    memset(j, 0, sizeof *j);
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

static int read_hex4(jparser *p, unsigned *out)
{
    if (p->n - p->pos < 4) return jfail(p, "truncated \\u escape");
    unsigned v = 0;
    for (int i = 0; i < 4; i++) {
        int h = hexval(p->text[p->pos + i]);
        if (h < 0) return jfail(p, "bad \\u escape");
        v = v * 16 + (unsigned)h;
    }
    p->pos += 4;
    *out = v;
    return 0;
}

/* A string literal at p->pos (the opening quote); *out is a new NUL-terminated copy. */
static int parse_string(jparser *p, char **out)
{
    *out = NULL;
    p->pos++; /* opening quote */
    /* first pass: find the end so the output can be sized once (decoded <= raw) */
    size_t end = p->pos;
    while (end < p->n && p->text[end] != '"') {
        if (p->text[end] == '\\') end++;
        end++;
    }
    if (end >= p->n) return jfail(p, "unterminated string");
    if (end - p->pos > JSON_MAX_STRING) return jfail(p, "string longer than 16 MiB");
    char *s = malloc(end - p->pos + 1);
    if (!s) return jfail(p, "out of memory");
    size_t k = 0;
    while (p->text[p->pos] != '"') {
        unsigned char c = (unsigned char)p->text[p->pos];
        if (c < 0x20) {
            free(s);
            return jfail(p, "control character in string");
        }
        if (c != '\\') {
            s[k++] = (char)c;
            p->pos++;
            continue;
        }
        p->pos++;
        char e = p->text[p->pos++];
        switch (e) {
        case '"': s[k++] = '"'; break;
        case '\\': s[k++] = '\\'; break;
        case '/': s[k++] = '/'; break;
        case 'b': s[k++] = '\b'; break;
        case 'f': s[k++] = '\f'; break;
        case 'n': s[k++] = '\n'; break;
        case 'r': s[k++] = '\r'; break;
        case 't': s[k++] = '\t'; break;
        case 'u': {
            unsigned cp;
            if (read_hex4(p, &cp)) {
                free(s);
                return -1;
            }
            if (cp >= 0xD800 && cp <= 0xDBFF) { /* surrogate pair -> one code point */
                unsigned lo;
                if (p->n - p->pos < 2 || p->text[p->pos] != '\\' || p->text[p->pos + 1] != 'u') {
                    free(s);
                    return jfail(p, "unpaired surrogate in \\u escape");
                }
                p->pos += 2;
                if (read_hex4(p, &lo)) {
                    free(s);
                    return -1;
                }
                if (lo < 0xDC00 || lo > 0xDFFF) {
                    free(s);
                    return jfail(p, "unpaired surrogate in \\u escape");
                }
                cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
            } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
                free(s);
                return jfail(p, "unpaired surrogate in \\u escape");
            }
            if (cp == 0) {
                free(s);
                return jfail(p, "\\u0000 in string not supported");
            }
            /* UTF-8 encoding is never longer than the 6 or 12 escape bytes consumed */
            if (cp < 0x80) {
                s[k++] = (char)cp;
            } else if (cp < 0x800) {
                s[k++] = (char)(0xC0 | cp >> 6);
                s[k++] = (char)(0x80 | (cp & 0x3F));
            } else if (cp < 0x10000) {
                s[k++] = (char)(0xE0 | cp >> 12);
                s[k++] = (char)(0x80 | ((cp >> 6) & 0x3F));
                s[k++] = (char)(0x80 | (cp & 0x3F));
            } else {
                s[k++] = (char)(0xF0 | cp >> 18);
                s[k++] = (char)(0x80 | ((cp >> 12) & 0x3F));
                s[k++] = (char)(0x80 | ((cp >> 6) & 0x3F));
                s[k++] = (char)(0x80 | (cp & 0x3F));
            }
            break;
        }
        default:
            free(s);
            p->pos--;
            return jfail(p, "bad escape in string");
        }
    }
    p->pos++; /* closing quote */
    s[k] = 0;
    *out = s;
    return 0;
}

/* RFC 8259 number grammar, then strtod on a bounded NUL-terminated copy. */
static int parse_number(jparser *p, double *out)
{
    size_t b = p->pos, i = p->pos;
    const char *t = p->text;
    if (i < p->n && t[i] == '-') i++;
    if (i >= p->n) return jfail(p, "bad number");
    if (t[i] == '0') {
        i++;
    } else if (t[i] >= '1' && t[i] <= '9') {
        while (i < p->n && t[i] >= '0' && t[i] <= '9') i++;
    } else {
        return jfail(p, "bad number");
    }
    if (i < p->n && t[i] == '.') {
        i++;
        if (i >= p->n || t[i] < '0' || t[i] > '9') return jfail(p, "bad number (digit expected after '.')");
        while (i < p->n && t[i] >= '0' && t[i] <= '9') i++;
    }
    if (i < p->n && (t[i] == 'e' || t[i] == 'E')) {
        i++;
        if (i < p->n && (t[i] == '+' || t[i] == '-')) i++;
        if (i >= p->n || t[i] < '0' || t[i] > '9') return jfail(p, "bad number (exponent digits expected)");
        while (i < p->n && t[i] >= '0' && t[i] <= '9') i++;
    }
    char tmp[512];
    if (i - b >= sizeof tmp) return jfail(p, "number literal too long");
    memcpy(tmp, t + b, i - b);
    tmp[i - b] = 0;
    double v = strtod(tmp, NULL);
    if (!isfinite(v)) return jfail(p, "number out of range");
    *out = v;
    p->pos = i;
    return 0;
}

static int parse_value(jparser *p, json *out, int depth);

/* Append one child to an array / object, growing geometrically. */
static int add_child(jparser *p, json *j, int *cap)
{
    if (j->n == *cap) {
        if (*cap > (1 << 28)) return jfail(p, "too many elements");
        int nc = *cap ? *cap * 2 : 4;
        json *ni = realloc(j->items, (size_t)nc * sizeof *ni);
        if (!ni) return jfail(p, "out of memory");
        j->items = ni;
        if (j->type == JSON_OBJECT) {
            char **nk = realloc(j->keys, (size_t)nc * sizeof *nk);
            if (!nk) return jfail(p, "out of memory");
            j->keys = nk;
        }
        *cap = nc;
    }
    memset(&j->items[j->n], 0, sizeof j->items[0]);
    if (j->type == JSON_OBJECT) j->keys[j->n] = NULL;
    j->n++;
    return 0;
}

static int cmp_keyp(const void *a, const void *b)
{
    return strcmp(**(char *const *const *)a, **(char *const *const *)b);
}

/* Duplicate keys: sort pointers to the keys and compare neighbours. */
static int check_duplicates(jparser *p, const json *j, size_t obj_pos)
{
    if (j->n < 2) return 0;
    char ***ks = malloc((size_t)j->n * sizeof *ks);
    if (!ks) return jfail(p, "out of memory");
    for (int i = 0; i < j->n; i++) ks[i] = &j->keys[i];
    qsort(ks, (size_t)j->n, sizeof *ks, cmp_keyp);
    for (int i = 1; i < j->n; i++)
        if (!strcmp(*ks[i - 1], *ks[i])) {
            /* report at the object's opening brace; name the key (truncated) */
            char msg[128];
            snprintf(msg, sizeof msg, "duplicate key \"%.80s\"", *ks[i]);
            free(ks);
            p->pos = obj_pos;
            return jfail(p, msg);
        }
    free(ks);
    return 0;
}

static int parse_container(jparser *p, json *out, int depth, int is_obj)
{
    size_t open_pos = p->pos;
    int cap = 0;
    out->type = is_obj ? JSON_OBJECT : JSON_ARRAY;
    p->pos++;
    jws(p);
    if (p->pos < p->n && p->text[p->pos] == (is_obj ? '}' : ']')) {
        p->pos++;
        return 0;
    }
    for (;;) {
        jws(p);
        if (add_child(p, out, &cap)) return -1;
        if (is_obj) {
            if (p->pos >= p->n || p->text[p->pos] != '"') return jfail(p, "object key (string) expected");
            if (parse_string(p, &out->keys[out->n - 1])) return -1;
            jws(p);
            if (p->pos >= p->n || p->text[p->pos] != ':') return jfail(p, "':' expected");
            p->pos++;
        }
        if (parse_value(p, &out->items[out->n - 1], depth + 1)) return -1;
        jws(p);
        if (p->pos >= p->n) return jfail(p, is_obj ? "unterminated object" : "unterminated array");
        char c = p->text[p->pos];
        if (c == ',') {
            p->pos++;
            continue;
        }
        if (c == (is_obj ? '}' : ']')) {
            p->pos++;
            break;
        }
        return jfail(p, is_obj ? "',' or '}' expected" : "',' or ']' expected");
    }
    if (is_obj) return check_duplicates(p, out, open_pos);
    return 0;
}

static int literal(jparser *p, const char *word)
{
    size_t l = strlen(word);
    if (p->n - p->pos < l || memcmp(p->text + p->pos, word, l) != 0) return jfail(p, "unexpected character");
    p->pos += l;
    return 0;
}

static int parse_value(jparser *p, json *out, int depth)
{
    memset(out, 0, sizeof *out);
    if (depth > JSON_MAX_DEPTH) return jfail(p, "nesting deeper than 64");
    if (++p->values > JSON_MAX_VALUES) return jfail(p, "more than 2097152 values");
    jws(p);
    if (p->pos >= p->n) return jfail(p, "unexpected end of input");
    char c = p->text[p->pos];
    switch (c) {
    case '{': return parse_container(p, out, depth, 1);
    case '[': return parse_container(p, out, depth, 0);
    case '"': out->type = JSON_STRING; return parse_string(p, &out->string);
    case 't': out->type = JSON_BOOL; out->number = 1; return literal(p, "true");
    case 'f': out->type = JSON_BOOL; return literal(p, "false");
    case 'n': out->type = JSON_NULL; return literal(p, "null");
    default:
        if (c == '-' || (c >= '0' && c <= '9')) {
            out->type = JSON_NUMBER;
            return parse_number(p, &out->number);
        }
        return jfail(p, "unexpected character");
    }
}

int json_parse(const char *text, size_t n, const char *name, json *out)
{
    jparser p = {text, n, 0, name, 0, 0};
    memset(out, 0, sizeof *out);
    if (parse_value(&p, out, 1) == 0) {
        jws(&p);
        if (p.pos == n) return 0;
        jfail(&p, "trailing characters after the JSON value");
    }
    json_free(out);
    return -1;
}

const json *json_get(const json *obj, const char *key)
{
    if (!obj || obj->type != JSON_OBJECT) return NULL;
    for (int i = 0; i < obj->n; i++)
        if (!strcmp(obj->keys[i], key)) return &obj->items[i];
    return NULL;
}

int json_get_int(const json *obj, const char *key, const char *name, long lo, long hi, long *out)
{
    const json *v = json_get(obj, key);
    if (!v) {
        mola_error("%s: missing key \"%s\"", name, key);
        return -1;
    }
    if (v->type != JSON_NUMBER || v->number != floor(v->number)) {
        mola_error("%s: \"%s\" must be an integer", name, key);
        return -1;
    }
    /* compare as doubles only inside (-2^63, 2^63), where the cast to long is defined */
    if (!(v->number > -9223372036854775808.0 && v->number < 9223372036854775808.0) ||
        (long)v->number < lo || (long)v->number > hi) {
        mola_error("%s: \"%s\" = %.17g out of range [%ld, %ld]", name, key, v->number, lo, hi);
        return -1;
    }
    *out = (long)v->number;
    return 0;
}

int json_get_string(const json *obj, const char *key, const char *name, const char **out)
{
    const json *v = json_get(obj, key);
    if (!v) {
        mola_error("%s: missing key \"%s\"", name, key);
        return -1;
    }
    if (v->type != JSON_STRING) {
        mola_error("%s: \"%s\" must be a string", name, key);
        return -1;
    }
    *out = v->string;
    return 0;
}

/* ---- string builder ---------------------------------------------------- */

static int sb_reserve(strbuf *b, size_t extra)
{
    if (b->failed) return -1;
    if (b->len + extra + 1 <= b->cap) return 0;
    size_t nc = b->cap ? b->cap : 256;
    while (nc < b->len + extra + 1) {
        if (nc > SIZE_MAX / 2) {
            b->failed = 1;
            return -1;
        }
        nc *= 2;
    }
    char *nb = realloc(b->buf, nc);
    if (!nb) {
        b->failed = 1;
        return -1;
    }
    b->buf = nb;
    b->cap = nc;
    return 0;
}

void sb_printf(strbuf *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int k = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (k < 0 || sb_reserve(b, (size_t)k)) {
        b->failed = 1;
        return;
    }
    va_start(ap, fmt);
    vsnprintf(b->buf + b->len, (size_t)k + 1, fmt, ap);
    va_end(ap);
    b->len += (size_t)k;
}

void sb_json_string(strbuf *b, const char *s)
{
    size_t l = strlen(s);
    if (l > SIZE_MAX / 6 - 2 || sb_reserve(b, l * 6 + 2)) {
        b->failed = 1;
        return;
    }
    char *o = b->buf + b->len;
    *o++ = '"';
    for (const unsigned char *c = (const unsigned char *)s; *c; c++) {
        switch (*c) {
        case '"': *o++ = '\\'; *o++ = '"'; break;
        case '\\': *o++ = '\\'; *o++ = '\\'; break;
        case '\n': *o++ = '\\'; *o++ = 'n'; break;
        case '\r': *o++ = '\\'; *o++ = 'r'; break;
        case '\t': *o++ = '\\'; *o++ = 't'; break;
        case '\b': *o++ = '\\'; *o++ = 'b'; break;
        case '\f': *o++ = '\\'; *o++ = 'f'; break;
        default:
            if (*c < 0x20) {
                o += sprintf(o, "\\u%04x", *c);
            } else {
                *o++ = (char)*c;
            }
        }
    }
    *o++ = '"';
    *o = 0;
    b->len = (size_t)(o - b->buf);
}

void sb_free(strbuf *b)
{
    free(b->buf);
    b->buf = NULL;
    b->len = b->cap = 0;
    b->failed = 0;
}
