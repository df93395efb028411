/* train_match.h — contrastive text-motion training: a
 * T2M-structured evaluator (evaluator.h: movement conv encoder,
 * BiGRU motion encoder, BiGRU text encoder over learned word vectors + POS
 * one-hot) trained in C with hand-written backward passes and AdamW.  Used
 * twice with separately trained weights: `mola train-evaluator` keeps the
 * whole evaluator, `mola train-text` keeps only its text side as the
 * built-in text encoder (textenc.h; the motion side is a small helper).
 *
 * Loss: symmetric InfoNCE over the batch with logits
 *   l_ij = -|t_i - m_j|^2 / tau                         (t text, m motion)
 *   L = 1/(2B) sum_i [ -log softmax_j(l_i.)_i - log softmax_j(l_.i)_i ]
 * rather than T2M's margin loss: every pair of the batch gives a gradient
 * at every step (the margin loss only learns from the shuffled negatives
 * inside its margin, which makes short CPU runs slow to converge), and the
 * logits are negative squared Euclidean distances, so the learned geometry
 * is the one R-Precision and MMDist measure (Euclidean, doc/model.md
 * "Metrics").  Off-diagonal pairs with the same caption text (the
 * procedural corpus repeats captions) are masked out of both softmaxes:
 * they are not negatives.
 */
#ifndef MOLA_TRAIN_MATCH_H
#define MOLA_TRAIN_MATCH_H

#include <stdint.h>

#include "data/dataset.h"
#include "text/evaluator.h"
#include "text/text.h"

/* ---- gradients of the evaluator ------------------------------------------ */

/* d loss / d features of the InfoNCE loss above: returns the loss, writes
 * dt (B, D) and dm (B, D) (not accumulated).  text (B, D), motion (B, D);
 * group (B): items with equal group are the same caption (NULL: all
 * different); tau > 0.  Computed in double. */
double tm_infonce(float *dt, float *dm, const float *text, const float *motion, const int *group, int B, int D,
                  double tau);

/* Backward of evaluator_text_forward (the same ev, the activations it left,
 * its inputs): from dout (B, coemb) accumulate the text encoder's gradients
 * into g (a weights view of a params-shaped gradient array,
 * evaluator_weights_view) and d word_emb into dword (B, L, word_dim) (NULL:
 * skipped).  0 / -1 (out of memory). */
int tm_text_backward(const evaluator *ev, const evaluator_text_acts *a, evaluator_weights *g, float *dword,
                     const float *dout, const float *pos_onehot, int B, int L);
/* Backward of evaluator_motion_forward: gradients of the movement and motion
 * encoders into g from dout (B, coemb). */
int tm_motion_backward(const evaluator *ev, const evaluator_motion_acts *a, evaluator_weights *g, const float *dout,
                       int B);

/* PyTorch-style random initialisation of every tensor of ev (Linear / conv /
 * GRU: U(-1/sqrt(fan), 1/sqrt(fan)); LayerNorm 1, 0; h0 and word vectors
 * N(0, 1) scaled by 0.1 / 0.5), deterministic for seed. */
void tm_init_weights(evaluator *ev, uint64_t seed);

/* ---- training ------------------------------------------------------------ */

typedef struct {
    evaluator_config cfg; /* network sizes (vocab is set from the corpus; dim_pose 0 = the corpus width - 4) */
    const char *data_dir;
    const char *split;       /* "train" */
    const char *out_path;    /* the checkpoint is out_path + ".ckpt" */
    const char *stage;       /* checkpoint tag: "text" or "evaluator" */
    const char *log_path;    /* NULL or a TSV loss log */
    long iters;
    int batch;
    double lr, weight_decay, tau, clip;
    long warmup;
    uint64_t seed;
    long checkpoint_every;
    int resume;
    long stop_after;         /* testing: stop as on Ctrl-C after this iteration */
    int threads;
    long max_clips;
} tm_options;

void tm_defaults(tm_options *o);

typedef struct {
    long first_iter, iters_done;
    double seconds;
    double loss_first, loss_last; /* means over the first / last 10 iterations of this run */
    int clips, vocab;
    int interrupted;
} tm_result;

/* Train: ev receives the trained evaluator (vocab_words set, word_vectors
 * = the learned word vectors).  Checkpoints (ckpt_save) every
 * checkpoint_every iterations, at the end and on Ctrl-C / stop_after
 * (then res->interrupted = 1).  --resume continues to the same numbers as an
 * uninterrupted run (same options required).  0 / -1. */
int train_match(const tm_options *o, evaluator *ev, tm_result *res);

/* *n_clips = the clips of a split as tm_r_precision reads them (0 / -1), so
 * that a command can refuse a split too small before it trains. */
int tm_split_clips(const char *data_dir, const char *split, int *n_clips);

/* R-Precision top 1/2/3 and MMDist of ev on a split: one (caption, window)
 * per clip drawn with seed (the training sampler), in a shuffled order,
 * batches of 32 (metrics_r_precision).  Words not in ev's vocab are unk. */
int tm_r_precision(const evaluator *ev, const char *data_dir, const char *split, uint64_t seed, double top[3],
                   double *mm_dist, int *n_used);

#endif
