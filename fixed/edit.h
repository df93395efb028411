/* edit.h — helpers of the integer editing path (fixed/edit.c) beyond the
 * contract of fixed/model.h ("integer editing").  C99, no floating point. */
#ifndef MOLA_FIXED_EDIT_H
#define MOLA_FIXED_EDIT_H

#include <stddef.h>

#include "model.h"

/* Bytes fxq_edit_loss_grad alone needs for L latent frames and N control
 * frames: the activation masks (one bit per decoder activation input), the
 * (N, 4 + 3 (J - 1)) int64 decoder-output / gradient rows, the per-frame yaw
 * and root (3 N int32) and three int32 gradient buffers of the largest
 * (channels, time) tensor; 0 for bad sizes (L < 1, N outside [1, 4 L], a
 * stride-2 conv in the decoder, J outside [2, 32]). */
size_t fxq_edit_grad_arena_size(const fxq_model *m, int L, int N);

/* The intermediate results of fxq_edit_loss_grad, for tests and accuracy
 * tools: runs the forward and the recover_from_ric backward in arena and
 * points *masks at the activation bits (bit b of byte b/8, LSB first; in the
 * forward's op order: an ACT op's input (C, T), a RESBLOCK's act input
 * (C, T) then its conv1 output (C, T); 1 = x > 0) and *dnorm at
 * dL/dnorm (N, 4 + 3 (J - 1)) int64 Q30 (the gradient at the first channels
 * of the decoder output).  Both live in arena.  Returns 0, -1 on bad sizes. */
int fxq_edit_trace(const fxq_model *m, const uint8_t **masks, const int64_t **dnorm, const int32_t *z0_q16,
                   const int32_t *control_q16, int L, int N, void *arena, size_t arena_bytes);

#endif
