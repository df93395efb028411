/* util.c — errors, allocation, atomic output (see util.h). */
#define _POSIX_C_SOURCE 200809L
#include "util.h"

#include <errno.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

static _Thread_local char err_buf[1024];
int mola_quiet = 0;
int mola_mute_warnings = 0;

void mola_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err_buf, sizeof err_buf, fmt, ap);
    va_end(ap);
    /* one line: fold any newline the caller let through */
    for (char *p = err_buf; *p; p++)
        if (*p == '\n' || *p == '\r') *p = ' ';
}

const char *mola_last_error(void) { return err_buf[0] ? err_buf : "unknown error"; }
void mola_clear_error(void) { err_buf[0] = 0; }

int mola_mul_ok(size_t a, size_t b, size_t *out)
{
    if (a != 0 && b > SIZE_MAX / a) return -1;
    *out = a * b;
    return 0;
}

void *mola_malloc(size_t n)
{
    void *p = malloc(n ? n : 1);
    if (!p) mola_error("out of memory (%zu bytes)", n);
    return p;
}

void *mola_calloc(size_t n, size_t size)
{
    size_t total;
    if (mola_mul_ok(n, size, &total)) {
        mola_error("allocation size overflows (%zu x %zu)", n, size);
        return NULL;
    }
    void *p = calloc(total ? total : 1, 1);
    if (!p) mola_error("out of memory (%zu bytes)", total);
    return p;
}

int mola_read_file(const char *path, size_t max_bytes, uint8_t **data, size_t *size)
{
    struct stat st;
    *data = NULL;
    *size = 0;
    if (stat(path, &st) != 0) {
        mola_error("%s: %s", path, strerror(errno));
        return -1;
    }
    if (S_ISDIR(st.st_mode)) {
        mola_error("%s: is a directory, expected a file", path);
        return -1;
    }
    FILE *f = fopen(path, "rb");
    if (!f) {
        mola_error("%s: %s", path, strerror(errno));
        return -1;
    }
    size_t cap = 1 << 16, n = 0;
    uint8_t *buf = malloc(cap + 1);
    if (!buf) {
        fclose(f);
        mola_error("%s: out of memory", path);
        return -1;
    }
    for (;;) {
        if (n == cap) {
            if (cap > max_bytes) break;
            size_t ncap = cap * 2;
            uint8_t *nb = realloc(buf, ncap + 1);
            if (!nb) {
                free(buf);
                fclose(f);
                mola_error("%s: out of memory", path);
                return -1;
            }
            buf = nb;
            cap = ncap;
        }
        size_t r = fread(buf + n, 1, cap - n, f);
        n += r;
        if (r == 0) break;
    }
    int bad = ferror(f);
    fclose(f);
    if (bad) {
        free(buf);
        mola_error("%s: read error", path);
        return -1;
    }
    if (n > max_bytes) {
        free(buf);
        mola_error("%s: file larger than %zu bytes", path, max_bytes);
        return -1;
    }
    buf[n] = 0;
    *data = buf;
    *size = n;
    return 0;
}

int mola_out_open(mola_out *o, const char *path)
{
    struct stat st;
    o->fp = NULL;
    if (strlen(path) >= sizeof o->path) {
        mola_error("%s: path too long", path);
        return -1;
    }
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode)) {
        mola_error("%s: is a directory, expected a file path", path);
        return -1;
    }
    snprintf(o->path, sizeof o->path, "%s", path);
    snprintf(o->tmp, sizeof o->tmp, "%s.tmp.%ld", path, (long)getpid());
    o->fp = fopen(o->tmp, "wb");
    if (!o->fp) {
        mola_error("%s: cannot write: %s", path, strerror(errno));
        return -1;
    }
    return 0;
}

int mola_out_commit(mola_out *o)
{
    int bad = fflush(o->fp) != 0 || ferror(o->fp);
    if (!bad) bad = fsync(fileno(o->fp)) != 0 && errno != EINVAL;
    bad |= fclose(o->fp) != 0;
    o->fp = NULL;
    if (bad) {
        remove(o->tmp);
        mola_error("%s: write failed: %s", o->path, strerror(errno));
        return -1;
    }
    if (rename(o->tmp, o->path) != 0) {
        mola_error("%s: cannot rename into place: %s", o->path, strerror(errno));
        remove(o->tmp);
        return -1;
    }
    return 0;
}

void mola_out_abort(mola_out *o)
{
    if (o->fp) fclose(o->fp);
    o->fp = NULL;
    remove(o->tmp);
}

int mola_write_file(const char *path, const void *data, size_t size)
{
    mola_out o;
    if (mola_out_open(&o, path)) return -1;
    if (size && fwrite(data, 1, size, o.fp) != size) {
        mola_out_abort(&o);
        mola_error("%s: write failed", path);
        return -1;
    }
    return mola_out_commit(&o);
}

int mola_mkdir_p(const char *path)
{
    char buf[4096];
    struct stat st;
    if (strlen(path) >= sizeof buf) {
        mola_error("%s: path too long", path);
        return -1;
    }
    snprintf(buf, sizeof buf, "%s", path);
    for (char *p = buf + 1; ; p++) {
        if (*p == '/' || *p == 0) {
            char c = *p;
            *p = 0;
            if (stat(buf, &st) != 0) {
                if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
                    mola_error("%s: cannot create directory: %s", buf, strerror(errno));
                    return -1;
                }
            } else if (!S_ISDIR(st.st_mode)) {
                mola_error("%s: exists and is not a directory", buf);
                return -1;
            }
            *p = c;
            if (c == 0) break;
        }
    }
    return 0;
}

int mola_path_join(char *out, size_t n, const char *dir, const char *name)
{
    int k = snprintf(out, n, "%s/%s", dir, name);
    if (k < 0 || (size_t)k >= n) {
        mola_error("%s/%s: path too long", dir, name);
        return -1;
    }
    return 0;
}

double mola_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static double progress_start = -1, progress_last = 0;
static int progress_shown = 0;

void mola_progress(const char *what, long done, long total)
{
    double now = mola_now();
    if (progress_start < 0) progress_start = now;
    if (mola_quiet || now - progress_start < 1.0 || (now - progress_last < 0.25 && done < total)) return;
    progress_last = now;
    double el = now - progress_start;
    double eta = done > 0 ? el * (double)(total - done) / (double)done : 0;
    fprintf(stderr, "\r%s %ld/%ld  %.1fs elapsed, ETA %.1fs   ", what, done, total, el, eta);
    progress_shown = 1;
}

void mola_progress_end(void)
{
    if (progress_shown && !mola_quiet) fputc('\n', stderr);
    progress_shown = 0;
    progress_start = -1;
}
