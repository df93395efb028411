/* fx_vectors.h — run one fixed-point kernel test vector and compare it, integer by integer.
 *
 * The same code runs on the host (tests/test_fixed_kernels.c reads the .npy
 * files of vectors/fixed/kernels/) and on Cortex-M (cortexm/test_main.c, the
 * vectors compiled in as const arrays by tools/fixed_vectors_to_c.py), so
 * both print the same report.  Vector format (doc/fixed-point.md "Test vectors"):
 *   params  int32: [MOLA_FIXED_VECTOR_VERSION, MOLA_FIXED_ROUNDING_ID, kernel parameters...]
 *   in[0..] the kernel's input arrays (int8/int16/int32/int64), in the order of
 *           fx_vectors.c's table; an optional array (bias, beta) may be empty
 *   out     the expected output (several outputs are concatenated)
 * C99, no malloc: the caller supplies one work buffer (outputs, copies of
 * in-place inputs, scratch); fx_vector_work_bytes() says how much is needed.
 */
#ifndef MOLA_FX_VECTORS_H
#define MOLA_FX_VECTORS_H

#include <stddef.h>
#include <stdint.h>

typedef enum { FX_I8 = 0, FX_I16 = 1, FX_I32 = 2, FX_I64 = 3 } fx_dtype;

typedef struct {
    int dtype;        /* fx_dtype */
    int32_t n;        /* number of elements */
    const void *data; /* n values, suitably aligned */
} fx_array;

#define FX_MAX_INPUTS 6
typedef struct {
    const char *id;     /* "conv1d_s16_stride2", unique */
    const char *kernel; /* "conv1d_s16", ... (fx_vector_kernel) */
    fx_array params;    /* int32 */
    int n_in;
    fx_array in[FX_MAX_INPUTS];
    fx_array out;       /* expected */
} fx_case;

typedef struct {
    int32_t n_out;   /* elements compared */
    int32_t index;   /* first differing element, -1 if none */
    int64_t got, want;
    uint32_t hash;   /* FNV-1a of the computed output values (as int64, byte order independent) */
    const char *why; /* static message for a status < 0 */
} fx_result;

enum { FX_OK = 0, FX_DIFFER = 1, FX_BAD = -1, FX_NOWORK = -2, FX_UNKNOWN = -3 };

/* Run c with the fast (variant 0: the dispatcher of fixed_kernels.h) or the reference
 * (variant 1: the _ref twin) implementation
 * and compare with c->out.  Returns FX_OK, FX_DIFFER (r->index, got, want
 * set) or a negative status (r->why says what is malformed).  Every size and
 * range is validated first, so a corrupted vector cannot make the kernel read
 * or write out of bounds. */
int fx_vector_run(const fx_case *c, int variant, void *work, size_t work_bytes, fx_result *r);

/* The kernels the runner knows (its table, in order): i in [0, fx_vector_n_kernels()),
 * NULL outside. */
int fx_vector_n_kernels(void);
const char *fx_vector_kernel(int i);

#endif
