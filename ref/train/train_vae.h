/* train_vae.h — stage-1 training of MoLA v2 in C: the conv1d VAE with the
 * SAN discriminator (doc/model.md "Stage 1", "SAN discriminator",
 * "Stage-1 loss"; appendix A, Eq. 12), llm.c style: the
 * batched forward and hand-written backward of ref/infer/convnet.h, the losses of
 * ref/train/losses.h, AdamW and the multi-step schedule of ref/train/optim.h, crash-safe
 * checkpoints of ref/train/checkpoint.h.
 *
 * One iteration (the released train_vaesan.py loop):
 *   1. B windows of `window` frames: a training clip drawn uniformly (with
 *      replacement), z-normalised with the dataset's Mean/Std (std[0:4] and
 *      the 4 foot contacts divided by 5), padded with zeros to 200 frames
 *      with flag 1 on the clip's frames and 0 after, a window start uniform
 *      in [0, min(T, 200 - window)] (clips of 200 frames or more: [0, T -
 *      window], flag 1); clips shorter than the window are not used.
 *   2. encoder -> mu, logvar; z = mu + exp(logvar)^0.5 n (n: mola_randn_q16
 *      / 65536 of the run's generator); decoder -> raw output.
 *   3. generator loss = recon (masked SmoothL1 on the features + BCE with
 *      logits on the raw flag) + vel_w * vel + kl_w * KL + gan_w * SAN
 *      generator loss on the discriminator's view of the output (flag
 *      through the sigmoid, as the released pred_motion); AdamW step of the
 *      VAE (lr: linear warm-up, then x gamma at the milestone).
 *   4. discriminator loss = gan_w * (SAN real on the window + SAN generated on
 *      the detached output); AdamW step of the discriminator (a separate
 *      optimiser; no warm-up, as the released code).
 * Deterministic for a seed: every random number comes from one mola_rng,
 * whose state is in the checkpoint; OpenBLAS runs with a fixed thread count
 * (its sgemm partitions the output among threads with no reduction across
 * them, so the result does not depend on scheduling).
 */
#ifndef MOLA_TRAIN_VAE_H
#define MOLA_TRAIN_VAE_H

#include <stdint.h>
#include <stdio.h>

#include "mola_arch.h"

typedef struct {
    const char *data_dir;    /* HumanML3D-format folder (new_joint_vecs/, Mean.npy, Std.npy, train.txt) */
    const char *split;       /* "train" (default) or "all": DIR/<split>.txt */
    const char *out_path;    /* the model file written at the end (OUT.ckpt beside it) */
    const char *log_path;    /* loss curve TSV, or NULL */
    mola_config cfg;         /* the model's sizes (models/configs/NAME.json) */
    long iters;              /* iterations (20 000 released) */
    int batch;               /* 128 released */
    int window;              /* frames per training window, 64 */
    int pad_frames;          /* motions are padded to this many frames, 200 */
    double lr;               /* 1e-4 */
    long warmup;             /* 10 warm-up iterations, linear ramp */
    long milestone;          /* lr x gamma from this iteration on (10 000); <= 0: none */
    double gamma;            /* 0.1 */
    double kl_w, vel_w, gan_w; /* 1e-4, 0.5, 1e-3 */
    uint64_t seed;
    long checkpoint_every;   /* iterations between checkpoints (0: only at the end and on Ctrl-C) */
    int resume;              /* continue from OUT.ckpt */
    int threads;             /* OpenBLAS threads (0: 2) */
    long max_clips;          /* 0: all clips of the split */
    long stop_after;         /* testing: stop (as on Ctrl-C, with a checkpoint) after this iteration; 0 never */
    long val_every;          /* validate every N iterations (0: never); needs val_log */
    const char *val_split;   /* the held-out clips: DIR/<val_split>.txt ("val") */
    const char *val_log;     /* validation TSV: iter val_feat val_mpjpe_mm val_mpjpe_rel_mm */
    long val_clips;          /* at most this many validation clips (0: all) */
    const char *dump_path;   /* testing: write the first iteration's inputs, initial weights ("w.NAME"),
                                gradients before the AdamW steps ("g.NAME"), the batch "gt" (B, W, C),
                                the noise "noise" (B, Z, L) and "losses" (8: recon feat flag vel kl gen
                                disc_real disc_fake) as safetensors (tools/make_train_vectors.py --step) */
} tvae_options;

/* Validation (not part of the training: it reads no random number and
 * changes no weight, so a run with it is bit-identical to one without, and
 * --resume may switch it on or off): every val_every iterations each held-out
 * clip of at least `window` frames, its first min(T, 196) frames rounded down
 * to a multiple of the latent factor, goes through the VAE deterministically
 * (mu, flag channel 1) as doc/results.md's reconstructions do; val_feat is
 * the SmoothL1 of the normalised features (the training loss's "feat"),
 * val_mpjpe_mm the mean joint error after recover_from_ric (global, as
 * `mola eval --recon-only`), val_mpjpe_rel_mm the same with each frame's
 * pelvis subtracted (root-relative).  Frame-weighted means over the clips. */

/* Defaults of the released run (doc/model.md "Released run");
 * cfg = the official t2m size. */
void tvae_defaults(tvae_options *o);

/* Result figures of a run (for tests and benchmarks). */
typedef struct {
    long first_iter, iters_done;
    double recon_first, recon_last; /* mean recon loss over the first / last 10 iterations of this call */
    double seconds;                 /* training time of this call (wall clock) */
    double cpu_seconds;             /* CPU time of the process during the training loop (all threads) */
    int clips;                      /* clips used */
    int interrupted;                /* stopped by Ctrl-C / stop_after (checkpoint written) */
    int val_clips;                  /* validation clips (0: no validation) */
    double val_feat, val_mpjpe_mm, val_mpjpe_rel_mm; /* the last validation */
} tvae_result;

/* Run the training.  Returns 0 (also after an interruption that saved its
 * checkpoint), or -1 after mola_error. */
int train_vae(const tvae_options *o, tvae_result *res);

#endif
