/* testutil.h — shared helpers of the cmocka test programs.
 * Tests run from the repository root; golden vectors live under vectors/. */
#ifndef MOLA_TESTUTIL_H
#define MOLA_TESTUTIL_H

#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <cmocka.h>

#include "io/io.h"
#include "io/util.h"

/* Load vectors/<rel> as float32 or fail the test with the loader's message. */
static inline float *tu_load(const char *rel, tensor *t)
{
    char path[1024];
    snprintf(path, sizeof path, "vectors/%s", rel);
    if (npy_read(path, t) != 0) fail_msg("%s", mola_last_error());
    if (t->dtype != NPY_F32) fail_msg("%s: expected float32", path);
    return (float *)t->data;
}

/* max |a-b| / (atol + max|b|): the relative error of a whole tensor, scaled
 * by the reference's largest magnitude so that values near zero do not
 * dominate. */
static inline double tu_rel_err(const float *a, const float *b, size_t n)
{
    double maxb = 0, maxd = 0;
    for (size_t i = 0; i < n; i++) {
        double d = fabs((double)a[i] - (double)b[i]);
        if (!(d <= maxd)) maxd = d; /* NaN propagates */
        if (fabs(b[i]) > maxb) maxb = fabs(b[i]);
    }
    return maxd / (maxb > 1e-30 ? maxb : 1e-30);
}

#define assert_close(a, b, n, tol)                                                                 \
    do {                                                                                           \
        double e_ = tu_rel_err((a), (b), (n));                                                     \
        if (!(e_ <= (tol))) fail_msg("relative error %.3g above %.3g", e_, (double)(tol));         \
    } while (0)

/* 1 when the path exists (for tests that skip without ../shared). */
static inline int tu_exists(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

#endif
