/* kernels_backward.h — hand-written backward passes of the float kernels
 * (kernels.h), in the style of llm.c: no autograd, one function per op.
 *
 * Conventions:
 *   - `<name>_backward(dinp, dweight, dbias, dout, <saved forward inputs>, sizes)`.
 *   - Gradients are ACCUMULATED (+=) into dinp / dweight / dbias, so that a
 *     tensor used twice (residual branches, shared weights) gets the sum;
 *     the caller zeroes them once per step.
 *   - dout is d loss / d out of the forward call with the same arguments; the
 *     forward inputs are the values the forward saw (not modified since).
 *   - Any of dinp, dweight, dbias may be NULL: that gradient is skipped (the
 *     first layer needs no input gradient; frozen or bias-free layers).
 *   - Gradient buffers must not alias dout or the saved inputs.
 *   - Layouts and shapes as in kernels.h; sizes are checked by the caller.
 *   - Like the forward kernels they never allocate and cannot fail; scratch
 *     is sized by the matching *_backward_buffer_size() (in floats).
 * Every sgemm version has a naive loop version beside it (tests compare
 * them to each other, to PyTorch autograd and to finite differences).
 */
#ifndef MOLA_KERNELS_BACKWARD_H
#define MOLA_KERNELS_BACKWARD_H

#include <stddef.h>

/* ---- conv1d ------------------------------------------------------------ */
/* For out (Cout, B, Tout) = conv1d(inp (Cin, B, T); weight (Cout, Cin, K), bias)
 * of kernels.h: dinp (Cin, B, T) += conv1d^T(dout), dweight (Cout, Cin, K) +=
 * dout (x) inp, dbias (Cout) += the sum of dout over B and Tout; any of them
 * may be NULL.  dout (Cout, B, Tout). */
void conv1d_backward_naive(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                           const float *weight, int Cin, int B, int T, int Cout, int K, int stride, int pad,
                           int dilation);
/* Same through im2col + sgemm (dweight) and sgemm + col2im (dinp);
 * scratch holds conv1d_buffer_size(...) floats (kernels.h). */
void conv1d_backward(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                     const float *weight, int Cin, int B, int T, int Cout, int K, int stride, int pad, int dilation,
                     float *scratch);

/* dinp (C, T) += dout[:, 2t] + dout[:, 2t+1]; dout (C, 2T). */
void upsample2_backward(float *dinp, const float *dout, int C, int T);

/* ---- linear ------------------------------------------------------------ */
/* For out (N, Dout) = inp (N, Din) @ weight (Dout, Din)^T + bias (Dout):
 * dinp (N, Din) += dout @ weight, dweight (Dout, Din) += dout^T @ inp,
 * dbias (Dout) += sum_n dout.  dout (N, Dout). */
void linear_backward_naive(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                           const float *weight, int N, int Din, int Dout);
void linear_backward(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                     const float *weight, int N, int Din, int Dout);

/* ---- normalisation and activations ---------------------------------- */
/* For out = layernorm(inp (N, D); gamma (D), beta, eps) (the mean and
 * 1/std are recomputed from inp): dinp (N, D), dgamma (D), dbeta (D) or
 * NULL (the official beta is a fixed zero buffer). dout (N, D). */
void layernorm_backward(float *dinp, float *dgamma, float *dbeta, const float *dout, const float *inp,
                        const float *gamma, int N, int D, float eps);
/* Elementwise, n values: dinp += dout * f'(inp).  At inp == 0 the
 * derivative is torch's: relu 0, leaky_relu `slope`. */
void relu_backward(float *dinp, const float *dout, const float *inp, size_t n);
void leaky_relu_backward(float *dinp, const float *dout, const float *inp, size_t n, float slope);
void silu_backward(float *dinp, const float *dout, const float *inp, size_t n);
void sigmoid_backward(float *dinp, const float *dout, const float *inp, size_t n);
/* For out (N, H) = a * silu(g), inp (N, 2H) = [a | g]: dinp (N, 2H), dout (N, H). */
void swiglu_backward(float *dinp, const float *dout, const float *inp, int N, int H);

/* ---- transformer pieces ------------------------------------------- */
/* Gradient w.r.t. the learned frequencies of out (2F) = fourier_features(t,
 * weight (F)): dweight (F) += 2 pi t (-sin(f) dout[:F] + cos(f) dout[F:]).
 * (t is an integer timestep: no gradient.) dout (2F). */
void fourier_features_backward(float *dweight, const float *dout, float t, const float *weight, int F);
/* In place on dx (N, heads, head_dim): on entry d loss / d rotary_apply(x),
 * on return d loss / d x (the transposed rotation: the same pairs turned by
 * the opposite angle; the unrotated dims pass).  Not accumulating. */
void rotary_apply_backward(float *dx, const float *cos_t, const float *sin_t, int N, int heads, int head_dim,
                           int R);
/* For out (N, D) = attention(qkv (N, 3D), cos_t, sin_t, heads, R):
 * dqkv (N, 3D) += d loss / d qkv where qkv is the tensor BEFORE the
 * forward's in-place rotary (the gradient goes back through the rotation).
 * Saved inputs: qkv_rot (N, 3D) = the qkv array AFTER the forward call
 * (rotated q, k; v), att (heads, N, N) = the probabilities the forward left
 * in its scratch.  dout (N, D).  scratch holds
 * attention_backward_buffer_size(N, D, heads) floats. */
size_t attention_backward_buffer_size(int N, int D, int heads);
void attention_backward_naive(float *dqkv, const float *dout, const float *qkv_rot, const float *att,
                              const float *cos_t, const float *sin_t, int N, int D, int heads, int R,
                              float *scratch);
void attention_backward(float *dqkv, const float *dout, const float *qkv_rot, const float *att,
                        const float *cos_t, const float *sin_t, int N, int D, int heads, int R, float *scratch);

#endif
