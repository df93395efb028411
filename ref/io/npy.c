/* npy.c — the .npy tensor format (numpy's format.py, versions 1.0/2.0/3.0).
 *
 * Layout: "\x93NUMPY", major, minor, header length (u16 LE for 1.x, u32 LE
 * for 2.x/3.x), a Python dict literal
 *   {'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }
 * padded with spaces and a final '\n', then the raw C-order data.
 * The writer reproduces numpy 1.24's np.save byte for byte (version 1.0,
 * 21 - len(repr(shape[0])) spare spaces for in-place growth, padding so the
 * data starts on a 64-byte boundary), so files compare equal with `cmp`.
 * The host is assumed little-endian (x86-64, AArch64, Cortex-M). */
#include "io.h"
#include "util.h"

#include <inttypes.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "npy.c copies little-endian file data as is: port the byte swapping first"
#endif

/* Largest .npy file we agree to read (the bundled model and vectors are far smaller). */
#define NPY_MAX_FILE ((size_t)1 << 36)

int npy_itemsize(npy_dtype t)
{
    switch (t) {
    case NPY_F32: return 4;
    case NPY_F64: return 8;
    case NPY_I8: return 1;
    case NPY_U8: return 1;
    case NPY_I16: return 2;
    case NPY_I32: return 4;
    case NPY_I64: return 8;
    }
    return 0;
}

/* numpy's dtype.descr strings: 1-byte types have no byte order ('|'). */
const char *npy_descr(npy_dtype t)
{
    switch (t) {
    case NPY_F32: return "<f4";
    case NPY_F64: return "<f8";
    case NPY_I8: return "|i1";
    case NPY_U8: return "|u1";
    case NPY_I16: return "<i2";
    case NPY_I32: return "<i4";
    case NPY_I64: return "<i8";
    }
    return "?";
}

void tensor_free(tensor *t)
{
    if (!t) return;
    free(t->data);
    t->data = NULL;
    t->ndim = 0;
    t->size = 0;
}

/* Element count and byte count of a shape; -1 (no message) if a dimension
 * is negative or the product overflows size_t / int64. */
static int shape_bytes(npy_dtype dtype, int ndim, const int64_t *shape, int64_t *count, size_t *bytes)
{
    size_t n = 1;
    if (ndim < 0 || ndim > MOLA_MAX_DIMS) return -1;
    for (int i = 0; i < ndim; i++) {
        if (shape[i] < 0) return -1;
        if ((uint64_t)shape[i] > SIZE_MAX || mola_mul_ok(n, (size_t)shape[i], &n)) return -1;
    }
    if (n > (size_t)INT64_MAX) return -1;
    size_t b;
    if (mola_mul_ok(n, (size_t)npy_itemsize(dtype), &b)) return -1;
    *count = (int64_t)n;
    *bytes = b;
    return 0;
}

static int dtype_ok(npy_dtype d) { return npy_itemsize(d) > 0; }

int tensor_alloc(tensor *t, npy_dtype dtype, int ndim, const int64_t *shape)
{
    int64_t count;
    size_t bytes;
    memset(t, 0, sizeof *t);
    if (!dtype_ok(dtype)) {
        mola_error("tensor_alloc: unknown dtype %d", (int)dtype);
        return -1;
    }
    if ((ndim > 0 && !shape) || shape_bytes(dtype, ndim, shape, &count, &bytes)) {
        mola_error("tensor_alloc: invalid shape (rank %d, negative or overflowing)", ndim);
        return -1;
    }
    t->data = mola_calloc(bytes ? bytes : 1, 1);
    if (!t->data) return -1;
    t->ndim = ndim;
    for (int i = 0; i < ndim; i++) t->shape[i] = shape[i];
    t->size = count;
    t->dtype = dtype;
    return 0;
}

/* ---- header parser: a tiny reader for the Python dict literal ---------- */

typedef struct {
    const char *s, *end;
    const char *name;
    const char *err; /* first problem found (static string) */
} hdr_reader;

static void skip_ws(hdr_reader *r)
{
    while (r->s < r->end && (*r->s == ' ' || *r->s == '\t' || *r->s == '\n' || *r->s == '\r')) r->s++;
}

static int expect(hdr_reader *r, char c)
{
    skip_ws(r);
    if (r->s < r->end && *r->s == c) {
        r->s++;
        return 0;
    }
    return -1;
}

/* A quoted Python string without escapes ('...' or "..."), copied into out. */
static int read_pystr(hdr_reader *r, char *out, size_t cap)
{
    skip_ws(r);
    if (r->s >= r->end || (*r->s != '\'' && *r->s != '"')) return -1;
    char q = *r->s++;
    size_t k = 0;
    while (r->s < r->end && *r->s != q) {
        if (*r->s == '\\' || k + 1 >= cap) return -1;
        out[k++] = *r->s++;
    }
    if (r->s >= r->end) return -1;
    r->s++;
    out[k] = 0;
    return 0;
}

static int read_dim(hdr_reader *r, int64_t *out)
{
    skip_ws(r);
    if (r->s >= r->end || *r->s < '0' || *r->s > '9') {
        if (r->s < r->end && *r->s == '-') r->err = "negative dimension in shape";
        return -1;
    }
    uint64_t v = 0;
    while (r->s < r->end && *r->s >= '0' && *r->s <= '9') {
        unsigned d = (unsigned)(*r->s - '0');
        if (v > ((uint64_t)INT64_MAX - d) / 10) {
            r->err = "dimension in shape too large";
            return -1;
        }
        v = v * 10 + d;
        r->s++;
    }
    if (r->s < r->end && *r->s == 'L') r->s++; /* Python 2 long literal */
    *out = (int64_t)v;
    return 0;
}

/* "(a, b, ...)" with an optional trailing comma; "()" is a scalar. */
static int read_shape(hdr_reader *r, int *ndim, int64_t *shape)
{
    if (expect(r, '(')) return -1;
    *ndim = 0;
    skip_ws(r);
    if (r->s < r->end && *r->s == ')') {
        r->s++;
        return 0;
    }
    for (;;) {
        if (*ndim >= MOLA_MAX_DIMS) {
            r->err = "too many dimensions (more than 8)";
            return -1;
        }
        if (read_dim(r, &shape[*ndim])) return -1;
        (*ndim)++;
        skip_ws(r);
        if (r->s < r->end && *r->s == ')') {
            r->s++;
            return 0;
        }
        if (expect(r, ',')) return -1;
        skip_ws(r);
        if (r->s < r->end && *r->s == ')') {
            r->s++;
            return 0;
        }
    }
}

static int read_bool(hdr_reader *r, int *out)
{
    skip_ws(r);
    size_t left = (size_t)(r->end - r->s);
    if (left >= 4 && !memcmp(r->s, "True", 4)) {
        r->s += 4;
        *out = 1;
        return 0;
    }
    if (left >= 5 && !memcmp(r->s, "False", 5)) {
        r->s += 5;
        *out = 0;
        return 0;
    }
    return -1;
}

/* Map a descr string to a dtype; sets *msg for the cases worth naming. */
static int parse_descr(const char *d, npy_dtype *out, const char **msg)
{
    static const struct {
        const char *s;
        npy_dtype t;
    } tab[] = {
        {"<f4", NPY_F32}, {"<f8", NPY_F64}, {"|i1", NPY_I8}, {"<i1", NPY_I8}, {"|u1", NPY_U8},
        {"<u1", NPY_U8},  {"<i2", NPY_I16}, {"<i4", NPY_I32}, {"<i8", NPY_I64},
    };
    for (size_t i = 0; i < sizeof tab / sizeof tab[0]; i++)
        if (!strcmp(d, tab[i].s)) {
            *out = tab[i].t;
            return 0;
        }
    *msg = d[0] == '>' ? "big-endian data not supported" : "unsupported dtype";
    return -1;
}

int npy_parse(const uint8_t *buf, size_t n, const char *name, tensor *out)
{
    memset(out, 0, sizeof *out);
    if (n == 0) {
        mola_error("%s: empty file, expected .npy", name);
        return -1;
    }
    if (n < 8 || memcmp(buf, "\x93NUMPY", 6) != 0) {
        mola_error("%s: not a .npy file (bad magic)", name);
        return -1;
    }
    int major = buf[6], minor = buf[7];
    if ((major != 1 && major != 2 && major != 3) || minor != 0) {
        mola_error("%s: unsupported .npy version %d.%d", name, major, minor);
        return -1;
    }
    size_t lenbytes = major == 1 ? 2 : 4;
    if (n < 8 + lenbytes) {
        mola_error("%s: truncated .npy (header length cut off)", name);
        return -1;
    }
    uint64_t hlen = major == 1 ? (uint64_t)buf[8] | (uint64_t)buf[9] << 8
                               : (uint64_t)buf[8] | (uint64_t)buf[9] << 8 | (uint64_t)buf[10] << 16 |
                                     (uint64_t)buf[11] << 24;
    size_t start = 8 + lenbytes;
    if (hlen > n - start) {
        mola_error("%s: truncated .npy (header length %" PRIu64 " beyond file size %zu)", name, hlen,
                   n);
        return -1;
    }
    hdr_reader r = {(const char *)buf + start, (const char *)buf + start + hlen, name, NULL};
    int have_descr = 0, have_fortran = 0, have_shape = 0, fortran = 0, ndim = 0;
    int64_t shape[MOLA_MAX_DIMS];
    char descr[32] = "";
    npy_dtype dtype = NPY_F32;
    if (expect(&r, '{')) goto syntax;
    for (;;) {
        char key[32];
        skip_ws(&r);
        if (r.s < r.end && *r.s == '}') {
            r.s++;
            break;
        }
        if (read_pystr(&r, key, sizeof key) || expect(&r, ':')) goto syntax;
        if (!strcmp(key, "descr") && !have_descr) {
            if (read_pystr(&r, descr, sizeof descr)) {
                skip_ws(&r);
                if (r.s < r.end && *r.s == '[') r.err = "structured dtypes are not supported";
                goto syntax;
            }
            have_descr = 1;
        } else if (!strcmp(key, "fortran_order") && !have_fortran) {
            if (read_bool(&r, &fortran)) goto syntax;
            have_fortran = 1;
        } else if (!strcmp(key, "shape") && !have_shape) {
            if (read_shape(&r, &ndim, shape)) goto syntax;
            have_shape = 1;
        } else {
            r.err = "unexpected or repeated key in header";
            goto syntax;
        }
        skip_ws(&r);
        if (r.s < r.end && *r.s == ',') {
            r.s++;
            continue;
        }
        if (expect(&r, '}')) goto syntax;
        break;
    }
    skip_ws(&r);
    while (r.s < r.end && *r.s == 0) r.s++; /* very old writers padded with NULs */
    if (r.s != r.end) {
        r.err = "trailing bytes after the header dict";
        goto syntax;
    }
    if (!have_descr || !have_fortran || !have_shape) {
        mola_error("%s: .npy header lacks %s", name,
                   !have_descr ? "'descr'" : !have_fortran ? "'fortran_order'" : "'shape'");
        return -1;
    }
    const char *msg = NULL;
    if (parse_descr(descr, &dtype, &msg)) {
        mola_error("%s: %s (descr '%s')", name, msg, descr);
        return -1;
    }
    if (fortran) {
        mola_error("%s: fortran_order True not supported (C order required)", name);
        return -1;
    }
    int64_t count;
    size_t bytes;
    if (shape_bytes(dtype, ndim, shape, &count, &bytes)) {
        mola_error("%s: shape too large (element count overflows)", name);
        return -1;
    }
    size_t data_at = start + (size_t)hlen, have = n - data_at;
    if (have != bytes) {
        mola_error("%s: data %s than the shape says (%zu bytes, expected %zu)", name,
                   have < bytes ? "shorter" : "longer", have, bytes);
        return -1;
    }
    out->data = mola_malloc(bytes ? bytes : 1);
    if (!out->data) {
        mola_error("%s: out of memory (%zu bytes)", name, bytes);
        return -1;
    }
    if (bytes) memcpy(out->data, buf + data_at, bytes);
    out->ndim = ndim;
    for (int i = 0; i < ndim; i++) out->shape[i] = shape[i];
    out->size = count;
    out->dtype = dtype;
    return 0;

syntax:
    mola_error("%s: bad .npy header at byte %zu: %s", name,
               start + (size_t)(r.s - ((const char *)buf + start)),
               r.err ? r.err : "not a dict literal {'descr': ..., 'fortran_order': ..., 'shape': ...}");
    return -1;
}

/* A FIFO would block in fopen and /dev/zero would never end: read regular
 * files only (directories get util's "is a directory" message). */
static int check_regular(const char *path)
{
    struct stat st;
    if (stat(path, &st) == 0 && !S_ISDIR(st.st_mode) && !S_ISREG(st.st_mode)) {
        mola_error("%s: not a regular file", path);
        return -1;
    }
    return 0;
}

int npy_read(const char *path, tensor *out)
{
    uint8_t *buf;
    size_t n;
    memset(out, 0, sizeof *out);
    if (check_regular(path)) return -1;
    if (mola_read_file(path, NPY_MAX_FILE, &buf, &n)) return -1;
    int rc = npy_parse(buf, n, path, out);
    free(buf);
    return rc;
}

int npy_read_f32(const char *path, tensor *out, int min_ndim, int max_ndim)
{
    if (npy_read(path, out)) return -1;
    if (out->dtype != NPY_F32) {
        mola_error("%s: dtype %s, expected float32 (<f4)", path, npy_descr(out->dtype));
        tensor_free(out);
        return -1;
    }
    if (out->ndim < min_ndim || out->ndim > max_ndim) {
        if (min_ndim == max_ndim)
            mola_error("%s: rank %d, expected %d", path, out->ndim, min_ndim);
        else
            mola_error("%s: rank %d, expected %d..%d", path, out->ndim, min_ndim, max_ndim);
        tensor_free(out);
        return -1;
    }
    const float *x = out->data;
    for (int64_t i = 0; i < out->size; i++)
        if (!isfinite(x[i])) {
            mola_error("%s: NaN or Inf at element %" PRId64, path, i);
            tensor_free(out);
            return -1;
        }
    return 0;
}

/* ---- writer ------------------------------------------------------------ */

/* Build the 1.0 header exactly as numpy 1.24 np.save does; returns its
 * length (a multiple of 64) or 0 if the arguments are invalid. */
static size_t npy_header(char *h, size_t cap, npy_dtype dtype, int ndim, const int64_t *shape)
{
    char shp[8 * 24 + 8];
    size_t k = 0;
    shp[k++] = '(';
    for (int i = 0; i < ndim; i++)
        k += (size_t)snprintf(shp + k, sizeof shp - k, i ? ", %" PRId64 : "%" PRId64, shape[i]);
    if (ndim == 1) shp[k++] = ',';
    shp[k++] = ')';
    shp[k] = 0;
    int len = snprintf(h + 10, cap - 10, "{'descr': '%s', 'fortran_order': False, 'shape': %s, }",
                       npy_descr(dtype), shp);
    size_t hl = (size_t)len;
    if (ndim > 0) { /* numpy's GROWTH_AXIS_MAX_DIGITS = 21 spare spaces */
        char d0[24];
        int dl = snprintf(d0, sizeof d0, "%" PRId64, shape[0]);
        for (int i = dl; i < 21; i++) h[10 + hl++] = ' ';
    }
    size_t pad = 64 - ((10 + hl + 1) % 64);
    for (size_t i = 0; i < pad; i++) h[10 + hl++] = ' ';
    h[10 + hl++] = '\n';
    memcpy(h, "\x93NUMPY\x01\x00", 8);
    h[8] = (char)(hl & 0xff);
    h[9] = (char)(hl >> 8);
    return 10 + hl;
}

static int check_args(const char *what, npy_dtype dtype, const void *data, int ndim, const int64_t *shape,
                      size_t *bytes)
{
    int64_t count;
    if (!dtype_ok(dtype)) {
        mola_error("%s: unknown dtype %d", what, (int)dtype);
        return -1;
    }
    if ((ndim > 0 && !shape) || shape_bytes(dtype, ndim, shape, &count, bytes)) {
        mola_error("%s: invalid shape (rank %d)", what, ndim);
        return -1;
    }
    if (*bytes && !data) {
        mola_error("%s: no data", what);
        return -1;
    }
    return 0;
}

int npy_serialize(npy_dtype dtype, const void *data, int ndim, const int64_t *shape, uint8_t **buf,
                  size_t *n)
{
    char h[512];
    size_t bytes;
    *buf = NULL;
    *n = 0;
    if (check_args("npy_serialize", dtype, data, ndim, shape, &bytes)) return -1;
    size_t hl = npy_header(h, sizeof h, dtype, ndim, shape);
    if (bytes > SIZE_MAX - hl) {
        mola_error("npy_serialize: tensor too large");
        return -1;
    }
    uint8_t *b = mola_malloc(hl + bytes);
    if (!b) return -1;
    memcpy(b, h, hl);
    if (bytes) memcpy(b + hl, data, bytes);
    *buf = b;
    *n = hl + bytes;
    return 0;
}

int npy_write(const char *path, npy_dtype dtype, const void *data, int ndim, const int64_t *shape)
{
    char h[512];
    size_t bytes;
    if (check_args(path, dtype, data, ndim, shape, &bytes)) return -1;
    size_t hl = npy_header(h, sizeof h, dtype, ndim, shape);
    mola_out o;
    if (mola_out_open(&o, path)) return -1;
    if (fwrite(h, 1, hl, o.fp) != hl || (bytes && fwrite(data, 1, bytes, o.fp) != bytes)) {
        mola_out_abort(&o);
        mola_error("%s: write failed", path);
        return -1;
    }
    return mola_out_commit(&o);
}

int npy_write_f32(const char *path, const float *data, int ndim, const int64_t *shape)
{
    return npy_write(path, NPY_F32, data, ndim, shape);
}
