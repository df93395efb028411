/* train_common.h — small helpers shared by the trainers (train_vae.c,
 * train_diffusion.c): the loss-log truncation of --resume, timing, the ETA
 * string, reading a config file, and the OpenBLAS kernel choice of the
 * training commands.
 */
#ifndef MOLA_TRAIN_COMMON_H
#define MOLA_TRAIN_COMMON_H

#include <stddef.h>

#include "mola_arch.h"

/* Read a config JSON file (the model-file "config" schema of ref/model.h,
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

/* OpenBLAS picks its kernels once, when the library loads, and Debian's
 * build files AMD Zen 4 (AVX-512) under its AVX2 "Haswell" kernels; the
 * AVX-512 "SkylakeX" sgemm is about twice as fast there (doc/training.md).
 * On such a machine this sets OPENBLAS_CORETYPE=SkylakeX and re-executes the
 * same command line once (it returns only when nothing was done or the exec
 * failed).  OPENBLAS_CORETYPE set by the user, or MOLA_KEEP_BLAS=1, keeps
 * whatever it says.  For the training commands (cli/), called first thing. */
void train_prefer_avx512_blas(void);

#endif
