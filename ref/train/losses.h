/* losses.h — the training losses of both stages, each with its gradient.
 *
 * Every function returns the loss value (unweighted, a mean as in PyTorch's
 * default reduction) and ADDS weight * dLoss/dinput to the gradient buffers
 * (which may be NULL when only the value is wanted).  Motion tensors are rows
 * of C = n_feats + 1 channels (features, then the activation flag), rows =
 * B * T frames.  doc/model.md "Stage-1 loss" and "SAN discriminator";
 * appendix Eq. (12) for the SAN split.
 */
#ifndef MOLA_LOSSES_H
#define MOLA_LOSSES_H

#include <stddef.h>

/* Masked SmoothL1 (beta 1) between flag_gt * pred[:, c0:c1] and
 * flag_gt * gt[:, c0:c1], the mean over rows * (c1 - c0) elements; the mask
 * is gt's flag channel (column C - 1).  Stage 1's "recon" uses c0 = 0,
 * c1 = n_feats; the "vel" (position enhancement) term c0 = 4,
 * c1 = 4 + 3 (J - 1).  dpred (rows, C). */
double loss_smooth_l1_masked(float *dpred, const float *pred, const float *gt, int rows, int C, int c0, int c1,
                             float weight);

/* BCE-with-logits of the raw flag logit pred[:, C-1] against gt[:, C-1],
 * mean over rows.  (The released code applies a sigmoid first — a double
 * sigmoid; see doc/differences.md entry 1.) */
double loss_flag_bce(float *dpred, const float *pred, const float *gt, int rows, int C, float weight);

/* KL(N(mu, exp(logvar)) || N(0, 1)), the mean over n elements of
 * 0.5 (mu^2 + exp(logvar) - 1 - logvar). */
double loss_kl(float *dmu, float *dlogvar, const float *mu, const float *logvar, size_t n, float weight);

/* Mean squared error over n elements (stage 2's epsilon prediction). */
double loss_mse(float *dpred, const float *pred, const float *target, size_t n, float weight);

/* SAN losses on the discriminator's two maps fun, dir (n elements each):
 *   real:      -mean(min(fun - 1, 0)) - mean(dir)
 *   generated: -mean(min(-fun - 1, 0)) + mean(dir)
 *   generator: -mean(fun) - mean(dir) */
enum { SAN_REAL = 0, SAN_FAKE = 1, SAN_GENERATOR = 2 };
double loss_san(float *dfun, float *ddir, const float *fun, const float *dir, size_t n, int which, float weight);

#endif
