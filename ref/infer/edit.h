/* edit.h — motion editing by guided generation (doc/model.md
 * "Editing"; appendix B, Algorithm 1 with time travel).
 *
 * A control signal y (N, J, 3) holds target joint positions in metres (y up,
 * the release's format); an entry equal to 0 is free.  The mask m is 1 where
 * y != 0, element by element (the release: `control != 0`), so a target
 * whose x and z happen to be exactly 0 (the first pelvis of every release
 * control) constrains only its height.
 *
 * The control loss of a clean latent z0 (Z, L):
 *   x  = decoder(z0)           raw output, no sigmoid   (T, C), T = 4 L
 *   f  = x[:N, :n_feats] * std + mean                   (N, n_feats)
 *   J  = recover_from_ric(f)                            (N, J, 3)
 *   L  = sum_n sum_j || (J[n,j] - y[n,j]) (.) m[n,j] ||_2
 * Its gradient d L / d z0 goes back through recover_from_ric, the
 * de-normalisation and the decoder (ref/infer/convnet.h's backward; the decoder's
 * input gradient only).  The norm is not differentiable at 0; its gradient
 * there is defined as 0 (what torch.norm's backward returns), which is also
 * what every free entry gets.
 *
 * The guided sampler (doc/model.md "Editing" steps 1-6), per DDIM step t -> t'
 * (trailing spacing), repeated r_t times:
 *   eps   = eps_u + s_cfg (eps_c - eps_u)                 guided denoiser at z_t
 *   z0    = (z_t - sqrt(1 - ab_t) eps) / sqrt(ab_t)
 *   z0   -= rho_t dL/dz0                                  rho_t: mola_edit_step_size
 *   z_t'  = sqrt(ab_t') z0 + sqrt(1 - ab_t') eps          DDIM, eta 0
 *   if repeats remain: z_t = sqrt(ab_t/ab_t') z_t' + sqrt(1 - ab_t/ab_t') n,
 *                      n ~ N(0, I) from the shared generator (mola_randn_q16 / 65536)
 * r_t = 1 everywhere is the released sampler exactly (its time travel stores
 * the re-noised latent in a variable it never reads again).
 */
#ifndef MOLA_EDIT_H
#define MOLA_EDIT_H

#include <stddef.h>
#include <stdint.h>

#include "convnet.h"
#include "model.h"

/* Step-size schedules rho_t: MOLA_STEP_QUADRATIC / MOLA_STEP_CONSTANT of
 * arch/mola_arch.h (shared with the integer engine). */

/* rho_t for timestep t (0..999) and scale s, in float32 in the release's
 * order of operations: ((t (1000 - t)) / 1000 / 1000) * 4 * s. */
float mola_edit_step_size(int mode, float s, int t);

/* Workspace of the control loss and its gradient for one latent of L frames
 * and a control of N frames (N <= 4 L). */
typedef struct {
    int L, N, T;                    /* latent frames, control frames, decoded frames 4 L */
    convnet dec;                    /* the decoder as a trainable layer list, batch 1 */
    cn_layer layers[MOLA_MAX_OPS];
    float *motion;                  /* (T, C) raw decoder output, time-major */
    float *feats;                   /* (N, n_feats) de-normalised features */
    float *joints;                  /* (N, J, 3) recovered joints, metres */
    float *djoints;                 /* (N, J, 3) dL/dJ */
    float *dfeats;                  /* (N, n_feats) dL/df */
    float *dnorm;                   /* (N, C) dL/dx[:N] */
    float *dout;                    /* (C, T) dL/dx, channel-major (the convnet's layout) */
} mola_edit_ws;

/* Allocate the workspace (returns 0, or -1 after mola_error).
 * 1 <= N <= 4 L; L <= MOLA_MAX_MOTION_FRAMES / 4. */
int mola_edit_ws_init(mola_edit_ws *ws, const mola_model *m, int L, int N);
void mola_edit_ws_free(mola_edit_ws *ws);

/* Control loss of z0 (Z, L) against control (N, J, 3) (zeros free).
 * *loss (metres, summed over the constrained (frame, joint) entries) and,
 * when grad is not NULL, grad (Z, L) = dL/dz0.  ws->joints then holds the
 * joints of z0 (N, J, 3).  Returns 0 (never fails once ws is set up). */
int mola_edit_loss_grad(mola_edit_ws *ws, const mola_model *m, float *grad, double *loss, const float *z0,
                        const float *control);

/* Options of the guided sampler. */
typedef struct {
    int steps;          /* DDIM steps, 1..1000 (50) */
    float cfg;          /* classifier-free guidance; 0 or 1: conditional pass only */
    float edit_scale;   /* s of rho_t (the release's edit_scale); 0: plain generation */
    int step_mode;      /* MOLA_STEP_QUADRATIC / MOLA_STEP_CONSTANT */
    const int *repeats; /* [steps] r_t >= 1 per step in sampling order, or NULL: all 1 */
} mola_edit_opts;

/* Guided sampling of one latent z (Z, L) in place: the initial latent on
 * entry, z_0 on return.  text (D) the text embedding; control (N, J, 3),
 * N <= 4 L.  rng supplies the time-travel noise (drawn only when some
 * r_t > 1, Z*L values per re-noising, in C order).  loss_trace, if not NULL,
 * receives the control loss of every pass (sum of r_t entries).  With
 * edit_scale 0 and r_t = 1 the result equals mola_sample bit for bit.
 * Progress through mola_progress.  Returns 0 or -1 (mola_error). */
int mola_edit_sample(const mola_model *m, float *z, const float *text, int L, const float *control, int N,
                     const mola_edit_opts *o, mola_rng *rng, double *loss_trace);

/* Editing metrics of the release (doc/model.md "Tasks and metrics of the release"): over the
 * constrained entries (frame n, joint j with any y[n,j,:] != 0) the error
 * e = ||(J - y) (.) m||_2 in metres;
 *   traj_fail_20cm / 50cm = 1 if any e > 0.2 / 0.5 m, else 0
 *   kps_fail_20cm / 50cm  = share of entries with e > 0.2 / 0.5 m
 *   kps_mean_err          = mean e
 * joints, control (N, J, 3).  n_entries = the number of constrained entries
 * (0: all metrics 0). */
typedef struct {
    double traj_fail_20cm, traj_fail_50cm, kps_fail_20cm, kps_fail_50cm, kps_mean_err;
    long n_entries;
} mola_control_error;
void mola_control_errors(mola_control_error *e, const float *joints, const float *control, int N, int J);

/* Parse a repeat schedule: "r" (every step) or "r1,r2,...,r_steps" (one per
 * step, in sampling order), each an integer 1..100.  out [steps].  Errors
 * name `flag`. */
int mola_parse_repeats(int *out, int steps, const char *text, const char *flag);

#endif
