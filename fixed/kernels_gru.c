/* kernels_gru.c — the GRU step of the integer text encoder (fixed_kernels.h
 * "kernels_gru.c"; the float twin is ref/text/gru.c gru_bi_forward, torch.nn.GRU's
 * equations: r, z = sigmoid, n = tanh(W_in x + b_in + r (W_hn h + b_hn)),
 * h' = (1 - z) n + z h).  C99, integers only. */
#include "fixed_kernels.h"
#include "requant.h"

int32_t fx_tanh_q15(int32_t x, int32_t tanh_m, int32_t tanh_e)
{
    const int32_t t = 2 * fx_sigmoid_q15(x, tanh_m, tanh_e) - 32768; /* 2 sigmoid(2x) - 1, Q15 */
    return t > 32767 ? 32767 : t < -32767 ? -32767 : t;
}

size_t gru_step_s16_buffer_size(int H)
{
    const size_t gh = ((size_t)3 * (size_t)H * sizeof(int16_t) + 15u) / 16u * 16u;
    return gh + linear_s16_buffer_size(1, H, 3 * H);
}

/* The gates from gi and gh (both (3H) Q11): the elementwise half of the step. */
static void gru_gates(int16_t *h_out, const int16_t *h, const int16_t *gi, const int16_t *gh, const fx_gru_params *p,
                      int H)
{
    for (int i = 0; i < H; i++) {
        const int32_t r = fx_sigmoid_q15((int32_t)gi[i] + gh[i], p->sig_m, p->sig_e);
        const int32_t z = fx_sigmoid_q15((int32_t)gi[H + i] + gh[H + i], p->sig_m, p->sig_e);
        const int32_t pre_n = (int32_t)gi[2 * H + i] + rdbpot(r * (int32_t)gh[2 * H + i], 15); /* |r gh| <= 2^30 */
        const int32_t n = fx_tanh_q15(pre_n, p->tanh_m, p->tanh_e);
        const int64_t zd = (int64_t)z * (int64_t)((int32_t)h[i] - n); /* |.| <= 2^15 (2^16 - 1) */
        h_out[i] = sat_s16(n + (int32_t)rdbpot64(zd, 15));
    }
}

void gru_step_s16_ref(int16_t *h_out, const int16_t *h, const int16_t *gi, const fx_gru_params *p, int H,
                      void *scratch)
{
    int16_t *gh = (int16_t *)scratch; // (3H) Q11
    linear_s16_ref(gh, h, &p->whh, 1, H, 3 * H);
    gru_gates(h_out, h, gi, gh, p, H);
}

void gru_step_s16(int16_t *h_out, const int16_t *h, const int16_t *gi, const fx_gru_params *p, int H, void *scratch)
{
#if defined(MOLA_KERNELS_REF)
    gru_step_s16_ref(h_out, h, gi, p, H, scratch);
#else
    int16_t *gh = (int16_t *)scratch; // (3H) Q11, then the linear's scratch
    const size_t off = ((size_t)3 * (size_t)H * sizeof(int16_t) + 15u) / 16u * 16u;
    linear_s16(gh, h, &p->whh, 1, H, 3 * H, (uint8_t *)scratch + off);
    gru_gates(h_out, h, gi, gh, p, H);
#endif
}
