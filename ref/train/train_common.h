/* train_common.h — small helpers shared by the trainers (train_vae.c,
 * train_diffusion.c, train_match.c): the loss-log truncation of --resume, timing, the ETA
 * string and reading a config file.  (No BLAS kernel choice: the user sets
 * OPENBLAS_CORETYPE, see doc/training.md.)
 */
#ifndef MOLA_TRAIN_COMMON_H
#define MOLA_TRAIN_COMMON_H

#include <stddef.h>

#include "mola_arch.h"

/* Read a config JSON file (the model-file "config" schema of ref/infer/model.h,
 * mola_config_parse) into c.  -1 after mola_error naming the file. */
int train_read_config(mola_config *c, const char *path);

/* Loss log of a resumed run: keep `header` and the complete lines whose
 * first (tab-separated) field is an iteration < upto; a missing log is
 * started with the header.  (A killed run may have logged past its last
 * checkpoint, or half a line.)  Written atomically.  0 or -1. */
int train_log_truncate(const char *path, const char *header, long upto);

/* CPU time of the process (all threads), seconds. */
double train_cpu_now(void);

/* "H:MM:SS" of s seconds (0:00:00 for negative or absurd values). */
void train_fmt_eta(char *buf, size_t n, double s);

/* The loss figures of a run's summary: the mean of its first 10 iterations
 * and of its last 10 (a ring of the last 10 values).  Zero-initialise. */
typedef struct {
    double sum_first;
    long n_first;
    double last[10];
} train_loss_track;

/* Record the loss of the k-th iteration of this run (k = 0, 1, ...). */
void train_track_add(train_loss_track *t, long k, double loss);
/* Mean of the first min(10, n) losses (0 when none). */
double train_track_first(const train_loss_track *t);
/* Mean of the last min(10, n) losses after n iterations (0 when n = 0). */
double train_track_last(const train_loss_track *t, long n);

#endif
