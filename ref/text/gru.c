/* gru.c — bidirectional GRU forward and backward (see gru.h). */
#include "gru.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kernels/kernels.h"
#include "grad/kernels_backward.h"
#include "io/util.h"

static float sigmoidf(float x) { return 1.0f / (1.0f + expf(-x)); }

void gru_bi_forward(evaluator_gru_acts g[2], float *cat, const evaluator_gru w[2], const float *h0, const float *x,
                    const int *steps, int B, int S, int In, int H)
{
    int Smax = 0;
    for (int b = 0; b < B; b++)
        if (steps[b] > Smax) Smax = steps[b];
    const size_t H3 = (size_t)3 * H;
    for (int d = 0; d < 2; d++) {
        evaluator_gru_acts *a = &g[d];
        /* xg (B, S, 3H) = W_ih x + b_ih for the positions each row uses */
        for (int b = 0; b < B; b++)
            linear(a->xg + (size_t)b * S * H3, x + (size_t)b * S * In, w[d].w_ih, w[d].b_ih, steps[b], In, 3 * H);
        for (int b = 0; b < B; b++) memcpy(a->h + (size_t)b * H, h0 + (size_t)d * H, (size_t)H * sizeof(float));
        for (int s = 0; s < Smax; s++) {
            const float *hs = a->h + (size_t)s * B * H;  // (B, H)
            float *hn = a->h + (size_t)(s + 1) * B * H;  // (B, H)
            float *hg = a->hg + (size_t)s * B * H3;      // (B, 3H)
            float *gt = a->gates + (size_t)s * B * H3;   // (B, 3H)
            /* hg (B, 3H) = W_hh h + b_hh, computed only for the rows still
             * running (gathered, multiplied, scattered back) once some have
             * ended: lengths vary, and this product is most of the cost */
            int nb = 0;
            for (int b = 0; b < B; b++) nb += s < steps[b];
            if (nb == B) {
                linear(hg, hs, w[d].w_hh, w[d].b_hh, B, H, 3 * H);
            } else {
                for (int b = 0, k = 0; b < B; b++)
                    if (s < steps[b]) memcpy(a->hbuf + (size_t)k++ * H, hs + (size_t)b * H, (size_t)H * sizeof(float));
                linear(a->gbuf, a->hbuf, w[d].w_hh, w[d].b_hh, nb, H, 3 * H);
                for (int b = 0, k = 0; b < B; b++)
                    if (s < steps[b]) memcpy(hg + (size_t)b * H3, a->gbuf + (size_t)k++ * H3, H3 * sizeof(float));
            }
            for (int b = 0; b < B; b++) {
                const float *hp = hs + (size_t)b * H;
                float *hb = hn + (size_t)b * H;
                float *gb = gt + (size_t)b * H3;
                if (s >= steps[b]) { /* finished: carry the state */
                    memcpy(hb, hp, (size_t)H * sizeof(float));
                    memset(gb, 0, H3 * sizeof(float));
                    memset(hg + (size_t)b * H3, 0, H3 * sizeof(float));
                    continue;
                }
                int pos = d == 0 ? s : steps[b] - 1 - s;
                const float *xb = a->xg + ((size_t)b * S + pos) * H3; // (3H) r, z, n
                const float *hgb = hg + (size_t)b * H3;
                for (int i = 0; i < H; i++) {
                    float r = sigmoidf(xb[i] + hgb[i]);
                    float z = sigmoidf(xb[H + i] + hgb[H + i]);
                    float n = tanhf(xb[2 * H + i] + r * hgb[2 * H + i]);
                    gb[i] = r;
                    gb[H + i] = z;
                    gb[2 * H + i] = n;
                    hb[i] = (1.0f - z) * n + z * hp[i];
                }
            }
        }
        for (int b = 0; b < B; b++)
            memcpy(cat + (size_t)b * 2 * H + (size_t)d * H, a->h + ((size_t)Smax * B + b) * H,
                   (size_t)H * sizeof(float));
    }
}

/* Backward through time, one direction after the other.  Per running row
 * and step, with dh = d loss / d h' (the state after the step):
 *   dz = dh (h - n), dn = dh (1 - z), d h += dh z        (the blend)
 *   dpre_n = dn (1 - n^2); dpre_z = dz z (1 - z)
 *   dhg_n = dpre_n r; dr = dpre_n hg_n; dpre_r = dr r (1 - r)
 * dxg = [dpre_r, dpre_z, dpre_n] goes to W_ih / b_ih / x after the loop;
 * dhg = [dpre_r, dpre_z, dhg_n] goes through W_hh h + b_hh at once for the
 * whole batch (rows that have ended have dhg = 0 and carry dh unchanged). */
int gru_bi_backward(float *dx, evaluator_gru dw[2], float *dh0, const float *dcat, const evaluator_gru_acts g[2],
                    const evaluator_gru w[2], const float *x, const int *steps, int B, int S, int In, int H)
{
    int Smax = 0;
    for (int b = 0; b < B; b++)
        if (steps[b] > Smax) Smax = steps[b];
    const size_t H3 = (size_t)3 * H;
    float *dxg = mola_malloc(((size_t)B * S + 3 * (size_t)B) * H3 * sizeof(float)); // (B, S, 3H)
    if (!dxg) return -1;
    float *dhg = dxg + (size_t)B * S * H3; // (B, 3H)
    float *dh = dhg + (size_t)B * H3;      // (B, H)
    float *dhp = dh + (size_t)B * H3;      // (B, H) (room for 3H: same block)
    for (int d = 0; d < 2; d++) {
        const evaluator_gru_acts *a = &g[d];
        memset(dxg, 0, (size_t)B * S * H3 * sizeof(float));
        for (int b = 0; b < B; b++)
            memcpy(dh + (size_t)b * H, dcat + (size_t)b * 2 * H + (size_t)d * H, (size_t)H * sizeof(float));
        for (int s = Smax - 1; s >= 0; s--) {
            const float *hs = a->h + (size_t)s * B * H;             // (B, H) state before the step
            const float *hg = a->hg + (size_t)s * B * H3;           // (B, 3H)
            const float *gt = a->gates + (size_t)s * B * H3;        // (B, 3H)
            for (int b = 0; b < B; b++) {
                float *dhgb = dhg + (size_t)b * H3;
                const float *dhb = dh + (size_t)b * H;
                float *dhpb = dhp + (size_t)b * H;
                if (s >= steps[b]) {
                    memset(dhgb, 0, H3 * sizeof(float));
                    memcpy(dhpb, dhb, (size_t)H * sizeof(float));
                    continue;
                }
                int pos = d == 0 ? s : steps[b] - 1 - s;
                float *dxb = dxg + ((size_t)b * S + pos) * H3;
                const float *gb = gt + (size_t)b * H3, *hgb = hg + (size_t)b * H3, *hp = hs + (size_t)b * H;
                for (int i = 0; i < H; i++) {
                    float r = gb[i], z = gb[H + i], n = gb[2 * H + i], dhi = dhb[i];
                    float dz = dhi * (hp[i] - n), dn = dhi * (1.0f - z);
                    float dpre_n = dn * (1.0f - n * n);
                    float dpre_z = dz * z * (1.0f - z);
                    float dpre_r = dpre_n * hgb[2 * H + i] * r * (1.0f - r);
                    dxb[i] = dpre_r;
                    dxb[H + i] = dpre_z;
                    dxb[2 * H + i] = dpre_n;
                    dhgb[i] = dpre_r;
                    dhgb[H + i] = dpre_z;
                    dhgb[2 * H + i] = dpre_n * r;
                    dhpb[i] = dhi * z;
                }
            }
            // dhp (B, H) += dhg @ W_hh; dW_hh += dhg^T h; db_hh += sum dhg
            linear_backward(dhp, dw[d].w_hh, dw[d].b_hh, dhg, hs, w[d].w_hh, B, H, 3 * H);
            memcpy(dh, dhp, (size_t)B * H * sizeof(float));
        }
        for (int b = 0; b < B; b++)
            for (int i = 0; i < H; i++) dh0[(size_t)d * H + i] += dh[(size_t)b * H + i];
        for (int b = 0; b < B; b++)
            linear_backward(dx ? dx + (size_t)b * S * In : NULL, dw[d].w_ih, dw[d].b_ih, dxg + (size_t)b * S * H3,
                            x + (size_t)b * S * In, w[d].w_ih, steps[b], In, 3 * H);
    }
    free(dxg);
    return 0;
}
