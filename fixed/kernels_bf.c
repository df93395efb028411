/* kernels_bf.c — the block-floating kernels of the editing backward (fixed/edit.c;
 * formats and ranges: fixed_kernels.h, doc/fixed-point.md "Editing in integers").
 * Their dispatchers call the plain loops (kernels_isa.h: an ISA file may add variants). */
#include <string.h>

#include "kernels_impl.h"
#include "kernels_isa.h"

void bf_renorm_s32_ref(int32_t *g, size_t n, int *e)
{
    uint64_t mx = 0;
    for (size_t i = 0; i < n; i++) {
        const uint64_t a = abs_u64(g[i]);
        if (a > mx) mx = a;
    }
    if (!mx) return;
    const int sh = FX_BF_BITS - bitlen_u64(mx); /* > 0: left */
    if (sh == 0) return;
    for (size_t i = 0; i < n; i++) g[i] = (int32_t)shift_s64(g[i], sh);
    *e -= sh;
}

void bf_renorm_s32(int32_t *g, size_t n, int *e) { bf_renorm_s32_ref(g, n, e); }

void fx_chmul_get(const fx_chmul *c, int o, int32_t *m, int *x)
{
    const int i1 = c->per_ch1 ? o : 0;
    int32_t mm = c->m1[i1];
    int xx = (int)c->x1[i1] + c->extra_e;
    if (c->m2) {
        const int i2 = c->per_ch2 ? o : 0;
        /* (m1 2^(x1-31)) (m2 2^(x2-31)) = round(m1 m2 / 2^31) 2^(x1 + x2 - 31) */
        mm = (int32_t)rdbpot64((int64_t)mm * c->m2[i2], 31);
        xx += (int)c->x2[i2];
    }
    *m = mm;
    *x = xx;
}

void bf_scale_rows_s32_ref(int32_t *out, const int32_t *g, int C, int T, const fx_chmul *cm, int *e)
{
    int X = 0, any = 0;
    for (int o = 0; o < C; o++) {
        int32_t m;
        int x;
        fx_chmul_get(cm, o, &m, &x);
        if (m && (!any || x > X)) X = x, any = 1;
    }
    if (!any) { /* all multipliers zero */
        memset(out, 0, sizeof(int32_t) * (size_t)C * (size_t)T);
        return;
    }
    for (int o = 0; o < C; o++) {
        int32_t m;
        int x;
        fx_chmul_get(cm, o, &m, &x);
        const int sh = 31 + X - x; /* >= 31 for m != 0 */
        for (int t = 0; t < T; t++) {
            const size_t i = (size_t)o * (size_t)T + (size_t)t;
            out[i] = (int32_t)(m == 0 || sh >= 63 ? 0 : rdbpot64((int64_t)g[i] * m, sh));
        }
    }
    *e += X;
}

void bf_scale_rows_s32(int32_t *out, const int32_t *g, int C, int T, const fx_chmul *cm, int *e)
{
    bf_scale_rows_s32_ref(out, g, C, T, cm, e);
}

size_t bf_conv1d_backward_s32_buffer_size(int T) { return (size_t)T * sizeof(int64_t); }

/* acc: one input channel's T int64 sums, so the inner loop runs along time (integer sums:
 * the order does not change a bit). */
void bf_conv1d_backward_s32_ref(int32_t *dx, const int32_t *u, const fx_conv1d_params *p, int Cin, int T,
                                int Cout, int *e, void *scratch)
{
    const int K = p->K, pad = p->pad, dil = p->dilation;
    const int Tout = fx_conv1d_out_len(T, K, 1, pad, dil);
    int64_t *acc = (int64_t *)scratch; // (T)
    uint64_t umax = 0, wmax = 0;
    for (size_t i = 0; i < (size_t)Cout * (size_t)Tout; i++) {
        const uint64_t a = abs_u64(u[i]);
        if (a > umax) umax = a;
    }
    for (int i = 0; i < Cin; i++) {
        uint64_t s = 0;
        for (int o = 0; o < Cout; o++)
            for (int k = 0; k < K; k++) s += abs_u64(p->w[((size_t)o * (size_t)Cin + (size_t)i) * (size_t)K + (size_t)k]);
        if (s > wmax) wmax = s;
    }
    int sh = bitlen_u64(umax * wmax) - FX_BF_BITS; /* umax <= 2^31, wmax < 2^31: no wrap */
    if (sh < 0) sh = 0;
    for (int i = 0; i < Cin; i++) {
        memset(acc, 0, sizeof(int64_t) * (size_t)T);
        for (int o = 0; o < Cout; o++) {
            const int8_t *w = p->w + ((size_t)o * (size_t)Cin + (size_t)i) * (size_t)K; // (K)
            const int32_t *uo = u + (size_t)o * (size_t)Tout;          // (Tout)
            for (int k = 0; k < K; k++) {
                const int64_t wk = w[k];
                const int off = pad - k * dil; /* x[i, ti] fed output frame ti + off at tap k */
                int lo = -off, hi = Tout - off; /* ti with 0 <= ti + off < Tout */
                if (lo < 0) lo = 0;
                if (hi > T) hi = T;
                if (!wk) continue;
                for (int ti = lo; ti < hi; ti++) acc[ti] += wk * uo[ti + off];
            }
        }
        for (int ti = 0; ti < T; ti++) dx[(size_t)i * (size_t)T + (size_t)ti] = (int32_t)rdbpot64(acc[ti], sh);
    }
    *e += sh;
}

void bf_conv1d_backward_s32(int32_t *dx, const int32_t *u, const fx_conv1d_params *p, int Cin, int T, int Cout,
                            int *e, void *scratch)
{
    bf_conv1d_backward_s32_ref(dx, u, p, Cin, T, Cout, e, scratch);
}

void bf_act_backward_s32_ref(int32_t *g, size_t n, int act, int32_t leaky_m, int32_t leaky_e, const uint8_t *mask,
                             size_t at)
{
    for (size_t i = 0; i < n; i++) {
        const size_t b = at + i;
        if ((mask[b >> 3] >> (b & 7)) & 1u) continue;
        g[i] = act == FX_ACT_LEAKY ? (int32_t)shift_s64((int64_t)g[i] * leaky_m, (int)leaky_e - 31) : 0;
    }
}

void bf_act_backward_s32(int32_t *g, size_t n, int act, int32_t leaky_m, int32_t leaky_e, const uint8_t *mask,
                         size_t at)
{
    bf_act_backward_s32_ref(g, n, act, leaky_m, leaky_e, mask, at);
}

void bf_add_s32_ref(int32_t *a, int *ea, const int32_t *b, int eb, size_t n)
{
    const int E = *ea > eb ? *ea : eb;
    for (size_t i = 0; i < n; i++) {
        const int64_t v = shift_s64(a[i], *ea - E) + shift_s64(b[i], eb - E); /* each |.| < 2^31 */
        a[i] = sat_s32(v);
    }
    *ea = E;
    bf_renorm_s32_ref(a, n, ea);
}

void bf_add_s32(int32_t *a, int *ea, const int32_t *b, int eb, size_t n) { bf_add_s32_ref(a, ea, b, eb, n); }

void bf_upsample2_backward_s32_ref(int32_t *dx, const int32_t *g, int C, int T)
{
    for (int c = 0; c < C; c++)
        for (int t = 0; t < T; t++)
            dx[(size_t)c * (size_t)T + (size_t)t] = sat_add_s32(g[(size_t)c * 2 * (size_t)T + (size_t)(2 * t)], g[(size_t)c * 2 * (size_t)T + (size_t)(2 * t) + 1]);
}

void bf_upsample2_backward_s32(int32_t *dx, const int32_t *g, int C, int T)
{
    bf_upsample2_backward_s32_ref(dx, g, C, T);
}
