/* safetensors.c — the safetensors model file (huggingface/safetensors layout).
 *
 *   u64 LE N | N bytes of JSON header | data section
 * header: {"__metadata__": {"k": "v"}, "name": {"dtype": "F32",
 *          "shape": [2, 3], "data_offsets": [begin, end]}, ...}
 * Offsets are relative to the data section.  The reader checks that every
 * tensor lies inside the data section, that end - begin = shape product *
 * itemsize, and that no two tensors overlap (checked by sorting, n log n).
 * The writer emits compact JSON with "__metadata__" first, tensors in the
 * order added, data packed in that order, and pads the header with spaces
 * to a multiple of 8 bytes as the Python/Rust library does, so the data
 * section starts 8-byte aligned. */
#include "io.h"
#include "util.h"
#include "mola_arch.h"

#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "safetensors.c hands out little-endian file data as is: port the byte swapping first"
#endif

#define ST_MAX_HEADER ((uint64_t)100 << 20) /* the reference library's limit: 100 MB */
#define ST_MAX_FILE ((size_t)1 << 36)

static const struct {
    const char *s;
    npy_dtype t;
} st_dtypes[] = {
    {"F32", NPY_F32}, {"F64", NPY_F64}, {"I8", NPY_I8},   {"U8", NPY_U8},
    {"I16", NPY_I16}, {"I32", NPY_I32}, {"I64", NPY_I64},
};

static const char *st_dtype_name(npy_dtype t)
{
    for (size_t i = 0; i < sizeof st_dtypes / sizeof st_dtypes[0]; i++)
        if (st_dtypes[i].t == t) return st_dtypes[i].s;
    return NULL;
}

static void st_free_tables(safetensors *st)
{
    for (int i = 0; i < st->n; i++) free(st->tensors[i].name);
    free(st->tensors);
    for (int i = 0; i < st->n_meta; i++) {
        free(st->meta_keys[i]);
        free(st->meta_values[i]);
    }
    free(st->meta_keys);
    free(st->meta_values);
    st->tensors = NULL;
    st->meta_keys = st->meta_values = NULL;
    st->n = st->n_meta = 0;
}

void st_close(safetensors *st)
{
    if (!st) return;
    st_free_tables(st);
    if (st->owns_file) free(st->file);
    st->file = NULL;
    st->file_size = 0;
    st->owns_file = 0;
}

static char *xstrdup(const char *s)
{
    size_t l = strlen(s);
    char *d = malloc(l + 1);
    if (d) memcpy(d, s, l + 1);
    return d;
}

/* A non-negative integral JSON number no larger than max. */
static int json_uint(const json *v, double max, uint64_t *out)
{
    if (!v || v->type != JSON_NUMBER || v->number < 0 || v->number != floor(v->number) || v->number > max)
        return -1;
    *out = (uint64_t)v->number;
    return 0;
}

typedef struct {
    uint64_t begin, end;
    int idx;
} st_span;

static int cmp_span(const void *a, const void *b)
{
    const st_span *x = a, *y = b;
    if (x->begin != y->begin) return x->begin < y->begin ? -1 : 1;
    if (x->end != y->end) return x->end < y->end ? -1 : 1;
    return 0;
}

/* One tensor entry of the header; returns 0 or -1 after mola_error. */
static int parse_entry(safetensors *st, const char *name, const char *key, const json *e, uint64_t data_size,
                       st_tensor *t, st_span *span)
{
    if (e->type != JSON_OBJECT) {
        mola_error("%s: tensor \"%.200s\": entry is not an object", name, key);
        return -1;
    }
    const json *dt = json_get(e, "dtype"), *sh = json_get(e, "shape"), *off = json_get(e, "data_offsets");
    if (!dt || dt->type != JSON_STRING) {
        mola_error("%s: tensor \"%.200s\": missing or non-string \"dtype\"", name, key);
        return -1;
    }
    int found = 0;
    for (size_t i = 0; i < sizeof st_dtypes / sizeof st_dtypes[0]; i++)
        if (!strcmp(dt->string, st_dtypes[i].s)) {
            t->dtype = st_dtypes[i].t;
            found = 1;
        }
    if (!found) {
        mola_error("%s: tensor \"%.200s\": unsupported dtype \"%.32s\"", name, key, dt->string);
        return -1;
    }
    if (!sh || sh->type != JSON_ARRAY) {
        mola_error("%s: tensor \"%.200s\": missing or non-array \"shape\"", name, key);
        return -1;
    }
    if (sh->n > MOLA_MAX_DIMS) {
        mola_error("%s: tensor \"%.200s\": rank %d above %d", name, key, sh->n, MOLA_MAX_DIMS);
        return -1;
    }
    t->ndim = sh->n;
    size_t count = 1;
    for (int i = 0; i < sh->n; i++) {
        uint64_t d;
        if (json_uint(&sh->items[i], 9007199254740992.0, &d)) {
            mola_error("%s: tensor \"%.200s\": shape[%d] is not a non-negative integer", name, key, i);
            return -1;
        }
        t->shape[i] = (int64_t)d;
        if (d > SIZE_MAX || mola_mul_ok(count, (size_t)d, &count)) {
            mola_error("%s: tensor \"%.200s\": shape product overflows", name, key);
            return -1;
        }
    }
    size_t nbytes;
    if (count > (size_t)INT64_MAX || mola_mul_ok(count, (size_t)npy_itemsize(t->dtype), &nbytes)) {
        mola_error("%s: tensor \"%.200s\": shape product overflows", name, key);
        return -1;
    }
    t->size = (int64_t)count;
    uint64_t b, en;
    if (!off || off->type != JSON_ARRAY || off->n != 2 || json_uint(&off->items[0], 1.8e19, &b) ||
        json_uint(&off->items[1], 1.8e19, &en)) {
        mola_error("%s: tensor \"%.200s\": \"data_offsets\" must be [begin, end] non-negative integers", name,
                   key);
        return -1;
    }
    if (b > en || en > data_size) {
        mola_error("%s: tensor \"%.200s\": data_offsets [%" PRIu64 ", %" PRIu64
                   "] outside the data section (%" PRIu64 " bytes)",
                   name, key, b, en, data_size);
        return -1;
    }
    if (en - b != (uint64_t)nbytes) {
        mola_error("%s: tensor \"%.200s\": data_offsets span %" PRIu64 " bytes, shape and dtype need %zu", name,
                   key, en - b, nbytes);
        return -1;
    }
    t->nbytes = nbytes;
    span->begin = b;
    span->end = en;
    (void)st;
    return 0;
}

/* The integrity entry (doc/fixed-point.md "Integrity"): metadata
 * ST_CRC_KEY = the CRC-32 (arch/mola_arch.h mola_crc32, zlib's) of the whole data
 * section as 8 lowercase hex digits, written by st_writer_save and
 * tools/convert_checkpoint.py; checked when present (older files have none). */
static int st_check_crc(const safetensors *st, const uint8_t *data, size_t n)
{
    const char *v = st_meta(st, ST_CRC_KEY);
    if (!v) return 0;
    uint32_t want = 0;
    int ok = strlen(v) == 8;
    for (int i = 0; ok && i < 8; i++) {
        const char ch = v[i];
        const int d = ch >= '0' && ch <= '9' ? ch - '0' : ch >= 'a' && ch <= 'f' ? ch - 'a' + 10 : -1;
        if (d < 0) ok = 0;
        want = want << 4 | (uint32_t)(d < 0 ? 0 : d);
    }
    if (!ok) {
        mola_error("%s: metadata \"%s\" is not 8 lowercase hex digits", st->path, ST_CRC_KEY);
        return -1;
    }
    if (mola_crc32(0, data, n) != want) {
        mola_error("%s: tensor data: CRC mismatch (metadata \"%s\" %s; the file is corrupted)", st->path, ST_CRC_KEY, v);
        return -1;
    }
    return 0;
}

int st_parse(safetensors *st, const uint8_t *buf, size_t n, const char *name)
{
    memset(st, 0, sizeof *st);
    snprintf(st->path, sizeof st->path, "%s", name);
    st->file = (uint8_t *)buf;
    st->file_size = n;
    if (n == 0) {
        mola_error("%s: empty file, expected safetensors", name);
        return -1;
    }
    if (n < 8) {
        mola_error("%s: truncated safetensors (header length cut off, %zu bytes)", name, n);
        return -1;
    }
    uint64_t hlen = 0;
    for (int i = 7; i >= 0; i--) hlen = hlen << 8 | buf[i];
    if (hlen > n - 8) {
        mola_error("%s: safetensors header length %" PRIu64 " beyond file size %zu", name, hlen, n);
        return -1;
    }
    if (hlen > ST_MAX_HEADER) {
        mola_error("%s: safetensors header length %" PRIu64 " above the 100 MB limit", name, hlen);
        return -1;
    }
    if (hlen < 2) {
        mola_error("%s: safetensors header length %" PRIu64 " too short", name, hlen);
        return -1;
    }
    if (buf[8] != '{') {
        mola_error("%s: not a safetensors file (header does not start with '{')", name);
        return -1;
    }
    json h;
    char hname[1200]; /* JSON offsets count from the header's first byte, file offset 8 */
    snprintf(hname, sizeof hname, "%s (JSON header at file offset 8)", name);
    if (json_parse((const char *)buf + 8, (size_t)hlen, hname, &h)) return -1;
    if (h.type != JSON_OBJECT) {
        mola_error("%s: safetensors header is not a JSON object", name);
        json_free(&h);
        return -1;
    }
    uint64_t data_size = (uint64_t)(n - 8 - (size_t)hlen);
    const uint8_t *data = buf + 8 + hlen;
    st_span *spans = NULL;
    int nt = 0;
    st->tensors = calloc((size_t)h.n + 1, sizeof *st->tensors);
    spans = calloc((size_t)h.n + 1, sizeof *spans);
    if (!st->tensors || !spans) {
        mola_error("%s: out of memory", name);
        goto fail;
    }
    for (int i = 0; i < h.n; i++) {
        const char *key = h.keys[i];
        const json *e = &h.items[i];
        if (!strcmp(key, "__metadata__")) {
            if (e->type != JSON_OBJECT) {
                mola_error("%s: \"__metadata__\" is not an object", name);
                goto fail;
            }
            st->meta_keys = calloc((size_t)e->n + 1, sizeof(char *));
            st->meta_values = calloc((size_t)e->n + 1, sizeof(char *));
            if (!st->meta_keys || !st->meta_values) {
                mola_error("%s: out of memory", name);
                goto fail;
            }
            for (int k = 0; k < e->n; k++) {
                if (e->items[k].type != JSON_STRING) {
                    mola_error("%s: metadata \"%.200s\" is not a string", name, e->keys[k]);
                    goto fail;
                }
                st->meta_keys[k] = xstrdup(e->keys[k]);
                st->meta_values[k] = xstrdup(e->items[k].string);
                st->n_meta = k + 1;
                if (!st->meta_keys[k] || !st->meta_values[k]) {
                    mola_error("%s: out of memory", name);
                    goto fail;
                }
            }
            continue;
        }
        st_tensor *t = &st->tensors[nt];
        if (parse_entry(st, name, key, e, data_size, t, &spans[nt])) goto fail;
        t->name = xstrdup(key);
        if (!t->name) {
            mola_error("%s: out of memory", name);
            goto fail;
        }
        t->data = data + spans[nt].begin;
        spans[nt].idx = nt;
        st->n = ++nt;
    }
    /* overlap: after sorting by begin, each non-empty span must start at or after the previous end */
    qsort(spans, (size_t)nt, sizeof *spans, cmp_span);
    uint64_t prev_end = 0;
    int prev = -1;
    for (int i = 0; i < nt; i++) {
        if (spans[i].begin == spans[i].end) continue;
        if (prev >= 0 && spans[i].begin < prev_end) {
            mola_error("%s: tensors \"%.200s\" and \"%.200s\" overlap in the data section", name,
                       st->tensors[prev].name, st->tensors[spans[i].idx].name);
            goto fail;
        }
        prev_end = spans[i].end;
        prev = spans[i].idx;
    }
    free(spans);
    json_free(&h);
    if (st_check_crc(st, data, (size_t)data_size)) {
        st_free_tables(st);
        return -1;
    }
    return 0;

fail:
    free(spans);
    json_free(&h);
    st_free_tables(st);
    return -1;
}

/* Regular files only: a FIFO would block in fopen, /dev/zero never ends. */
static int check_regular(const char *path)
{
    struct stat sb;
    if (stat(path, &sb) == 0 && !S_ISDIR(sb.st_mode) && !S_ISREG(sb.st_mode)) {
        mola_error("%s: not a regular file", path);
        return -1;
    }
    return 0;
}

int st_open(safetensors *st, const char *path)
{
    uint8_t *buf;
    size_t n;
    memset(st, 0, sizeof *st);
    if (check_regular(path)) return -1;
    if (mola_read_file(path, ST_MAX_FILE, &buf, &n)) return -1;
    if (st_parse(st, buf, n, path)) {
        free(buf);
        memset(st, 0, sizeof *st);
        return -1;
    }
    st->owns_file = 1;
    return 0;
}

const st_tensor *st_find(const safetensors *st, const char *name)
{
    for (int i = 0; i < st->n; i++)
        if (!strcmp(st->tensors[i].name, name)) return &st->tensors[i];
    return NULL;
}

const char *st_meta(const safetensors *st, const char *key)
{
    for (int i = 0; i < st->n_meta; i++)
        if (!strcmp(st->meta_keys[i], key)) return st->meta_values[i];
    return NULL;
}

static void fmt_shape(char *out, size_t cap, int ndim, const int64_t *shape)
{
    size_t k = (size_t)snprintf(out, cap, "(");
    for (int i = 0; i < ndim && k < cap; i++)
        k += (size_t)snprintf(out + k, cap - k, i ? ", %" PRId64 : "%" PRId64, shape[i]);
    if (ndim == 1 && k < cap) k += (size_t)snprintf(out + k, cap - k, ",");
    if (k < cap) snprintf(out + k, cap - k, ")");
}

int st_get_f32(const safetensors *st, const char *name, int ndim, const int64_t *shape, float **out)
{
    *out = NULL;
    const st_tensor *t = st_find(st, name);
    if (!t) {
        mola_error("%s: missing tensor %s", st->path, name);
        return -1;
    }
    if (t->dtype != NPY_F32) {
        mola_error("%s: tensor %s has dtype %s, expected F32", st->path, name, st_dtype_name(t->dtype));
        return -1;
    }
    int same = t->ndim == ndim;
    for (int i = 0; same && i < ndim; i++) same = t->shape[i] == shape[i];
    if (!same) {
        char a[256], b[256];
        fmt_shape(a, sizeof a, t->ndim, t->shape);
        fmt_shape(b, sizeof b, ndim, shape);
        mola_error("%s: tensor %s has shape %s, expected %s", st->path, name, a, b);
        return -1;
    }
    float *f = mola_malloc(t->nbytes);
    if (!f) return -1;
    if (t->nbytes) memcpy(f, t->data, t->nbytes);
    *out = f;
    return 0;
}

/* ---- writer ------------------------------------------------------------ */

typedef struct {
    char *name;
    npy_dtype dtype;
    int ndim;
    int64_t shape[MOLA_MAX_DIMS];
    void *data;
    size_t nbytes;
} st_entry;

struct st_writer {
    st_entry *e;
    int n, cap;
    char **mk, **mv;
    int nm, mcap;
};

st_writer *st_writer_new(void)
{
    st_writer *w = calloc(1, sizeof *w);
    if (!w) mola_error("st_writer_new: out of memory");
    return w;
}

void st_writer_free(st_writer *w)
{
    if (!w) return;
    for (int i = 0; i < w->n; i++) {
        free(w->e[i].name);
        free(w->e[i].data);
    }
    for (int i = 0; i < w->nm; i++) {
        free(w->mk[i]);
        free(w->mv[i]);
    }
    free(w->e);
    free(w->mk);
    free(w->mv);
    free(w);
}

int st_writer_add(st_writer *w, const char *name, npy_dtype dtype, int ndim, const int64_t *shape,
                  const void *data)
{
    if (!st_dtype_name(dtype)) {
        mola_error("st_writer_add: tensor %s: unknown dtype %d", name, (int)dtype);
        return -1;
    }
    if (!strcmp(name, "__metadata__")) {
        mola_error("st_writer_add: \"__metadata__\" is reserved, not a tensor name");
        return -1;
    }
    for (int i = 0; i < w->n; i++)
        if (!strcmp(w->e[i].name, name)) {
            mola_error("st_writer_add: duplicate tensor name %s", name);
            return -1;
        }
    size_t count = 1, nbytes;
    if (ndim < 0 || ndim > MOLA_MAX_DIMS || (ndim > 0 && !shape)) {
        mola_error("st_writer_add: tensor %s: rank %d not in 0..%d", name, ndim, MOLA_MAX_DIMS);
        return -1;
    }
    for (int i = 0; i < ndim; i++)
        if (shape[i] < 0 || (uint64_t)shape[i] > SIZE_MAX || mola_mul_ok(count, (size_t)shape[i], &count)) {
            mola_error("st_writer_add: tensor %s: invalid shape", name);
            return -1;
        }
    if (mola_mul_ok(count, (size_t)npy_itemsize(dtype), &nbytes)) {
        mola_error("st_writer_add: tensor %s: invalid shape", name);
        return -1;
    }
    if (nbytes && !data) {
        mola_error("st_writer_add: tensor %s: no data", name);
        return -1;
    }
    if (w->n == w->cap) {
        int nc = w->cap ? w->cap * 2 : 16;
        st_entry *ne = realloc(w->e, (size_t)nc * sizeof *ne);
        if (!ne) {
            mola_error("st_writer_add: out of memory");
            return -1;
        }
        w->e = ne;
        w->cap = nc;
    }
    st_entry *e = &w->e[w->n];
    memset(e, 0, sizeof *e);
    e->name = xstrdup(name);
    e->data = malloc(nbytes ? nbytes : 1);
    if (!e->name || !e->data) {
        free(e->name);
        free(e->data);
        mola_error("st_writer_add: out of memory (%zu bytes)", nbytes);
        return -1;
    }
    if (nbytes) memcpy(e->data, data, nbytes);
    e->dtype = dtype;
    e->ndim = ndim;
    for (int i = 0; i < ndim; i++) e->shape[i] = shape[i];
    e->nbytes = nbytes;
    w->n++;
    return 0;
}

int st_writer_meta(st_writer *w, const char *key, const char *value)
{
    for (int i = 0; i < w->nm; i++)
        if (!strcmp(w->mk[i], key)) { /* last value wins */
            char *v = xstrdup(value);
            if (!v) {
                mola_error("st_writer_meta: out of memory");
                return -1;
            }
            free(w->mv[i]);
            w->mv[i] = v;
            return 0;
        }
    if (w->nm == w->mcap) {
        int nc = w->mcap ? w->mcap * 2 : 8;
        char **nk = realloc(w->mk, (size_t)nc * sizeof *nk);
        if (!nk) {
            mola_error("st_writer_meta: out of memory");
            return -1;
        }
        w->mk = nk;
        char **nv = realloc(w->mv, (size_t)nc * sizeof *nv);
        if (!nv) {
            mola_error("st_writer_meta: out of memory");
            return -1;
        }
        w->mv = nv;
        w->mcap = nc;
    }
    char *k = xstrdup(key), *v = xstrdup(value);
    if (!k || !v) {
        free(k);
        free(v);
        mola_error("st_writer_meta: out of memory");
        return -1;
    }
    w->mk[w->nm] = k;
    w->mv[w->nm] = v;
    w->nm++;
    return 0;
}

int st_writer_save(st_writer *w, const char *path)
{
    strbuf h = {0};
    sb_printf(&h, "{");
    /* the integrity entry last in the metadata (st_check_crc), whatever the caller copied */
    uint32_t crc = 0;
    for (int i = 0; i < w->n; i++) crc = mola_crc32(crc, w->e[i].data, w->e[i].nbytes);
    sb_printf(&h, "\"__metadata__\":{");
    for (int i = 0; i < w->nm; i++) {
        if (!strcmp(w->mk[i], ST_CRC_KEY)) continue;
        sb_json_string(&h, w->mk[i]);
        sb_printf(&h, ":");
        sb_json_string(&h, w->mv[i]);
        sb_printf(&h, ",");
    }
    sb_printf(&h, "\"%s\":\"%08lx\"}", ST_CRC_KEY, (unsigned long)crc);
    uint64_t off = 0;
    for (int i = 0; i < w->n; i++) {
        const st_entry *e = &w->e[i];
        sb_printf(&h, ",");
        sb_json_string(&h, e->name);
        sb_printf(&h, ":{\"dtype\":\"%s\",\"shape\":[", st_dtype_name(e->dtype));
        for (int d = 0; d < e->ndim; d++) sb_printf(&h, d ? ",%" PRId64 : "%" PRId64, e->shape[d]);
        sb_printf(&h, "],\"data_offsets\":[%" PRIu64 ",%" PRIu64 "]}", off, off + (uint64_t)e->nbytes);
        off += e->nbytes;
    }
    sb_printf(&h, "}");
    while (!h.failed && h.len % 8) sb_printf(&h, " ");
    if (h.failed) {
        sb_free(&h);
        mola_error("%s: out of memory building the safetensors header", path);
        return -1;
    }
    uint8_t len8[8];
    for (int i = 0; i < 8; i++) len8[i] = (uint8_t)((uint64_t)h.len >> (8 * i));
    mola_out o;
    if (mola_out_open(&o, path)) {
        sb_free(&h);
        return -1;
    }
    int bad = fwrite(len8, 1, 8, o.fp) != 8 || fwrite(h.buf, 1, h.len, o.fp) != h.len;
    for (int i = 0; !bad && i < w->n; i++)
        bad = w->e[i].nbytes && fwrite(w->e[i].data, 1, w->e[i].nbytes, o.fp) != w->e[i].nbytes;
    sb_free(&h);
    if (bad) {
        mola_out_abort(&o);
        mola_error("%s: write failed", path);
        return -1;
    }
    return mola_out_commit(&o);
}
