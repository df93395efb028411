/* io.h — the file formats of the float reference: .npy tensors, safetensors
 * model files and the small JSON subset their headers use.
 *
 * Every reader validates everything it is given (magic, header syntax,
 * dtype, byte order, shape products against the file size, offsets inside
 * the data section, finite values) and reports problems through mola_error()
 * (util.h) with the file's name.  Parsers work on a memory buffer so the
 * fuzz targets (tests/fuzz/) can drive them without touching the disk.
 */
#ifndef MOLA_IO_H
#define MOLA_IO_H

#include <stddef.h>
#include <stdint.h>

#define MOLA_MAX_DIMS 8

/* ---- .npy ----------------------------------------------------------- */

typedef enum { NPY_F32 = 0, NPY_F64, NPY_I8, NPY_U8, NPY_I16, NPY_I32, NPY_I64 } npy_dtype;

/* A dense C-order tensor owned by whoever holds it (free with tensor_free). */
typedef struct {
    int ndim;
    int64_t shape[MOLA_MAX_DIMS];
    int64_t size;   /* product of shape (1 for ndim 0) */
    npy_dtype dtype;
    void *data;     /* size * itemsize bytes */
} tensor;

int npy_itemsize(npy_dtype t);
const char *npy_descr(npy_dtype t); /* "<f4", "<i1", ... */
void tensor_free(tensor *t);
/* Allocate a zeroed tensor of the given shape and dtype. */
int tensor_alloc(tensor *t, npy_dtype dtype, int ndim, const int64_t *shape);

/* Parse a .npy image in memory (version 1.0, 2.0 or 3.0; little-endian;
 * C order; descr one of npy_descr()).  `name` is used in messages only.
 * Rejects: bad magic or version, header not a dict literal, a big-endian or
 * unknown dtype, fortran_order True, negative / overflowing shapes, data
 * shorter or longer than the shape says. */
int npy_parse(const uint8_t *buf, size_t n, const char *name, tensor *out);
/* Read a float32 tensor from `path`: parse, require dtype <f4, require every
 * value finite ("path: NaN or Inf at element i").  min_ndim..max_ndim bound
 * the rank. */
int npy_read_f32(const char *path, tensor *out, int min_ndim, int max_ndim);
/* Read any supported dtype (no finiteness check). */
int npy_read(const char *path, tensor *out);
/* Write atomically (util.h: tmp file + rename). */
int npy_write(const char *path, npy_dtype dtype, const void *data, int ndim, const int64_t *shape);
int npy_write_f32(const char *path, const float *data, int ndim, const int64_t *shape);
/* Serialise to a new buffer (for tests and for embedding). */
int npy_serialize(npy_dtype dtype, const void *data, int ndim, const int64_t *shape, uint8_t **buf,
                  size_t *n);

/* ---- JSON (the subset safetensors headers and model configs use) ----- */

typedef enum { JSON_NULL, JSON_BOOL, JSON_NUMBER, JSON_STRING, JSON_ARRAY, JSON_OBJECT } json_type;

typedef struct json {
    json_type type;
    double number;        /* JSON_NUMBER (and 0/1 for JSON_BOOL) */
    char *string;         /* JSON_STRING: NUL-terminated, escapes decoded */
    int n;                /* ARRAY / OBJECT: number of children */
    char **keys;          /* OBJECT: keys[i] names items[i] */
    struct json *items;   /* ARRAY / OBJECT children */
} json;

/* Parse text[0..n) (need not be NUL-terminated).  Depth limited to 64,
 * strings to 16 MiB; duplicate object keys are an error.  On error the
 * message names `name` and the byte offset. */
int json_parse(const char *text, size_t n, const char *name, json *out);
void json_free(json *j);
const json *json_get(const json *obj, const char *key); /* NULL if absent or not an object */
/* Convenience readers: 0 on success, -1 (with an error naming name/key) if
 * missing or of the wrong type / not an integer / out of [lo, hi]. */
int json_get_int(const json *obj, const char *key, const char *name, long lo, long hi, long *out);
int json_get_string(const json *obj, const char *key, const char *name, const char **out);
/* Append a JSON string literal (with escapes) of s to a growing buffer. */
typedef struct {
    char *buf;
    size_t len, cap;
    int failed;
} strbuf;
void sb_printf(strbuf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void sb_json_string(strbuf *b, const char *s);
void sb_free(strbuf *b);

/* ---- safetensors --------------------------------------------------- */
/* Layout: u64 little-endian header length N, N bytes of JSON
 * {"name": {"dtype": "F32", "shape": [..], "data_offsets": [a, b]}, ...,
 *  "__metadata__": {"key": "string value", ...}}, then the data section;
 * offsets are relative to the data section, must lie inside it, must match
 * shape * itemsize, and may not overlap. */

typedef struct {
    char *name;
    npy_dtype dtype;      /* F32, F64, I8, U8, I16, I32, I64 as in npy_dtype */
    int ndim;
    int64_t shape[MOLA_MAX_DIMS];
    int64_t size;         /* elements */
    const uint8_t *data;  /* inside the file buffer; alignment not guaranteed */
    size_t nbytes;
} st_tensor;

typedef struct {
    uint8_t *file;        /* whole file (owned when opened with st_open) */
    size_t file_size;
    int owns_file;
    int n;
    st_tensor *tensors;
    int n_meta;
    char **meta_keys, **meta_values;
    char path[1024];
} safetensors;

/* Parse a safetensors image in memory (the buffer must outlive st). */
int st_parse(safetensors *st, const uint8_t *buf, size_t n, const char *name);
/* The metadata entry that carries the CRC-32 of the data section (every file
 * st_writer_save writes has it; st_parse checks it when present and refuses a
 * mismatch: "PATH: tensor data: CRC mismatch ..."). */
#define ST_CRC_KEY "mola_crc32"
/* Read and parse a file. */
int st_open(safetensors *st, const char *path);
void st_close(safetensors *st);
const st_tensor *st_find(const safetensors *st, const char *name);
const char *st_meta(const safetensors *st, const char *key); /* NULL if absent */
/* Copy tensor `name` as float32 into a new buffer, requiring dtype F32 and
 * exactly the given shape ("path: tensor X has shape (a, b), expected
 * (c, d)"; "path: missing tensor X"). */
int st_get_f32(const safetensors *st, const char *name, int ndim, const int64_t *shape, float **out);

/* Writer: collect tensors and metadata, then write atomically.  Tensors are
 * written in the order added; data is copied at st_writer_add time. */
typedef struct st_writer st_writer;
st_writer *st_writer_new(void);
int st_writer_add(st_writer *w, const char *name, npy_dtype dtype, int ndim, const int64_t *shape,
                  const void *data);
int st_writer_meta(st_writer *w, const char *key, const char *value);
int st_writer_save(st_writer *w, const char *path);
void st_writer_free(st_writer *w);

#endif
