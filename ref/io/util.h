/* util.h — errors, checked allocation and crash-safe output for the float reference.
 *
 * Error convention (used by every library function of ref/):
 *   a function that can fail returns 0 on success and -1 on failure, after
 *   calling mola_error("%s: what is wrong", path) exactly once with a
 *   one-line message that names the file (or the flag) and the problem.
 *   The CLI prints mola_last_error() on one line and exits with status 2.
 * Output convention: every file is written to "PATH.tmp.<pid>" and renamed
 * over PATH only when complete (mola_out_open / mola_out_commit), so a
 * failed or interrupted run never leaves a partial file.
 */
#ifndef MOLA_UTIL_H
#define MOLA_UTIL_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

/* Record the error message (printf format, one line, no trailing newline). */
void mola_error(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
const char *mola_last_error(void);
void mola_clear_error(void);

/* malloc/calloc that record "out of memory (N bytes)" and return NULL on
 * failure or on a size that overflows; n * size is checked. */
void *mola_malloc(size_t n);
void *mola_calloc(size_t n, size_t size);
/* 0 and *out = a*b when a*b fits in size_t, else -1. */
int mola_mul_ok(size_t a, size_t b, size_t *out);

/* Read a whole file into a new buffer (+1 NUL byte, not counted in *size).
 * Errors: missing file, a directory, unreadable, larger than max_bytes. */
int mola_read_file(const char *path, size_t max_bytes, uint8_t **data, size_t *size);

/* Crash-safe output: open a temporary file beside `path`; write to *fp;
 * mola_out_commit flushes, fsyncs, closes and renames it over `path`;
 * mola_out_abort closes and removes the temporary.  The temporary's name is
 * kept in o->tmp. */
typedef struct {
    FILE *fp;
    char path[4096];
    char tmp[4096 + 32];
} mola_out;
int mola_out_open(mola_out *o, const char *path);
int mola_out_commit(mola_out *o);
void mola_out_abort(mola_out *o);

/* Write a whole buffer atomically to path (open + fwrite + commit). */
int mola_write_file(const char *path, const void *data, size_t size);

/* Create a directory (and its parents) if missing; error if a non-directory
 * is in the way. */
int mola_mkdir_p(const char *path);

/* Join dir and name into out (size n); -1 with an error if it does not fit. */
int mola_path_join(char *out, size_t n, const char *dir, const char *name);

/* Monotonic seconds, for progress lines and benchmarks. */
double mola_now(void);

/* Progress on stderr: prints at most ~4 times a second, only when the job
 * has run longer than one second, and never when mola_quiet is set. */
extern int mola_quiet;
/* Per-input warnings (unknown caption words, cut captions): printed even
 * under mola_quiet (warnings are not progress); a loop over a whole corpus
 * sets mola_mute_warnings, where the same warning would repeat per caption. */
extern int mola_mute_warnings;
void mola_progress(const char *what, long done, long total);
void mola_progress_end(void);

#endif
