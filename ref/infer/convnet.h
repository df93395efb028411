/* convnet.h — training forward and hand-written backward of the conv1d layer
 * lists of arch/mola_arch.h (the VAE encoder trunk, its two heads, the
 * decoder, the SAN discriminator), on a batch, in the style of llm.c.
 *
 * Layout: every activation of a batch is (C, B, T): channel-major, then the
 * B sequences, then time.  Each of the B sequences is padded independently
 * (zero padding at its own ends), so one conv1d of the whole batch is one
 * im2col + one sgemm with N = B * Tout columns (conv1d_bt below), instead of
 * B small products.  A single sequence (B = 1) is exactly kernels.h's (C, T).
 *
 * A convnet owns the activations its backward needs (the input of every
 * layer, the inner tensors of every ResConv1DBlock, the SAN layer's x + b,
 * normalised weight and unscaled output) for a batch of up to Bmax sequences
 * of up to Tmax input frames.  Parameters and gradients are NOT owned: each
 * layer points at its weights and (optionally) at gradient buffers of the
 * same shapes, which the backward ACCUMULATES into (the caller zeroes them
 * once per step, as kernels_backward.h).
 *
 * SANConv1d (spec "SAN discriminator"; appendix A, Eq. 12): with
 * W_hat_o = W_o / max(||W_o||, 1e-12) (the norm over (in, k) of output
 * channel o), xb = x + b (b has in_ch entries), the forward returns one map
 * y = conv(xb, W_hat) * scale (fun and dir are equal in value); the backward
 * takes the gradients of both outputs:
 *   fun = conv(xb, stopgrad(W_hat)) * scale         -> d x, d b, d scale
 *   dir = conv(stopgrad(xb), W_hat) * stopgrad(scale) -> d W (through the
 *         normalisation: dW = (dW_hat - W_hat <W_hat, dW_hat>_o) / ||W_o||)
 */
#ifndef MOLA_CONVNET_H
#define MOLA_CONVNET_H

#include <stddef.h>
#include <stdint.h>

#include "mola_arch.h"

/* ---- batched conv1d over (C, B, T) ------------------------------------- */

/* out (Cout, B, Tout) = conv1d of each of the B sequences of inp (Cin, B, T)
 * with weight (Cout, Cin, K), bias (Cout) or NULL; zero padding `pad` at both
 * ends of every sequence; Tout = conv1d_out_len(T, K, stride, pad, dilation). */
void conv1d_bt_naive(float *out, const float *inp, const float *weight, const float *bias, int Cin, int B, int T,
                     int Cout, int K, int stride, int pad, int dilation);
/* Floats of scratch conv1d_bt and conv1d_bt_backward need: Cin*K*B*Tout. */
size_t conv1d_bt_buffer_size(int Cin, int B, int T, int K, int stride, int pad, int dilation);
/* Same as conv1d_bt_naive: im2col (Cin*K, B*Tout) + one sgemm. */
void conv1d_bt(float *out, const float *inp, const float *weight, const float *bias, int Cin, int B, int T,
               int Cout, int K, int stride, int pad, int dilation, float *scratch);
/* Backward of conv1d_bt, accumulating: dinp (Cin, B, T) += conv^T(dout),
 * dweight (Cout, Cin, K) += dout (x) inp, dbias (Cout) += sum over B, Tout;
 * any of them may be NULL.  dout (Cout, B, Tout); inp, weight as in the
 * forward.  scratch: conv1d_bt_buffer_size floats. */
void conv1d_bt_backward_naive(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                              const float *weight, int Cin, int B, int T, int Cout, int K, int stride, int pad,
                              int dilation);
void conv1d_bt_backward(float *dinp, float *dweight, float *dbias, const float *dout, const float *inp,
                        const float *weight, int Cin, int B, int T, int Cout, int K, int stride, int pad,
                        int dilation, float *scratch);

/* ---- a layer list ------------------------------------------------------- */

/* One op with its parameters and gradient buffers (NULL: not wanted).
 *   CONV1D:   w (out, in, k), b (out)
 *   RESBLOCK: w, b = conv1 (C, C, 3), (C); w2, b2 = conv2 (C, C, 1), (C)
 *   SANCONV:  w (out, in, k), b (in) added to the input, w2 = scale (out)
 *   ACT, UPSAMPLE: none */
typedef struct {
    mola_op op;
    float *w, *b, *w2, *b2;
    float *gw, *gb, *gw2, *gb2;
} cn_layer;

/* The parameter tensors of an op (at most 4): slot 0..3 = w, b, w2, b2 of
 * cn_layer, the state-dict name suffix (".weight", ".conv1.bias", ".scale",
 * ...), ndim and shape.  Returns the count (0 for ACT / UPSAMPLE). */
typedef struct {
    int slot;
    const char *suffix;
    int ndim;
    int64_t shape[3];
    size_t n;
} cn_param_desc;
int cn_op_params(const mola_op *o, cn_param_desc *out);
/* Pointers to a slot's parameter and gradient pointer fields. */
float **cn_param_slot(cn_layer *l, int slot);
float **cn_grad_slot(cn_layer *l, int slot);

typedef struct {
    int n;                           /* layers */
    cn_layer layer[MOLA_MAX_OPS];
    int Cin, Bmax, Tmax;             /* capacity: input channels, batch, input frames */
    int B;                           /* batch of the last forward */
    int C[MOLA_MAX_OPS + 1];         /* channels of x[i] */
    int T[MOLA_MAX_OPS + 1];         /* frames of x[i] (for the last forward) */
    float *x[MOLA_MAX_OPS + 1];      /* x[i] (C[i], B, T[i]) input of layer i; x[n] the output */
    float *a1[MOLA_MAX_OPS];         /* RESBLOCK: act(x), conv1 input */
    float *h1[MOLA_MAX_OPS];         /* RESBLOCK: conv1 output (pre-activation) */
    float *a2[MOLA_MAX_OPS];         /* RESBLOCK: act(h1), conv2 input */
    float *san_xb, *san_u;           /* SANCONV: x + b (Cin, B, T); conv(xb, W_hat) before the scale */
    float *san_wn, *san_norm;        /* SANCONV: W_hat (out, in, k); max(||W_o||, 1e-12) (out) */
    float *san_dxb, *san_dw;         /* SANCONV backward: d xb (Cin, B, T); d W_hat (out, in, k) */
    float *g[3];                     /* gradient buffers, each the largest activation */
    float *scratch;
    size_t act_floats, scratch_floats;
    float *mem;                      /* one allocation holding everything above */
} convnet;

/* Set up a convnet for layers[0..n) (copied; the pointers inside must stay
 * valid) on inputs of Cin channels, batches up to Bmax of up to Tmax frames.
 * Returns 0, or -1 after mola_error (allocation, or a layer list whose
 * channels do not chain). */
int convnet_init(convnet *cn, const cn_layer *layers, int n, int Cin, int Bmax, int Tmax);
void convnet_free(convnet *cn);

/* Forward of inp (Cin, B, T) (copied in): returns the output (Cout, B, Tout)
 * (inside cn, valid until the next forward); Cout, Tout in cn->C[n], cn->T[n].
 * 1 <= B <= Bmax, 1 <= T <= Tmax (checked by the caller). */
const float *convnet_forward(convnet *cn, const float *inp, int B, int T);

/* Backward of the last forward.  dout (Cout, B, Tout) = d loss / d output
 * (for a SANCONV last layer: d loss / d fun); ddir = d loss / d dir for a
 * SANCONV last layer (NULL: no direction loss), ignored otherwise.
 * dinp (Cin, B, T) += d loss / d input when not NULL.  With weight_grads the
 * layers' gradient buffers are accumulated into, else left untouched (the
 * generator step only needs the discriminator's input gradient). */
void convnet_backward(convnet *cn, float *dinp, const float *dout, const float *ddir, int weight_grads);

/* Total floats of activations, gradients and scratch the convnet holds. */
size_t convnet_floats(const convnet *cn);

#endif
