/* kernels_backward.c — backward passes of the float kernels (kernels_backward.h).
 *
 * Each function differentiates loss = sum(out * dout) for its forward
 * kernel in kernels.c and ACCUMULATES into the gradient buffers.  Checked
 * in tests/test_kernels_backward.c against PyTorch autograd and against
 * central finite differences of double-precision forwards.
 */
#include "kernels_backward.h"

#include <cblas.h>
#include <math.h>
#include <string.h>

#include "kernels/kernels.h"

/* ---- conv1d ------------------------------------------------------------ */

void conv1d_backward_naive(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                           const float *weight, int Cin, int B, int T, int Cout, int K, int stride, int pad,
                           int dilation)
{
    // dinp (Cin, B, T), dweight (Cout, Cin, K), dbias (Cout), dout (Cout, B, Tout), inp (Cin, B, T)
    int Tout = conv1d_out_len(T, K, stride, pad, dilation);
    for (int o = 0; o < Cout; o++) {
        if (dbias) {
            float acc = 0.0f;
            for (int b = 0; b < B; b++)
                for (int t = 0; t < Tout; t++) acc += dout[((size_t)o * B + b) * Tout + t];
            dbias[o] += acc;
        }
        for (int c = 0; c < Cin; c++) {
            const float *w = weight + ((size_t)o * Cin + c) * K;
            float *dw = dweight ? dweight + ((size_t)o * Cin + c) * K : NULL;
            for (int k = 0; k < K; k++) {
                float acc = 0.0f;
                for (int b = 0; b < B; b++) {
                    const float *g = dout + ((size_t)o * B + b) * Tout;
                    const float *x = inp + ((size_t)c * B + b) * T;
                    float *dx = dinp ? dinp + ((size_t)c * B + b) * T : NULL;
                    for (int t = 0; t < Tout; t++) {
                        int ti = t * stride - pad + k * dilation; /* padded taps get no gradient */
                        if (ti < 0 || ti >= T) continue;
                        acc += g[t] * x[ti];
                        if (dx) dx[ti] += w[k] * g[t];
                    }
                }
                if (dw) dw[k] += acc;
            }
        }
    }
}

/* The transpose of conv1d_im2col: dinp[c][b][ti] += dcol[c*K + k][b*Tout + t]; the
 * zero-padding entries are dropped. */
static void col2im(float *dinp, const float *dcol, int Cin, int B, int T, int K, int stride, int pad, int dilation)
{
    int Tout = conv1d_out_len(T, K, stride, pad, dilation);
    size_t N = (size_t)B * Tout;
    for (int c = 0; c < Cin; c++)
        for (int k = 0; k < K; k++) {
            const float *row = dcol + ((size_t)c * K + k) * N;
            int off = k * dilation - pad;
            for (int b = 0; b < B; b++) {
                float *dx = dinp + ((size_t)c * B + b) * T;
                const float *r = row + (size_t)b * Tout;
                for (int t = 0; t < Tout; t++) {
                    int ti = t * stride + off;
                    if (ti >= 0 && ti < T) dx[ti] += r[t];
                }
            }
        }
}

void conv1d_backward(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                     const float *weight, int Cin, int B, int T, int Cout, int K, int stride, int pad, int dilation,
                     float *scratch)
{
    int Tout = conv1d_out_len(T, K, stride, pad, dilation);
    int N = B * Tout, CK = Cin * K;
    int pw = conv1d_is_pointwise(K, stride, pad); /* col == inp, dcol == dinp */
    if (dbias)
        for (int o = 0; o < Cout; o++) {
            const float *g = dout + (size_t)o * N;
            float acc = 0.0f;
            for (int j = 0; j < N; j++) acc += g[j];
            dbias[o] += acc;
        }
    if (dweight) {
        // dweight (Cout, CK) += dout (Cout, N) @ col^T (N, CK)
        const float *col = inp;
        if (!pw) {
            conv1d_im2col(scratch, inp, Cin, B, T, K, stride, pad, dilation);
            col = scratch;
        }
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, Cout, CK, N, 1.0f, dout, N, col, N, 1.0f, dweight, CK);
    }
    if (dinp) {
        if (pw) { // dinp (Cin, N) += weight^T (Cin, Cout) @ dout (Cout, N)
            cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, CK, N, Cout, 1.0f, weight, CK, dout, N, 1.0f, dinp,
                        N);
            return;
        }
        // dcol (CK, N) = weight^T (CK, Cout) @ dout (Cout, N), then col2im
        cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, CK, N, Cout, 1.0f, weight, CK, dout, N, 0.0f, scratch,
                    N);
        col2im(dinp, scratch, Cin, B, T, K, stride, pad, dilation);
    }
}

void upsample2_backward(float *dinp, const float *dout, int C, int T)
{
    // dinp (C, T), dout (C, 2T)
    for (int c = 0; c < C; c++) {
        const float *g = dout + (size_t)c * 2 * T;
        float *dx = dinp + (size_t)c * T;
        for (int t = 0; t < T; t++) dx[t] += g[2 * t] + g[2 * t + 1];
    }
}

/* ---- linear ------------------------------------------------------------ */

void linear_backward_naive(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                           const float *weight, int N, int Din, int Dout)
{
    // dinp (N, Din), dweight (Dout, Din), dbias (Dout), dout (N, Dout), inp (N, Din), weight (Dout, Din)
    for (int n = 0; n < N; n++) {
        const float *g = dout + (size_t)n * Dout;
        const float *x = inp + (size_t)n * Din;
        for (int o = 0; o < Dout; o++) {
            const float *w = weight + (size_t)o * Din;
            if (dinp)
                for (int i = 0; i < Din; i++) dinp[(size_t)n * Din + i] += g[o] * w[i];
            if (dweight)
                for (int i = 0; i < Din; i++) dweight[(size_t)o * Din + i] += g[o] * x[i];
            if (dbias) dbias[o] += g[o];
        }
    }
}

void linear_backward(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                     const float *weight, int N, int Din, int Dout)
{
    if (dinp) // dinp (N, Din) += dout (N, Dout) @ weight (Dout, Din)
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, N, Din, Dout, 1.0f, dout, Dout, weight, Din, 1.0f,
                    dinp, Din);
    if (dweight) // dweight (Dout, Din) += dout^T (Dout, N) @ inp (N, Din)
        cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, Dout, Din, N, 1.0f, dout, Dout, inp, Din, 1.0f,
                    dweight, Din);
    if (dbias)
        for (int n = 0; n < N; n++)
            for (int o = 0; o < Dout; o++) dbias[o] += dout[(size_t)n * Dout + o];
}

/* ---- normalisation and activations ---------------------------------- */

void layernorm_backward(float *dinp, float *dgamma, float *dbeta, const float *dout, const float *inp,
                        const float *gamma, int N, int D, float eps)
{
    // dinp (N, D), dgamma (D), dbeta (D), dout (N, D), inp (N, D), gamma (D)
    for (int n = 0; n < N; n++) {
        const float *x = inp + (size_t)n * D;
        const float *g = dout + (size_t)n * D;
        /* the forward's statistics (kernels.c: double accumulation) */
        double mean = 0, var = 0;
        for (int i = 0; i < D; i++) mean += x[i];
        mean /= D;
        for (int i = 0; i < D; i++) var += (x[i] - mean) * (x[i] - mean);
        var /= D;
        double rstd = 1.0 / sqrt(var + (double)eps);
        /* with xhat = (x - mean) rstd and dxhat = dout * gamma:
         * dx = rstd (dxhat - mean(dxhat) - xhat mean(dxhat xhat))  (llm.c) */
        double m1 = 0, m2 = 0;
        for (int i = 0; i < D; i++) {
            double xhat = (x[i] - mean) * rstd;
            double dxhat = (double)g[i] * gamma[i];
            m1 += dxhat;
            m2 += dxhat * xhat;
            if (dgamma) dgamma[i] += (float)(g[i] * xhat);
            if (dbeta) dbeta[i] += g[i];
        }
        m1 /= D;
        m2 /= D;
        if (dinp)
            for (int i = 0; i < D; i++) {
                double xhat = (x[i] - mean) * rstd;
                double dxhat = (double)g[i] * gamma[i];
                dinp[(size_t)n * D + i] += (float)(rstd * (dxhat - m1 - xhat * m2));
            }
    }
}

void relu_backward(float *dinp, const float *dout, const float *inp, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (inp[i] > 0.0f) dinp[i] += dout[i];
}

void leaky_relu_backward(float *dinp, const float *dout, const float *inp, size_t n, float slope)
{
    for (size_t i = 0; i < n; i++) dinp[i] += inp[i] > 0.0f ? dout[i] : dout[i] * slope;
}

/* d silu / dx = s (1 + x (1 - s)), s = sigmoid(x) (torch's silu_backward) */
static float silu_grad(float x)
{
    float s = 1.0f / (1.0f + expf(-x));
    return s * (1.0f + x * (1.0f - s));
}

void silu_backward(float *dinp, const float *dout, const float *inp, size_t n)
{
    for (size_t i = 0; i < n; i++) dinp[i] += dout[i] * silu_grad(inp[i]);
}

void sigmoid_backward(float *dinp, const float *dout, const float *inp, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        float s = 1.0f / (1.0f + expf(-inp[i]));
        dinp[i] += dout[i] * (1.0f - s) * s;
    }
}

void swiglu_backward(float *dinp, const float *dout, const float *inp, int N, int H)
{
    // dinp (N, 2H), dout (N, H), inp (N, 2H) = [a | g]
    for (int n = 0; n < N; n++) {
        const float *a = inp + (size_t)n * 2 * H, *g = a + H;
        const float *d = dout + (size_t)n * H;
        float *da = dinp + (size_t)n * 2 * H, *dg = da + H;
        for (int i = 0; i < H; i++) {
            float sg = g[i] / (1.0f + expf(-g[i]));
            da[i] += d[i] * sg;
            dg[i] += d[i] * a[i] * silu_grad(g[i]);
        }
    }
}

/* ---- transformer pieces ------------------------------------------- */

void fourier_features_backward(float *dweight, const float *dout, float t, const float *weight, int F)
{
    // dweight (F), dout (2F), weight (F)
    float two_pi_t = (float)(2.0 * M_PI) * t; /* as the forward (kernels.c) */
    for (int i = 0; i < F; i++) {
        float f = two_pi_t * weight[i];
        float df = -sinf(f) * dout[i] + cosf(f) * dout[F + i];
        dweight[i] += df * two_pi_t;
    }
}

/* rotary_apply_backward on rows `stride` floats apart. */
static void rotary_backward_strided(float *dx, size_t stride, const float *cos_t, const float *sin_t, int N,
                                    int heads, int head_dim, int R)
{
    int H = R / 2;
    for (int p = 0; p < N; p++) {
        const float *c = cos_t + (size_t)p * H;
        const float *s = sin_t + (size_t)p * H;
        for (int h = 0; h < heads; h++) {
            float *v = dx + (size_t)p * stride + (size_t)h * head_dim;
            /* forward: y1 = x1 c - x2 s, y2 = x2 c + x1 s; transpose:
             * dx1 = dy1 c + dy2 s, dx2 = dy2 c - dy1 s */
            for (int i = 0; i < H; i++) {
                float g1 = v[i], g2 = v[i + H];
                v[i] = g1 * c[i] + g2 * s[i];
                v[i + H] = g2 * c[i] - g1 * s[i];
            }
        }
    }
}

void rotary_apply_backward(float *dx, const float *cos_t, const float *sin_t, int N, int heads, int head_dim,
                           int R)
{
    rotary_backward_strided(dx, (size_t)heads * head_dim, cos_t, sin_t, N, heads, head_dim, R);
}

size_t attention_backward_buffer_size(int N, int D, int heads)
{
    (void)heads; /* the arguments of attention_buffer_size; one head at a time needs no more */
    /* datt (N, N) for one head at a time, dq (N, D), dk (N, D) */
    return (size_t)N * N + (size_t)2 * N * D;
}

/* Softmax backward of one row in place: d[j] = att[j] (d[j] - sum_k att[k] d[k]). */
static void softmax_backward_row(float *d, const float *att, int n)
{
    float dot = 0.0f;
    for (int j = 0; j < n; j++) dot += att[j] * d[j];
    for (int j = 0; j < n; j++) d[j] = att[j] * (d[j] - dot);
}

/* dqkv[:, :2D] += [dq | dk] after turning dq, dk (N, D) back through the rotary. */
static void attention_finish_qk(float *dqkv, float *dq, float *dk, const float *cos_t, const float *sin_t,
                                int N, int D, int heads, int R)
{
    int hd = D / heads;
    rotary_apply_backward(dq, cos_t, sin_t, N, heads, hd, R);
    rotary_apply_backward(dk, cos_t, sin_t, N, heads, hd, R);
    for (int i = 0; i < N; i++) {
        float *row = dqkv + (size_t)i * 3 * D;
        for (int d = 0; d < D; d++) {
            row[d] += dq[(size_t)i * D + d];
            row[D + d] += dk[(size_t)i * D + d];
        }
    }
}

void attention_backward_naive(float *dqkv, const float *dout, const float *qkv_rot, const float *att,
                              const float *cos_t, const float *sin_t, int N, int D, int heads, int R,
                              float *scratch)
{
    // dqkv (N, 3D), dout (N, D), qkv_rot (N, 3D), att (heads, N, N)
    int hd = D / heads;
    size_t row = (size_t)3 * D;
    float scale = (float)(1.0 / sqrt((double)hd));
    float *datt = scratch, *dq = scratch + (size_t)N * N, *dk = dq + (size_t)N * D;
    memset(dq, 0, (size_t)2 * N * D * sizeof(float));
    for (int h = 0; h < heads; h++) {
        const float *a = att + (size_t)h * N * N;
        size_t off = (size_t)h * hd;
        for (int i = 0; i < N; i++) {
            const float *g = dout + (size_t)i * D + off;
            for (int j = 0; j < N; j++) {
                /* out_i = sum_j a_ij v_j: dv_j += a_ij g_i, da_ij = g_i . v_j */
                const float *v = qkv_rot + j * row + 2 * D + off;
                float *dv = dqkv + j * row + 2 * D + off;
                float acc = 0.0f;
                for (int d = 0; d < hd; d++) {
                    dv[d] += a[(size_t)i * N + j] * g[d];
                    acc += g[d] * v[d];
                }
                datt[(size_t)i * N + j] = acc;
            }
            softmax_backward_row(datt + (size_t)i * N, a + (size_t)i * N, N);
            /* score_ij = scale q_i . k_j */
            for (int j = 0; j < N; j++) {
                float ds = datt[(size_t)i * N + j] * scale;
                const float *q = qkv_rot + i * row + off, *k = qkv_rot + j * row + D + off;
                for (int d = 0; d < hd; d++) {
                    dq[(size_t)i * D + off + d] += ds * k[d];
                    dk[(size_t)j * D + off + d] += ds * q[d];
                }
            }
        }
    }
    attention_finish_qk(dqkv, dq, dk, cos_t, sin_t, N, D, heads, R);
}

void attention_backward(float *dqkv, const float *dout, const float *qkv_rot, const float *att,
                        const float *cos_t, const float *sin_t, int N, int D, int heads, int R, float *scratch)
{
    int hd = D / heads;
    int ld = 3 * D;
    float scale = (float)(1.0 / sqrt((double)hd));
    float *datt = scratch, *dq = scratch + (size_t)N * N, *dk = dq + (size_t)N * D;
    for (int h = 0; h < heads; h++) {
        const float *a = att + (size_t)h * N * N;
        const float *g = dout + (size_t)h * hd;
        const float *q = qkv_rot + (size_t)h * hd, *k = q + D, *v = q + 2 * D;
        // dv_h (N, hd) += att^T (N, N) @ dout_h (N, hd)
        cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, N, hd, N, 1.0f, a, N, g, D, 1.0f,
                    dqkv + 2 * D + (size_t)h * hd, ld);
        // datt (N, N) = dout_h (N, hd) @ v_h^T (hd, N), then through the softmax
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, N, N, hd, 1.0f, g, D, v, ld, 0.0f, datt, N);
        for (int i = 0; i < N; i++) softmax_backward_row(datt + (size_t)i * N, a + (size_t)i * N, N);
        // dq_h (N, hd) = scale datt @ k_h;  dk_h (N, hd) = scale datt^T @ q_h
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, N, hd, N, scale, datt, N, k, ld, 0.0f,
                    dq + (size_t)h * hd, D);
        cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, N, hd, N, scale, datt, N, q, ld, 0.0f,
                    dk + (size_t)h * hd, D);
    }
    attention_finish_qk(dqkv, dq, dk, cos_t, sin_t, N, D, heads, R);
}
