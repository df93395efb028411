/* metrics.h — the five text-to-motion metrics of the paper (appendix D) and
 * the 20-repetition protocol, over evaluator features.
 *
 * Inputs are float32 feature matrices in C order, one row per sample:
 *   text   (N, D)  text-encoder features          (doc/model.md "The evaluator and the metrics", D = 512)
 *   motion (N, D)  motion-encoder features, row i matched with text row i
 * Every sum is accumulated in double precision; the results are doubles.
 * Definitions follow the released evaluation code (doc/model.md "Metrics"); where
 * it differs from the appendix's wording the code wins and the comment says so.
 *
 * Randomness (Diversity, MModality) comes from the project's integer
 * generator (arch/mola_arch.h, SplitMix64), so a seed fixes every result;
 * tools/metrics_oracle.py replays the same draws in Python.
 *
 * Functions that can fail return 0 / -1 and call mola_error() once
 * (ref/io/util.h); size arguments are checked (N, D >= 1 etc.).
 */
#ifndef MOLA_METRICS_H
#define MOLA_METRICS_H

#include <stdint.h>

#include "mola_arch.h"

#define METRICS_BATCH 32       /* R-Precision batch: 1 true + 31 mismatched texts */
#define METRICS_TOP_K 3        /* R-Precision top 1, 2, 3 */
#define METRICS_DIV_PAIRS 300  /* S_d (appendix eq. 15) */
#define METRICS_MM_PAIRS 10    /* S_l (appendix eq. 16) */
#define METRICS_MM_REPEATS 30  /* motions generated per text for MModality */
#define METRICS_REPETITIONS 20 /* protocol repetitions */

/* ---- distances ------------------------------------------------------- */

/* dist (N1, N2): dist[i*N2 + j] = |a_i - b_j| (Euclidean), computed as the
 * released code does, sqrt(|a_i|^2 + |b_j|^2 - 2 a_i.b_j), in double and
 * clamped at 0 before the root (rounding can make the radicand slightly
 * negative for nearly equal rows; numpy would give NaN there).
 * a (N1, D), b (N2, D).  Cannot fail. */
void metrics_distance_matrix(double *dist, const float *a, const float *b, int N1, int N2, int D);

/* |a - b| of two D-vectors, by the difference (as Diversity/MModality use
 * linalg.norm(a - b)), in double. */
double metrics_distance(const float *a, const float *b, int D);

/* ---- R-Precision and MMDist ------------------------------------------- */

/* R-Precision top 1..3 and MMDist over consecutive batches of `batch` rows
 * in row order (rows 0..batch-1, batch..2*batch-1, ...); a last partial
 * batch is dropped, so n_used = (N / batch) * batch rows count.
 *   In each batch the distance matrix d[i][j] = |text_i - motion_j| is
 *   ranked along j for every text i (np.argsort(dist, axis=1) in the
 *   released code — the appendix words it per motion, the code per text;
 *   we follow the code).  The rank of the true pair is the number of j with
 *   d[i][j] < d[i][i] plus those with d[i][j] == d[i][i] and j < i (a stable
 *   sort).  top[k-1] = fraction of rows with rank < k, k = 1..3, in [0, 1]
 *   and non-decreasing in k.
 *   mm_dist = sum of d[i][i] over the used rows / n_used (MMDist, eq. 14;
 *   the trace of each batch matrix), >= 0.
 * text (N, D), motion (N, D); top (3); mm_dist and n_used may be NULL.
 * Errors: N < batch (no complete batch), batch < 3, D < 1. */
int metrics_r_precision(double top[METRICS_TOP_K], double *mm_dist, int *n_used, const float *text,
                        const float *motion, int N, int D, int batch);

/* ---- FID ------------------------------------------------------------- */

/* mu (D) = mean of the rows of x (N, D); cov (D, D) = covariance with
 * ddof 1 (np.cov(x, rowvar=False)), two-pass, double.  Errors: N < 2. */
int metrics_mean_cov(double *mu, double *cov, const float *x, int N, int D);

/* tr(A^1/2) of a symmetric positive semi-definite A (D, D) from its
 * eigenvalues (LAPACK dsyevd): sum_i sqrt(max(lambda_i, 0)).  A is
 * symmetrised first; it is not modified.  Errors: LAPACK failure. */
int metrics_trace_sqrt_psd(double *out, const double *A, int D);

/* tr((S1 S2)^1/2) = sum sqrt(lambda(S1^1/2 S2 S1^1/2)): S1 = V diag(l) V^T
 * (dsyevd), W = V diag(sqrt(max(l, 0))), and W^T S2 W is similar to
 * S1^1/2 S2 S1^1/2 (an orthogonal change of basis), so its eigenvalues are
 * taken instead.  S1, S2 (D, D) symmetric PSD.  This equals the trace of
 * scipy.linalg.sqrtm(S1 @ S2) (whose eigenvalues are the square roots of
 * those of S1 S2, all real and >= 0) without a non-symmetric Schur form. */
int metrics_trace_sqrt_product(double *out, const double *S1, const double *S2, int D);

/* FID (eq. 13) = |mu1 - mu2|^2 + tr(S1) + tr(S2) - 2 tr((S1 S2)^1/2), >= 0
 * up to rounding (tiny negative values are returned as they are).
 * mu1, mu2 (D); S1, S2 (D, D). */
int metrics_fid_stats(double *fid, const double *mu1, const double *S1, const double *mu2, const double *S2,
                      int D);
/* FID between the rows of x1 (N1, D) (real) and x2 (N2, D) (generated).
 * Errors: N1 or N2 < 2, out of memory, LAPACK failure. */
int metrics_fid(double *fid, const float *x1, int N1, const float *x2, int N2, int D);

/* ---- random pairs: Diversity and MModality -------------------------- */

/* A uniform integer in [0, m), m >= 1: mola_rng_next(r) % m (the modulo
 * bias is below m / 2^64, negligible for m < 2^32; kept for an exact,
 * easily replayed definition). */
uint32_t metrics_rand_below(mola_rng *r, uint32_t m);

/* idx (k): k distinct indices from [0, n) in random order, the analogue of
 * np.random.choice(n, k, replace=False): a partial Fisher-Yates shuffle of
 * 0..n-1, for i = 0..k-1 swap p[i] with p[i + rand_below(n - i)], idx = p[0..k).
 * scratch (n) ints.  Requires 1 <= k <= n.  Draws exactly k numbers. */
void metrics_choice(int *idx, int *scratch, int n, int k, mola_rng *r);

/* S_d for N samples: 300 when N > 300, 100 when 100 < N <= 300 (the
 * released code), and N - 1 when N <= 100 (the released code would assert
 * here; our extension so small sets still get a number). 0 when N < 2. */
int metrics_diversity_pairs(int N);

/* Diversity (eq. 15) = mean over s < S of |x[first_s] - x[second_s]|, where
 * first = choice(N, S) and then second = choice(N, S) are drawn from r in
 * that order (as the released code; a pair may repeat an index, distance 0).
 * x (N, D); S in [1, N] (pass metrics_diversity_pairs(N)).  If first/second
 * are non-NULL they receive the indices (S each). Errors: S out of range. */
int metrics_diversity(double *out, const float *x, int N, int D, int S, mola_rng *r, int *first, int *second);

/* MModality (eq. 16) = mean over k < K, l < S of |x[k][first_l] - x[k][second_l]|
 * with first = choice(R, S), second = choice(R, S) drawn once from r and
 * shared by all K texts (as the released calculate_multimodality).
 * x (K, R, D): R motions per text (30 in the protocol); S < R (10).
 * first/second (S) may be NULL.  Errors: K < 1, S < 1 or S >= R. */
int metrics_mmodality(double *out, const float *x, int K, int R, int D, int S, mola_rng *r, int *first,
                      int *second);

/* ---- protocol -------------------------------------------------------- */

/* mean and conf = 1.96 * std / sqrt(n) over values (n), std the population
 * standard deviation (np.std, ddof 0) — the released get_metric_statistics
 * with n = 20 repetitions.  n >= 1. */
void metrics_interval(double *mean, double *conf, const double *values, int n);

/* One repetition's figures. */
typedef struct {
    double fid;
    double r_precision[METRICS_TOP_K];
    double mm_dist;
    double diversity;
    double mmodality;
} metrics_set;

/* Field-wise metrics_interval over reps (n): mean (*mean) and half-width (*conf). */
void metrics_summarize(metrics_set *mean, metrics_set *conf, const metrics_set *reps, int n);

/* Every figure of one repetition, as `mola metrics` reports them.
 *   real, gen, text (N, D): matched rows; mm (K, R, D) or NULL (then K, R unused).
 *   gen_out:  fid (real vs gen), r_precision / mm_dist (text vs gen, batches of
 *             METRICS_BATCH), diversity (S_d = metrics_diversity_pairs(N)),
 *             mmodality (S_l = METRICS_MM_PAIRS; NAN without mm).
 *   real_out: r_precision / mm_dist (text vs real), diversity; fid and
 *             mmodality are NAN (not defined for the real rows).  May be NULL.
 * Draw order from r: Diversity pairs of gen, of real, then MModality pairs
 * (what tools/metrics_oracle.py replays).  *n_used (may be NULL) = rows in
 * complete batches.  Errors: N < METRICS_BATCH, R <= METRICS_MM_PAIRS, ... */
int metrics_compute(metrics_set *gen_out, metrics_set *real_out, int *n_used, const float *real, const float *gen,
                    const float *text, int N, int D, const float *mm, int K, int R, mola_rng *r);

/* ---- pose errors (the conventions of motion VAEs and pose estimation) ---- */

/* PA-MPJPE of one frame: the mean joint distance |s R (pred_j - c_pred) +
 * c_gt - gt_j| after the similarity transform (scale s > 0, rotation R,
 * translation) that maps pred onto gt best in least squares (Procrustes
 * alignment; solved in Horn's quaternion form, J. Opt. Soc. Am. A 4, 1987:
 * R from the top eigenvector of the 4x4 matrix of the cross-covariance, s =
 * its eigenvalue / sum |pred_j - c_pred|^2).  A proper rotation: a mirror
 * image is not aligned away.  pred, gt (J, 3); units of the input; J >= 1
 * (J < 3 or a degenerate pred gives the centred error). */
double metrics_pa_mpjpe_frame(const float *pred, const float *gt, int J);

#endif
