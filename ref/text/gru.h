/* gru.h — single-layer bidirectional GRU, forward and hand-written backward
 * (PyTorch's torch.nn.GRU, gate order r, z, n; learned initial state), as
 * the T2M evaluator (evaluator.h) and the built-in text encoder (textenc.h)
 * use it.  Weights: evaluator_gru (w_ih (3H, In), w_hh (3H, H), b_ih, b_hh
 * (3H), rows r, z, n); activations: evaluator_gru_acts (evaluator.h).
 *
 *   r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
 *   z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
 *   n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
 *   h' = (1 - z) * n + z * h
 *
 * B sequences of steps[b] (1..S) positions each run as one batch; direction
 * 0 reads positions 0..steps[b]-1, direction 1 reads steps[b]-1 down to 0
 * (pack_padded_sequence semantics: padding is never read and the last state
 * of a row is its state after its own last step).
 */
#ifndef MOLA_GRU_H
#define MOLA_GRU_H

#include "evaluator.h"

/* cat (B, 2H) = [h_fwd after steps[b] steps | h_bwd after steps[b] steps].
 * x (B, S, In) input (positions >= steps[b] unread); h0 (2, H) the initial
 * states [forward, backward]; g[2] activations allocated for >= B rows and
 * >= S steps (evaluator_*_acts_init); w[2] weights [forward, reverse]. */
void gru_bi_forward(evaluator_gru_acts g[2], float *cat, const evaluator_gru w[2], const float *h0, const float *x,
                    const int *steps, int B, int S, int In, int H);

/* Backward of gru_bi_forward (same arguments and the activations it left):
 * from dcat (B, 2H) accumulate (+=)
 *   dx (B, S, In) (NULL: skipped; positions >= steps[b] get nothing),
 *   dw[d].w_ih, .w_hh, .b_ih, .b_hh (same shapes as the weights),
 *   dh0 (2, H).
 * Allocates its own scratch ((B*S + 3B) * 3H floats); returns 0, or -1 on
 * out of memory (mola_error). */
int gru_bi_backward(float *dx, evaluator_gru dw[2], float *dh0, const float *dcat, const evaluator_gru_acts g[2],
                    const evaluator_gru w[2], const float *x, const int *steps, int B, int S, int In, int H);

#endif
