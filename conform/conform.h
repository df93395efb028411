/* conform.h — the golden-vector suite: manifest parser, comparison rules and
 * the runner behind `mola conform` (doc/vectors.md is the format, versioned).
 *
 * vectors/MANIFEST.tsv lists every vector: id, engine (float / fixed), stage
 * (kernel name or pipeline stage), model, comparison rule and tolerances,
 * rounding mode, format version, stage parameters, and the input and output
 * .npy files (paths relative to the vectors directory) with the SHA-256 of
 * each.  The runner checks every file's SHA-256 first, runs the stage through
 * the float reference (ref/) or the integer engine (fixed/), and compares:
 *   exact     every element equal (fixed point; any integer output)
 *   allclose  |a - b| <= atol + rtol |b| for every element
 *   nmse      sum (a - b)^2 / sum b^2 <= atol (long pipelines)
 * One line per vector, then "N passed, N failed".
 */
#ifndef MOLA_CONFORM_H
#define MOLA_CONFORM_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#define CONFORM_FORMAT_VERSION 1
#define CONFORM_MAX_FILES 12
/* The stage of rows that list shipped files checked by SHA-256 only (rule exact, nothing run). */
#define CONFORM_STAGE_SHA256 "sha256"

typedef struct {
    char role[32];   /* "inp", "weight", "model", "out", ... */
    char path[256];  /* relative to the vectors directory, no "..", not absolute */
    uint8_t sha256[32];
} conform_file;

typedef struct {
    char id[128];        /* unique: "float.kernel.conv1d_k3p1", "fixed.kernel.srdhm_edges" */
    char engine[8];      /* "float" or "fixed" */
    char stage[48];      /* kernel or pipeline stage: "conv1d", "encode", "srdhm", ... */
    char model[48];      /* "t2m-small", ... or "-" */
    char rule[16];       /* "exact", "allclose", "nmse" */
    double atol, rtol;   /* allclose: per element; nmse: atol is the bound */
    char rounding[48];   /* "ieee754-binary32-rne", "double-rounding-v1" */
    int version;         /* CONFORM_FORMAT_VERSION */
    char params[128];    /* "k=v,k=v" or "" */
    int n_in, n_out;
    conform_file in[CONFORM_MAX_FILES], out[CONFORM_MAX_FILES];
} conform_vector;

typedef struct {
    int version; /* from the "# mola-vectors\t<version>" first line */
    int n;
    conform_vector *v;
} conform_manifest;

/* SHA-256 (FIPS 180-4) of data[0..n). */
void conform_sha256(uint8_t out[32], const void *data, size_t n);

/* Parse a manifest image text[0..n) (need not be NUL-terminated).  Rejects
 * (mola_error naming `name` and the line): a missing or other-version first
 * line, a row without its 12 tab-separated fields, an unknown engine or
 * rule, a tolerance that is not a finite number >= 0, a file list item not
 * "role:path:64 hex digits", a path that is absolute or contains "..",
 * overlong fields, more than CONFORM_MAX_FILES files, duplicate ids.
 * 0 / -1; on error *m is empty. */
int conform_manifest_parse(conform_manifest *m, const char *text, size_t n, const char *name);
void conform_manifest_free(conform_manifest *m);

/* The float kernels the runner calls for the kernel vectors, through this
 * table so that a test can swap one for a perturbed copy and prove the
 * suite catches it (tests/test_conform.c).  Defaults: ref/kernels/kernels.h. */
typedef struct {
    void (*conv1d)(float *out, const float *inp, const float *weight, const float *bias, int Cin, int B, int T,
                   int Cout, int K, int stride, int pad, int dilation, float *scratch);
    void (*linear)(float *out, const float *inp, const float *weight, const float *bias, int N, int Din,
                   int Dout);
    void (*layernorm)(float *out, const float *inp, const float *gamma, const float *beta, int N, int D,
                      float eps);
    void (*sigmoid)(float *out, const float *inp, size_t n);
    void (*silu)(float *out, const float *inp, size_t n);
    void (*swiglu)(float *out, const float *inp, int N, int H);
} conform_float_kernels;
extern conform_float_kernels conform_kernels;
void conform_kernels_reset(void);

typedef struct {
    const char *engine; /* "float", "fixed" or NULL (both) */
    const char *filter; /* run only ids containing this string, or NULL */
    int verbose;        /* print the first element out of tolerance, its index and values */
    FILE *out;          /* the report (stdout if NULL) */
} conform_options;

/* Run the vectors of dir/MANIFEST.tsv.  *passed / *failed count vectors.
 * Returns 0 when the manifest was read (whatever the vectors did), -1 with
 * mola_error when it could not be (missing, malformed, no vector selected). */
int conform_run(const char *dir, const conform_options *o, int *passed, int *failed);

#endif
