/* dataset.h — HumanML3D / KIT-ML folder reader for trainers and evaluators
 * (doc/model.md "Files of the dataset").
 *
 * A folder holds
 *   new_joint_vecs/NAME.npy   float32 (T, 263) (KIT: (T, 251)) raw features
 *   texts/NAME.txt            caption#word/TAG word/TAG ...#start#end, one a line
 *   train.txt val.txt test.txt all.txt   clip names, one a line
 *   Mean.npy Std.npy          float32 (263,) / (251,)
 * ds_load() reads one split into memory, following the text-to-motion
 * loader: a clip is kept when min_len <= T < max_len (40 / 24 and 200); a
 * caption with start = end = 0 describes the whole clip, any other caption
 * becomes its own crop, frames [int(start*20), int(end*20)) (20 for both
 * datasets, as the released loader has it), kept under the same length
 * rule.  Broken files are reported and skipped, never fatal: each one gives
 * one line on stderr ("dataset: texts/X.txt:3: caption line without '#'
 * (line skipped)") unless quiet, and every reason is counted in
 * ds->skipped[] and summarised by ds_print_summary().
 *
 * Motions are stored as (T, C) float32 rows, normalised with the
 * evaluator/MoLA statistics when opt.normalize is set: (x - mean) / std where
 * mean = Mean.npy and std = Std.npy with the root group (0:4) and the foot
 * contacts (last 4) divided by feat_bias (5).
 */
#ifndef MOLA_DATASET_H
#define MOLA_DATASET_H

#include <stdint.h>

#include "mola_arch.h"
#include <stdio.h>

#include "text/text.h"

enum { DS_AUTO = 0, DS_T2M = 1, DS_KIT = 2 };

/* Reasons a clip, crop or caption line is skipped (indices of ds->skipped). */
enum {
    DS_SKIP_BAD_NAME,      /* a split entry with '/', a leading '.', control characters or too long */
    DS_SKIP_NO_MOTION,     /* new_joint_vecs/NAME.npy missing */
    DS_SKIP_BAD_MOTION,    /* unreadable / corrupt / non-finite / not float32 2-D */
    DS_SKIP_WIDTH,         /* (T, C) with C != n_feats */
    DS_SKIP_SHORT,         /* T < min_len */
    DS_SKIP_LONG,          /* T >= max_len */
    DS_SKIP_NO_TEXT,       /* texts/NAME.txt missing or unreadable */
    DS_SKIP_BAD_LINE,      /* a caption line that is not caption#tokens#start#end (line dropped) */
    DS_SKIP_CROP,          /* a crop outside the clip or of a skipped length (caption dropped) */
    DS_SKIP_NO_CAPTION,    /* a clip left with no whole-clip caption and no crop */
    DS_SKIP_N
};
const char *ds_skip_reason(int r); /* "too short", ... */

typedef struct {
    char *text;         /* the caption, as written before the first '#' */
    text_token *tokens; /* (n_tokens); tagged by text_tokenize() when the file has no tags */
    int n_tokens;
    float start, end;   /* seconds; 0, 0 = the whole clip */
} ds_caption;

typedef struct {
    char name[80];      /* NAME, or NAME@k for the k-th crop of NAME */
    int T;              /* frames */
    float *motion;      /* (T, C), normalised when the dataset is */
    int n_captions;
    ds_caption *captions;
} ds_clip;

typedef struct {
    int kind;            /* DS_T2M or DS_KIT */
    int n_joints;        /* 22 / 21 */
    int C;               /* feature width: 263 / 251 */
    double fps;          /* 20 / 12.5 */
    int min_len, max_len;
    int normalized;      /* motions hold (x - mean) / std */
    float *mean, *std;   /* (C) the statistics used (std with feat_bias applied) */
    float *raw_std;      /* (C) Std.npy as read */
    int n_clips;
    ds_clip *clips;      /* (n_clips) */
    long n_frames;       /* sum of T */
    long n_names;        /* names in the split file */
    long skipped[DS_SKIP_N];
    char root[1024];
} dataset;

typedef struct {
    const char *root;  /* the dataset folder */
    const char *split; /* "train", "val", "test", "all" (root/<split>.txt) or a path to a .txt */
    int kind;          /* DS_AUTO (from Mean.npy's width), DS_T2M or DS_KIT */
    float feat_bias;   /* 0 -> 5 (the evaluator / MoLA normalisation); 1 = Std.npy as is */
    int normalize;     /* 1: store normalised motions */
    int min_len;       /* 0 -> 40 (T2M) / 24 (KIT) */
    int max_len;       /* 0 -> 200: clips of max_len frames or more are dropped */
    long max_clips;    /* 0 = all; else stop after this many names (for quick runs) */
    int quiet;         /* 1: no per-file lines on stderr (counts are still kept) */
} ds_options;

/* Load a split into ds.  Returns 0 (even with skipped files; see ds->skipped),
 * or -1 with mola_error for what makes the whole split unusable: a missing
 * or malformed Mean.npy / Std.npy (wrong shape, zero or negative std), a
 * missing or empty split file, no usable clip at all, out of memory. */
int ds_load(dataset *ds, const ds_options *opt);
void ds_free(dataset *ds);
/* One summary line: "dataset ROOT (split): N clips (F frames) from M names;
 * skipped: 3 too short, 1 wrong width, ...". */
void ds_print_summary(const dataset *ds, FILE *f, const char *split);

/* Read Mean.npy / Std.npy of root as (C,) each, C = n_feats; std_out gets
 * Std.npy with std[0:4] and std[C-4:C] divided by feat_bias.  raw_std may be
 * NULL.  -1 with mola_error on a missing file, wrong shape, std <= 0. */
int ds_read_stats(float *mean, float *std_out, float *raw_std, const char *root, int C,
                  float feat_bias);

/* Read a single motion file new_joint_vecs-style: float32 (T, C) with T >= 1.
 * *motion is malloc'ed (T, C).  -1 with mola_error naming the file. */
int ds_read_motion(float **motion, int *T, const char *path, int C);

/* Read a joints file new_joints-style: float32 (T, J, 3), T >= 1.  *joints
 * is malloc'ed (T, J, 3) metres.  -1 with mola_error naming the file. */
int ds_read_joints(float **joints, int *T, const char *path, int n_joints);

/* Parse one caption line (no trailing newline needed) into cap (owned
 * strings; free with ds_caption_free).  name is used in messages.  -1 with
 * mola_error for a line without 4 '#'-fields, unparsable start/end (NaN is
 * read as 0, as the released loader does), start > end, or malformed tokens. */
int ds_parse_caption(ds_caption *cap, const char *line, const char *name);
void ds_caption_free(ds_caption *cap);

/* ---- sampling for trainers --------------------------------------------- */

/* The project's one generator (arch/mola_arch.h: SplitMix64), so a trainer's
 * data order and its noise come from the same specified source. */
typedef mola_rng ds_rng;
void ds_rng_seed(ds_rng *r, uint64_t seed);
uint64_t ds_rng_next(ds_rng *r);          /* mola_rng_next */
double ds_rng_uniform(ds_rng *r);         /* [0, 1) */
int ds_rng_int(ds_rng *r, int n);         /* 0..n-1 */

/* Copy frames [start, start+len) of clip i into out (max_len, C) and zero
 * the rest (len <= max_len, start + len <= T).  Returns len or -1. */
int ds_window(float *out, const dataset *ds, int i, int start, int len, int max_len);

/* A random training example, as MLD/MoLA's loader draws it: a clip i
 * uniformly, one of its captions uniformly, the length cut to a multiple of
 * unit_length (one unit shorter with probability 1/3 when unit_length < 10),
 * capped at max_len, at a uniform start.  out (max_len, C) zero-padded.
 * Returns the length; *clip and *caption (either may be NULL) say what was
 * drawn. */
int ds_random_window(float *out, int max_len, const dataset *ds, int unit_length, ds_rng *rng,
                     int *clip, const ds_caption **caption);

/* B random examples: out (B, max_len, C), lengths (B), captions (B) (NULL ok). */
void ds_random_batch(float *out, int *lengths, const ds_caption **captions, int B, int max_len,
                     const dataset *ds, int unit_length, ds_rng *rng);

/* HumanML3D's cal_mean_variance: mean (C) over all frames of the clips
 * (raw features; motions[i] is (lengths[i], C)), std (C) per dimension then
 * averaged within the groups root-yaw 0:1, root-xz 1:3, root-y 3:4, ric,
 * rot, vel, feet.  -1 (mola_error) if there are no frames or J unsupported. */
int ds_compute_mean_std(float *mean, float *std, const float *const *motions, const int *lengths,
                        int n_clips, int n_joints);

#endif
