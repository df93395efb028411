/* train_common.c — helpers shared by the trainers (see train_common.h). */
#include "train_common.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "io/io.h"
#include "infer/model.h"
#include "io/util.h"

int train_read_config(mola_config *c, const char *path)
{
    uint8_t *text = NULL;
    size_t n = 0;
    if (mola_read_file(path, 1 << 20, &text, &n)) return -1;
    int rc = mola_config_parse(c, (const char *)text, path);
    free(text);
    return rc;
}

int train_log_truncate(const char *path, const char *header, long upto)
{
    uint8_t *text = NULL;
    size_t n = 0;
    size_t hl = strlen(header);
    if (mola_read_file(path, (size_t)1 << 30, &text, &n)) {
        mola_clear_error(); /* no log yet: start one */
        return mola_write_file(path, header, hl);
    }
    strbuf b = { 0 };
    sb_printf(&b, "%s", header);
    size_t pos = 0;
    while (pos < n) {
        char *nl = memchr(text + pos, '\n', n - pos);
        if (!nl) break; /* a half-written last line */
        size_t len = (size_t)(nl - (char *)text) - pos;
        char *line = (char *)text + pos;
        char *end;
        long it = strtol(line, &end, 10);
        if (end != line && *end == '\t' && it < upto) sb_printf(&b, "%.*s\n", (int)len, line);
        pos += len + 1;
    }
    free(text);
    int rc = b.failed ? -1 : mola_write_file(path, b.buf, b.len);
    sb_free(&b);
    return rc;
}

double train_cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void train_fmt_eta(char *buf, size_t n, double s)
{
    if (!(s >= 0) || s > 1e7) s = 0;
    long t = (long)(s + 0.5);
    snprintf(buf, n, "%ld:%02ld:%02ld", t / 3600, t / 60 % 60, t % 60);
}

void train_track_add(train_loss_track *t, long k, double loss)
{
    if (k < 10) {
        t->sum_first += loss;
        t->n_first++;
    }
    t->last[k % 10] = loss;
}

double train_track_first(const train_loss_track *t)
{
    return t->n_first ? t->sum_first / t->n_first : 0;
}

double train_track_last(const train_loss_track *t, long n)
{
    long nl = n < 10 ? n : 10;
    double s = 0;
    for (long q = 0; q < nl; q++) s += t->last[q]; /* in ring order, as the trainers always summed */
    return nl ? s / nl : 0;
}
