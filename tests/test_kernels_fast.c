/* test_kernels_fast.c — the vectorised elementwise paths of ref/kernels/kernels.c.
 *
 * expf_fast against glibc's expf over a dense set of inputs (at most 2 ulp,
 * the bound stated in kernels.h), its special values, and silu / sigmoid /
 * swiglu (expf_fast, in blocks of 8) against their libm _naive versions on
 * every length around the block size, in place and out of place.  The
 * PyTorch vectors of tests/test_kernels.c check the fast kernels end to end.
 */
#include "testutil.h"

#include <stdint.h>

#include "kernels/kernels.h"
#include "mola_arch.h"

/* The distance in representable floats between a and b (both finite or
 * equal infinities), through the integer order of the bit patterns. */
static int64_t ulp_dist(float a, float b)
{
    int32_t ia, ib;
    memcpy(&ia, &a, 4);
    memcpy(&ib, &b, 4);
    int64_t ka = ia < 0 ? -(int64_t)(ia & 0x7fffffff) : ia, kb = ib < 0 ? -(int64_t)(ib & 0x7fffffff) : ib;
    return ka > kb ? ka - kb : kb - ka;
}

static float from_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, 4);
    return f;
}

/* Every 13th float bit pattern in [-104, 90] (the whole domain from 0 to
 * overflow) and every float in [-1, -0.5] and [0.5, 1] (a full binade each
 * way, every mantissa), at most 2 ulp from libm. */
static void test_expf_fast_ulp(void **state)
{
    (void)state;
    int64_t worst = 0;
    float worst_x = 0;
    uint32_t hi_pos = 0x42b40000u; /* 90.0 */
    uint32_t hi_neg = 0xc2d00000u; /* -104.0 */
    for (int sign = 0; sign < 2; sign++) {
        uint32_t top = sign ? hi_neg & 0x7fffffffu : hi_pos;
        for (uint32_t m = 0; m <= top; m += 13) {
            float x = from_bits(m | (sign ? 0x80000000u : 0));
            int64_t d = ulp_dist(expf_fast(x), expf(x));
            if (d > worst) worst = d, worst_x = x;
        }
        for (uint32_t m = 0x3f000000u; m <= 0x3f800000u; m++) {
            float x = from_bits(m | (sign ? 0x80000000u : 0));
            int64_t d = ulp_dist(expf_fast(x), expf(x));
            if (d > worst) worst = d, worst_x = x;
        }
    }
    print_message("expf_fast                  max %lld ulp from libm expf (at x = %.9g)\n", (long long)worst,
                  (double)worst_x);
    assert_true(worst <= 2);
}

static void test_expf_fast_special(void **state)
{
    (void)state;
    assert_true(expf_fast(0.0f) == 1.0f);
    assert_true(expf_fast(-0.0f) == 1.0f);
    assert_true(isinf(expf_fast(INFINITY)) && expf_fast(INFINITY) > 0);
    assert_true(expf_fast(-INFINITY) == 0.0f);
    assert_true(isinf(expf_fast(89.0f)));
    assert_true(isinf(expf_fast(1e30f)));
    assert_true(expf_fast(-104.0f) == 0.0f);
    assert_true(expf_fast(-1e30f) == 0.0f);
    assert_true(isnan(expf_fast(NAN)));
    assert_true(isnan(expf_fast(-NAN)));
    /* the largest finite result and the smallest normal one */
    assert_true(isfinite(expf_fast(88.72f)) && ulp_dist(expf_fast(88.72f), expf(88.72f)) <= 2);
    assert_true(ulp_dist(expf_fast(-87.3f), expf(-87.3f)) <= 2);
    /* subnormal results: within 2 ulp of the subnormal grid too */
    for (float x = -103.9f; x < -87.0f; x += 0.37f) assert_true(ulp_dist(expf_fast(x), expf(x)) <= 2);
}

static double rel(float a, float b)
{
    double d = fabs((double)a - b), m = fabs((double)b);
    return m > 1e-30 ? d / m : d;
}

/* silu, sigmoid, swiglu against the libm versions, lengths 0..40 (blocks
 * of 8 plus every remainder), in place and out of place, inputs over
 * [-100, 100] including the saturated tails. */
static void test_activations_fast(void **state)
{
    (void)state;
    enum { NMAX = 41 };
    float inp[2 * NMAX * 3], a[2 * NMAX * 3], b[2 * NMAX * 3], c[2 * NMAX * 3];
    mola_rng r;
    mola_rng_seed(&r, 99);
    double worst = 0;
    for (int n = 0; n < NMAX; n++) {
        for (int i = 0; i < 2 * n * 3; i++) {
            double u = (double)(mola_rng_next(&r) >> 11) / 9007199254740992.0;
            inp[i] = (float)(i % 5 == 0 ? 200 * u - 100 : 24 * u - 12);
        }
        size_t m = (size_t)n * 3;
        for (int k = 0; k < 2; k++) {
            if (k == 0) {
                silu(a, inp, m);
                silu_naive(b, inp, m);
            } else {
                sigmoid(a, inp, m);
                sigmoid_naive(b, inp, m);
            }
            memcpy(c, inp, sizeof(float) * m);
            if (k == 0) silu(c, c, m);
            else sigmoid(c, c, m);
            for (size_t i = 0; i < m; i++) {
                assert_true(c[i] == a[i]); /* in place = out of place */
                double e = rel(a[i], b[i]);
                if (e > worst) worst = e;
                assert_true(e <= 1e-6);
            }
        }
        /* swiglu on (3, n): a and g halves of each row */
        swiglu(a, inp, 3, n);
        swiglu_naive(b, inp, 3, n);
        for (int i = 0; i < 3 * n; i++) {
            double e = rel(a[i], b[i]);
            if (e > worst) worst = e;
            assert_true(e <= 1e-6);
        }
    }
    print_message("silu/sigmoid/swiglu fast   max relative difference %.3g from libm versions\n", worst);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_expf_fast_ulp),
        cmocka_unit_test(test_expf_fast_special),
        cmocka_unit_test(test_activations_fast),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
