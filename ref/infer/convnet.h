/* convnet.h — the one walker of the conv1d layer lists of arch/mola_arch.h
 * in the float engine (the VAE encoder trunk, its two heads, the decoder, the
 * SAN discriminator): the forward that inference (infer/vae.c), editing,
 * training and the quantiser's calibration all run, and its hand-written
 * backward, on a batch, in the style of llm.c.
 *
 * Layout: every activation of a batch is (C, B, T): channel-major, then the
 * B sequences, then time.  Each of the B sequences is padded independently
 * (zero padding at its own ends), so one conv1d of the whole batch is one
 * im2col + one sgemm with N = B * Tout columns (kernels.h conv1d), instead of
 * B small products.  A single sequence (B = 1) is exactly PyTorch's (C, T).
 *
 * A convnet made by convnet_init owns the activations its backward needs (the
 * input of every layer, the inner tensors of every ResConv1DBlock, the SAN
 * layer's x + b, normalised weight and unscaled output) for a batch of up to
 * Bmax sequences of up to Tmax input frames; one made by convnet_init_forward
 * only what a forward needs (two activation buffers used in turn and one for
 * a block's inner tensors: inference).  Parameters and gradients are NOT
 * owned: each layer points at its weights and (optionally) at gradient
 * buffers of the same shapes, which the backward ACCUMULATES into (the
 * caller zeroes them once per step, as kernels_backward.h).
 *
 * SANConv1d (doc/model.md "SAN discriminator"; appendix A, Eq. 12): with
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

#include "model.h"
#include "mola_arch.h"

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

/* The tensors a forward shows an observer (the quantiser's calibration),
 * each (C, B, T) with the layer index and its op. */
typedef enum {
    CN_SEE_CONV_IN, /* CONV1D: its input */
    CN_SEE_RES_A1,  /* RESBLOCK: act(x), conv1's input */
    CN_SEE_RES_C1,  /* RESBLOCK: conv1's output */
    CN_SEE_RES_A2,  /* RESBLOCK: act(conv1 output), conv2's input */
    CN_SEE_RES_C2,  /* RESBLOCK: conv2's output, before the residual add */
    CN_SEE_OUT      /* every layer: its output */
} cn_point;

typedef struct {
    void (*see)(void *ctx, cn_point p, int layer, const mola_op *o, const float *x, int C, int B, int T);
    void *ctx;
} cn_observer;

typedef struct {
    int n;                           /* layers */
    int keep;                        /* 1: every activation kept for the backward (convnet_init) */
    const cn_observer *obs;          /* shown every tensor of a forward, or NULL (the default) */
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
/* The same for forwards only (no convnet_backward): three activation
 * buffers, each the largest activation, and the conv scratch. */
int convnet_init_forward(convnet *cn, const cn_layer *layers, int n, int Cin, int Bmax, int Tmax);
void convnet_free(convnet *cn);
/* layers[0..n) of a model's list (infer/model.h) with its weights, no
 * gradient buffers. */
void cn_layers_of(cn_layer *out, const mola_layer *in, int n);

/* Forward of inp (Cin, B, T) (copied in, unless inp is cn->x[0]): returns the
 * output (Cout, B, Tout) (inside cn, valid until the next forward); Cout, Tout
 * in cn->C[n], cn->T[n].  1 <= B <= Bmax, 1 <= T <= Tmax (checked by the
 * caller). */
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
