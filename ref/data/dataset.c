/* dataset.c — HumanML3D / KIT-ML folder reader (see dataset.h). */
#include "dataset.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "infer/motion.h"
#include "io/util.h"

#define MAX_TOKENS 256           /* tokens kept per caption */
#define MAX_TEXT_BYTES (1 << 20) /* a texts/NAME.txt larger than this is broken */
#define CROP_FPS 20.0            /* the released loader crops with *20 for both datasets */

static const char *const SKIP_REASONS[DS_SKIP_N] = {
    "bad name", "missing motion", "broken motion", "wrong width", "too short", "too long",
    "missing text", "bad caption line", "crop skipped", "no caption"};

const char *ds_skip_reason(int r) { return r >= 0 && r < DS_SKIP_N ? SKIP_REASONS[r] : "?"; }

/* ---- statistics -------------------------------------------------------- */

int ds_read_stats(float *mean, float *std_out, float *raw_std, const char *root, int C,
                  float feat_bias)
{
    char path[2048];
    tensor tm = {0}, ts = {0};
    if (mola_path_join(path, sizeof path, root, "Mean.npy") || npy_read_f32(path, &tm, 1, 1))
        return -1;
    if (tm.shape[0] != C) {
        mola_error("%s: shape (%lld,), expected (%d,)", path, (long long)tm.shape[0], C);
        tensor_free(&tm);
        return -1;
    }
    if (mola_path_join(path, sizeof path, root, "Std.npy") || npy_read_f32(path, &ts, 1, 1)) {
        tensor_free(&tm);
        return -1;
    }
    if (ts.shape[0] != C) {
        mola_error("%s: shape (%lld,), expected (%d,)", path, (long long)ts.shape[0], C);
        tensor_free(&tm), tensor_free(&ts);
        return -1;
    }
    const float *m = tm.data, *s = ts.data;
    for (int i = 0; i < C; i++)
        if (!(s[i] > 0)) {
            mola_error("%s: std[%d] = %g (must be > 0)", path, i, (double)s[i]);
            tensor_free(&tm), tensor_free(&ts);
            return -1;
        }
    if (!(feat_bias > 0)) feat_bias = 5.0f;
    for (int i = 0; i < C; i++) {
        mean[i] = m[i];
        if (raw_std) raw_std[i] = s[i];
        /* the evaluator's feat_bias: root (0:4) and foot contacts (last 4) weigh 5x */
        std_out[i] = (i < 4 || i >= C - 4) ? s[i] / feat_bias : s[i];
    }
    tensor_free(&tm), tensor_free(&ts);
    return 0;
}

/* Width of Mean.npy (for DS_AUTO); -1 with an error. */
static int stats_width(const char *root)
{
    char path[2048];
    tensor t = {0};
    if (mola_path_join(path, sizeof path, root, "Mean.npy") || npy_read_f32(path, &t, 1, 1)) return -1;
    int C = (int)t.shape[0];
    tensor_free(&t);
    if (C != MOTION_T2M_FEATS && C != MOTION_KIT_FEATS) {
        mola_error("%s: %d features, expected 263 (HumanML3D) or 251 (KIT-ML)", path, C);
        return -1;
    }
    return C;
}

int ds_compute_mean_std(float *mean, float *std, const float *const *motions, const int *lengths,
                        int n_clips, int n_joints)
{
    motion_layout L;
    if (motion_layout_of(&L, n_joints) < 0) return -1;
    int C = L.n_feats;
    double *s1 = calloc((size_t)C, sizeof(double)), *s2 = calloc((size_t)C, sizeof(double));
    if (!s1 || !s2) {
        free(s1), free(s2);
        mola_error("mean/std: out of memory");
        return -1;
    }
    long n = 0;
    for (int i = 0; i < n_clips; i++)
        for (int t = 0; t < lengths[i]; t++, n++)
            for (int c = 0; c < C; c++) s1[c] += motions[i][(size_t)t * C + c];
    if (n == 0) {
        free(s1), free(s2);
        mola_error("mean/std: no frames");
        return -1;
    }
    for (int c = 0; c < C; c++) s1[c] /= (double)n;
    /* two-pass variance (population, as np.std) */
    for (int i = 0; i < n_clips; i++)
        for (int t = 0; t < lengths[i]; t++)
            for (int c = 0; c < C; c++) {
                double d = motions[i][(size_t)t * C + c] - s1[c];
                s2[c] += d * d;
            }
    int bounds[8] = {0, 1, 3, 4, L.rot, L.vel, L.feet, C};
    for (int g = 0; g < 7; g++) {
        double acc = 0;
        for (int c = bounds[g]; c < bounds[g + 1]; c++) acc += sqrt(s2[c] / (double)n);
        acc /= (double)(bounds[g + 1] - bounds[g]);
        for (int c = bounds[g]; c < bounds[g + 1]; c++) std[c] = (float)acc;
    }
    for (int c = 0; c < C; c++) mean[c] = (float)s1[c];
    free(s1), free(s2);
    return 0;
}

/* ---- one motion file --------------------------------------------------- */

/* -1 for a broken file, -2 for a good file of the wrong width */
static int read_motion(float **motion, int *T, const char *path, int C)
{
    tensor t = {0};
    *motion = NULL;
    *T = 0;
    if (npy_read_f32(path, &t, 2, 2)) return -1;
    if (t.shape[1] != C) {
        mola_error("%s: shape (%lld, %lld), expected (T, %d)", path, (long long)t.shape[0],
                   (long long)t.shape[1], C);
        tensor_free(&t);
        return -2;
    }
    if (t.shape[0] < 1 || t.shape[0] > (1 << 24)) {
        mola_error("%s: %lld frames", path, (long long)t.shape[0]);
        tensor_free(&t);
        return -1;
    }
    *T = (int)t.shape[0];
    *motion = t.data; /* ownership moves to the caller */
    return 0;
}

int ds_read_motion(float **motion, int *T, const char *path, int C)
{
    return read_motion(motion, T, path, C) ? -1 : 0;
}

int ds_read_joints(float **joints, int *T, const char *path, int n_joints)
{
    tensor t = {0};
    *joints = NULL;
    *T = 0;
    if (npy_read_f32(path, &t, 3, 3)) return -1;
    if (t.shape[1] != n_joints || t.shape[2] != 3 || t.shape[0] < 1 || t.shape[0] > (1 << 24)) {
        mola_error("%s: shape (%lld, %lld, %lld), expected (T, %d, 3)", path, (long long)t.shape[0],
                   (long long)t.shape[1], (long long)t.shape[2], n_joints);
        tensor_free(&t);
        return -1;
    }
    *T = (int)t.shape[0];
    *joints = t.data;
    return 0;
}

/* ---- caption lines ----------------------------------------------------- */

void ds_caption_free(ds_caption *cap)
{
    free(cap->text);
    free(cap->tokens);
    memset(cap, 0, sizeof *cap);
}

/* strtod of the whole (trimmed) field; NaN -> 0 as np.isnan in the loader. */
static int parse_seconds(const char *s, size_t n, float *out)
{
    char buf[64];
    while (n && isspace((unsigned char)*s)) s++, n--;
    while (n && isspace((unsigned char)s[n - 1])) n--;
    if (n == 0 || n >= sizeof buf) return -1;
    memcpy(buf, s, n);
    buf[n] = 0;
    char *end;
    errno = 0;
    double v = strtod(buf, &end);
    if (*end || errno == ERANGE) return -1;
    if (isnan(v)) v = 0;
    /* beyond 1e6 s (no clip is that long) the float cast and the frame
     * index start * fps would overflow: refuse the line */
    if (isinf(v) || v < 0 || v > 1e6) return -1;
    *out = (float)v;
    return 0;
}

int ds_parse_caption(ds_caption *cap, const char *line, const char *name)
{
    memset(cap, 0, sizeof *cap);
    /* fields: caption # tokens # start # end (extra '#' fields are ignored, as split('#')[0..3]) */
    const char *f[5];
    size_t len[4];
    int nf = 0;
    size_t n = strlen(line);
    while (n && (line[n - 1] == '\n' || line[n - 1] == '\r')) n--;
    f[0] = line;
    for (size_t i = 0; i < n && nf < 4; i++)
        if (line[i] == '#') {
            len[nf] = (size_t)(line + i - f[nf]);
            nf++;
            f[nf] = line + i + 1;
        }
    if (nf < 4) {
        if (nf == 3) len[3] = (size_t)(line + n - f[3]), nf = 4;
        else {
            mola_error(nf == 0 ? "%s: caption line without '#'"
                               : "%s: caption line with %d '#' fields, expected caption#tokens#start#end",
                       name, nf + 1);
            return -1;
        }
    } else {
        /* a 5th field exists: the end field stops at the next '#' */
        const char *e = memchr(f[3], '#', (size_t)(line + n - f[3]));
        len[3] = (size_t)((e ? e : line + n) - f[3]);
    }
    float start, end;
    if (parse_seconds(f[2], len[2], &start) || parse_seconds(f[3], len[3], &end)) {
        mola_error("%s: start/end \"%.*s#%.*s\" are not seconds", name, (int)(len[2] > 20 ? 20 : len[2]),
                   f[2], (int)(len[3] > 20 ? 20 : len[3]), f[3]);
        return -1;
    }
    if (end < start) {
        mola_error("%s: end %g before start %g", name, (double)end, (double)start);
        return -1;
    }
    /* caption text (trimmed) */
    const char *c = f[0];
    size_t cl = len[0];
    while (cl && isspace((unsigned char)*c)) c++, cl--;
    while (cl && isspace((unsigned char)c[cl - 1])) cl--;
    if (cl == 0) {
        mola_error("%s: empty caption", name);
        return -1;
    }
    cap->text = malloc(cl + 1);
    cap->tokens = malloc(sizeof(text_token) * MAX_TOKENS);
    char *tokfield = malloc(len[1] + 1);
    if (!cap->text || !cap->tokens || !tokfield) {
        free(tokfield);
        ds_caption_free(cap);
        mola_error("%s: out of memory", name);
        return -1;
    }
    memcpy(cap->text, c, cl);
    cap->text[cl] = 0;
    memcpy(tokfield, f[1], len[1]);
    tokfield[len[1]] = 0;
    /* tags present when the field has a '/'; else tag the caption ourselves */
    int nt;
    if (strchr(tokfield, '/'))
        nt = text_parse_tokens(cap->tokens, MAX_TOKENS, tokfield, name);
    else
        nt = text_tokenize(cap->tokens, MAX_TOKENS, cap->text);
    free(tokfield);
    if (nt < 0) {
        ds_caption_free(cap);
        return -1;
    }
    cap->n_tokens = nt < MAX_TOKENS ? nt : MAX_TOKENS;
    cap->start = start;
    cap->end = end;
    return 0;
}

/* ---- the folder -------------------------------------------------------- */

static void note(const ds_options *opt, const char *fmt, const char *a, const char *b)
{
    if (opt->quiet) return;
    fprintf(stderr, "dataset: ");
    fprintf(stderr, fmt, a, b);
    fputc('\n', stderr);
}

static int valid_name(const char *s)
{
    size_t n = strlen(s);
    if (n == 0 || n >= 64 || s[0] == '.') return 0;
    for (size_t i = 0; i < n; i++)
        if (s[i] == '/' || s[i] == '\\' || (unsigned char)s[i] < 32) return 0;
    return 1;
}

/* Append a clip (takes ownership of motion and captions). */
static int add_clip(dataset *ds, int *cap, const char *name, float *motion, int T, ds_caption *caps,
                    int n_caps)
{
    if (ds->n_clips == *cap) {
        int nc = *cap ? *cap * 2 : 256;
        ds_clip *nclips = realloc(ds->clips, sizeof(ds_clip) * (size_t)nc);
        if (!nclips) {
            mola_error("dataset: out of memory (%d clips)", nc);
            return -1;
        }
        ds->clips = nclips;
        *cap = nc;
    }
    ds_clip *c = &ds->clips[ds->n_clips++];
    snprintf(c->name, sizeof c->name, "%s", name);
    c->T = T;
    c->motion = motion;
    c->captions = caps;
    c->n_captions = n_caps;
    ds->n_frames += T;
    return 0;
}

static void free_captions(ds_caption *caps, int n)
{
    for (int i = 0; i < n; i++) ds_caption_free(&caps[i]);
    free(caps);
}

/* Load one clip NAME with its captions and crops.  Returns -1 only for a
 * fatal error (out of memory); skips are counted. */
static int load_clip(dataset *ds, const ds_options *opt, const char *name, int *clip_cap)
{
    char mpath[2048], tpath[2048], rel[256];
    snprintf(rel, sizeof rel, "new_joint_vecs/%s.npy", name);
    if (mola_path_join(mpath, sizeof mpath, ds->root, rel)) return -1;
    snprintf(rel, sizeof rel, "texts/%s.txt", name);
    if (mola_path_join(tpath, sizeof tpath, ds->root, rel)) return -1;

    FILE *probe = fopen(mpath, "rb");
    if (!probe) {
        ds->skipped[DS_SKIP_NO_MOTION]++;
        note(opt, "%s: missing motion (clip %s skipped)", mpath, name);
        return 0;
    }
    fclose(probe);
    float *motion;
    int T, rc = read_motion(&motion, &T, mpath, ds->C);
    if (rc) {
        ds->skipped[rc == -2 ? DS_SKIP_WIDTH : DS_SKIP_BAD_MOTION]++;
        note(opt, "%s (clip %s skipped)", mola_last_error(), name);
        return 0;
    }
    /* the released loader drops a clip outside [min_len, max_len) before
     * reading its captions (its crops included) */
    if (T < ds->min_len || T >= ds->max_len) {
        free(motion);
        ds->skipped[T < ds->min_len ? DS_SKIP_SHORT : DS_SKIP_LONG]++;
        return 0;
    }
    /* captions */
    uint8_t *text;
    size_t text_size;
    if (mola_read_file(tpath, MAX_TEXT_BYTES, &text, &text_size)) {
        free(motion);
        ds->skipped[DS_SKIP_NO_TEXT]++;
        note(opt, "%s (clip %s skipped)", mola_last_error(), name);
        return 0;
    }
    int n_caps = 0, caps_cap = 8, n_crops = 0, fatal = 0;
    ds_caption *caps = malloc(sizeof(ds_caption) * (size_t)caps_cap);
    if (!caps) fatal = 1;
    char *p = (char *)text, *end = p + text_size;
    int lineno = 0;
    while (!fatal && p < end) {
        char *nl = memchr(p, '\n', (size_t)(end - p));
        char *e = nl ? nl : end;
        lineno++;
        *e = 0;
        char *q = p;
        p = nl ? nl + 1 : end;
        while (*q == ' ' || *q == '\t' || *q == '\r') q++;
        if (!*q) continue; /* blank line */
        char where[2100];
        snprintf(where, sizeof where, "%s:%d", tpath, lineno);
        ds_caption c;
        if (ds_parse_caption(&c, q, where)) {
            ds->skipped[DS_SKIP_BAD_LINE]++;
            note(opt, "%s (line skipped)%s", mola_last_error(), "");
            continue;
        }
        if (c.start == 0 && c.end == 0) {
            if (n_caps == caps_cap) {
                ds_caption *nc = realloc(caps, sizeof(ds_caption) * (size_t)(caps_cap *= 2));
                if (!nc) {
                    ds_caption_free(&c);
                    fatal = 1;
                    break;
                }
                caps = nc;
            }
            caps[n_caps++] = c;
            continue;
        }
        /* a crop: frames [int(start*20), int(end*20)) clipped to the clip, as numpy slicing */
        long a = (long)(c.start * CROP_FPS), b = (long)(c.end * CROP_FPS);
        if (b > T) b = T;
        long len = b - a;
        if (a >= T || len < ds->min_len || len >= ds->max_len) {
            ds->skipped[DS_SKIP_CROP]++;
            ds_caption_free(&c);
            continue;
        }
        float *sub = malloc(sizeof(float) * (size_t)len * ds->C);
        ds_caption *one = malloc(sizeof(ds_caption));
        if (!sub || !one) {
            free(sub), free(one);
            ds_caption_free(&c);
            fatal = 1;
            break;
        }
        memcpy(sub, motion + (size_t)a * ds->C, sizeof(float) * (size_t)len * ds->C);
        *one = c;
        char cname[96];
        snprintf(cname, sizeof cname, "%s@%d", name, n_crops++);
        if (add_clip(ds, clip_cap, cname, sub, (int)len, one, 1)) {
            free(sub);
            free_captions(one, 1);
            fatal = 1;
        }
    }
    free(text);
    if (fatal) {
        free(motion);
        if (caps) free_captions(caps, n_caps);
        mola_error("dataset: out of memory reading %s", name);
        return -1;
    }
    if (n_caps > 0) {
        if (add_clip(ds, clip_cap, name, motion, T, caps, n_caps)) {
            free(motion);
            free_captions(caps, n_caps);
            return -1;
        }
        return 0;
    }
    free(caps);
    free(motion);
    if (n_crops == 0) {
        ds->skipped[DS_SKIP_NO_CAPTION]++;
        note(opt, "%s: no usable caption (clip %s skipped)", tpath, name);
    }
    return 0;
}

int ds_load(dataset *ds, const ds_options *opt)
{
    memset(ds, 0, sizeof *ds);
    if (!opt->root || !opt->split) {
        mola_error("dataset: root and split are required");
        return -1;
    }
    if (strlen(opt->root) >= sizeof ds->root) {
        mola_error("%s: path too long", opt->root);
        return -1;
    }
    snprintf(ds->root, sizeof ds->root, "%s", opt->root);
    int kind = opt->kind;
    if (kind == DS_AUTO) {
        int C = stats_width(opt->root);
        if (C < 0) return -1;
        kind = C == MOTION_T2M_FEATS ? DS_T2M : DS_KIT;
    }
    ds->kind = kind;
    ds->n_joints = kind == DS_KIT ? MOTION_KIT_JOINTS : MOTION_T2M_JOINTS;
    ds->C = motion_n_feats(ds->n_joints);
    ds->fps = kind == DS_KIT ? 12.5 : 20.0;
    ds->min_len = opt->min_len > 0 ? opt->min_len : (kind == DS_KIT ? 24 : 40);
    ds->max_len = opt->max_len > 0 ? opt->max_len : 200;
    ds->mean = malloc(sizeof(float) * ds->C);
    ds->std = malloc(sizeof(float) * ds->C);
    ds->raw_std = malloc(sizeof(float) * ds->C);
    if (!ds->mean || !ds->std || !ds->raw_std) {
        mola_error("dataset: out of memory");
        ds_free(ds);
        return -1;
    }
    if (ds_read_stats(ds->mean, ds->std, ds->raw_std, opt->root, ds->C, opt->feat_bias)) {
        ds_free(ds);
        return -1;
    }
    /* the split file */
    char spath[2048];
    const char *sp = opt->split;
    if (strchr(sp, '/') || (strlen(sp) > 4 && !strcmp(sp + strlen(sp) - 4, ".txt")))
        snprintf(spath, sizeof spath, "%s", sp);
    else {
        char fname[256];
        snprintf(fname, sizeof fname, "%s.txt", sp);
        if (mola_path_join(spath, sizeof spath, opt->root, fname)) {
            ds_free(ds);
            return -1;
        }
    }
    uint8_t *names;
    size_t nsize;
    if (mola_read_file(spath, (size_t)64 << 20, &names, &nsize)) {
        ds_free(ds);
        return -1;
    }
    int clip_cap = 0;
    long total = 0;
    for (size_t i = 0; i < nsize; i++) total += names[i] == '\n';
    char *p = (char *)names, *end = p + nsize;
    while (p < end) {
        char *nl = memchr(p, '\n', (size_t)(end - p));
        char *e = nl ? nl : end;
        *e = 0;
        char *q = p;
        p = nl ? nl + 1 : end;
        while (*q && isspace((unsigned char)*q)) q++;
        size_t n = strlen(q);
        while (n && isspace((unsigned char)q[n - 1])) q[--n] = 0;
        if (n == 0) continue;
        if (opt->max_clips > 0 && ds->n_names >= opt->max_clips) break;
        ds->n_names++;
        if (!valid_name(q)) {
            ds->skipped[DS_SKIP_BAD_NAME]++;
            note(opt, "%s: bad clip name \"%.60s\" (skipped)", spath, q);
            continue;
        }
        if (load_clip(ds, opt, q, &clip_cap)) {
            free(names);
            ds_free(ds);
            return -1;
        }
        if (!opt->quiet) mola_progress("dataset", ds->n_names, total > ds->n_names ? total : ds->n_names);
    }
    if (!opt->quiet) mola_progress_end();
    free(names);
    if (ds->n_names == 0) {
        mola_error("%s: empty split (no clip names)", spath);
        ds_free(ds);
        return -1;
    }
    if (ds->n_clips == 0) {
        char msg[512];
        int k = 0;
        for (int r = 0; r < DS_SKIP_N; r++)
            if (ds->skipped[r] && k < (int)sizeof msg - 40)
                k += snprintf(msg + k, sizeof msg - (size_t)k, "%s%ld %s", k ? ", " : "", ds->skipped[r],
                              SKIP_REASONS[r]);
        mola_error("%s: no usable clip among %ld names (%s)", spath, ds->n_names, k ? msg : "none");
        ds_free(ds);
        return -1;
    }
    if (opt->normalize) {
        for (int i = 0; i < ds->n_clips; i++)
            motion_normalize(ds->clips[i].motion, ds->clips[i].motion, ds->mean, ds->std,
                             ds->clips[i].T, ds->C);
        ds->normalized = 1;
    }
    return 0;
}

void ds_free(dataset *ds)
{
    for (int i = 0; i < ds->n_clips; i++) {
        free(ds->clips[i].motion);
        free_captions(ds->clips[i].captions, ds->clips[i].n_captions);
    }
    free(ds->clips);
    free(ds->mean), free(ds->std), free(ds->raw_std);
    memset(ds, 0, sizeof *ds);
}

void ds_print_summary(const dataset *ds, FILE *f, const char *split)
{
    long caps = 0;
    for (int i = 0; i < ds->n_clips; i++) caps += ds->clips[i].n_captions;
    fprintf(f, "dataset %s (%s): %d clips, %ld captions, %ld frames from %ld names", ds->root,
            split ? split : "?", ds->n_clips, caps, ds->n_frames, ds->n_names);
    int any = 0;
    for (int r = 0; r < DS_SKIP_N; r++)
        if (ds->skipped[r]) fprintf(f, "%s%ld %s", any++ ? ", " : "; skipped: ", ds->skipped[r], SKIP_REASONS[r]);
    fputc('\n', f);
}

/* ---- sampling ---------------------------------------------------------- */

void ds_rng_seed(ds_rng *r, uint64_t seed) { mola_rng_seed(r, seed); }

uint64_t ds_rng_next(ds_rng *r) { return mola_rng_next(r); }

double ds_rng_uniform(ds_rng *r) { return (double)(ds_rng_next(r) >> 11) * (1.0 / 9007199254740992.0); }

int ds_rng_int(ds_rng *r, int n) { return n <= 1 ? 0 : (int)(ds_rng_uniform(r) * n); }

int ds_window(float *out, const dataset *ds, int i, int start, int len, int max_len)
{
    // out (max_len, C)
    if (i < 0 || i >= ds->n_clips || start < 0 || len < 0 || len > max_len ||
        start + len > ds->clips[i].T) {
        mola_error("dataset: window %d+%d of clip %d is out of range", start, len, i);
        return -1;
    }
    size_t C = (size_t)ds->C;
    memcpy(out, ds->clips[i].motion + (size_t)start * C, sizeof(float) * (size_t)len * C);
    memset(out + (size_t)len * C, 0, sizeof(float) * (size_t)(max_len - len) * C);
    return len;
}

int ds_random_window(float *out, int max_len, const dataset *ds, int unit_length, ds_rng *rng,
                     int *clip, const ds_caption **caption)
{
    // out (max_len, C)
    int i = ds_rng_int(rng, ds->n_clips);
    const ds_clip *c = &ds->clips[i];
    int cap_i = ds_rng_int(rng, c->n_captions);
    int u = unit_length > 0 ? unit_length : 1;
    int len = c->T < max_len ? c->T : max_len;
    /* MLD/MoLA: coin in {single, single, double} when unit_length < 10 */
    int dbl = u < 10 && ds_rng_int(rng, 3) == 2;
    int m = (len / u - (dbl ? 1 : 0)) * u;
    if (m <= 0) m = len / u * u > 0 ? len / u * u : len;
    int start = ds_rng_int(rng, c->T - m + 1);
    ds_window(out, ds, i, start, m, max_len);
    if (clip) *clip = i;
    if (caption) *caption = &c->captions[cap_i];
    return m;
}

void ds_random_batch(float *out, int *lengths, const ds_caption **captions, int B, int max_len,
                     const dataset *ds, int unit_length, ds_rng *rng)
{
    // out (B, max_len, C), lengths (B), captions (B)
    for (int b = 0; b < B; b++)
        lengths[b] = ds_random_window(out + (size_t)b * max_len * ds->C, max_len, ds, unit_length, rng,
                                      NULL, captions ? &captions[b] : NULL);
}
