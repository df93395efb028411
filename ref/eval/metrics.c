/* metrics.c — R-Precision, MMDist, FID, Diversity, MModality (appendix D;
 * doc/model.md "Metrics").  See metrics.h for shapes and ranges. */
#include "metrics.h"

#include <cblas.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "io/util.h"

/* LAPACK (inside libopenblas), Fortran calling convention: every argument by
 * reference, plus the hidden lengths of the character arguments at the end
 * (gfortran ABI; harmless for an f2c build, which ignores them). */
extern void dsyevd_(const char *jobz, const char *uplo, const int *n, double *a, const int *lda, double *w,
                    double *work, const int *lwork, int *iwork, const int *liwork, int *info, size_t jobz_len,
                    size_t uplo_len);

/* ---- pose errors ------------------------------------------------------ */

/* Cyclic Jacobi on the symmetric 4x4 a (destroyed: eigenvalues end on the
 * diagonal); v's columns become the eigenvectors. */
static void jacobi4(double a[4][4], double v[4][4])
{
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) v[i][j] = i == j;
    for (int sweep = 0; sweep < 60; sweep++) {
        double off = 0, diag = 0;
        for (int p = 0; p < 4; p++) {
            diag += fabs(a[p][p]);
            for (int q = p + 1; q < 4; q++) off += fabs(a[p][q]);
        }
        if (off <= 1e-15 * (diag + 1e-300)) break;
        for (int p = 0; p < 4; p++)
            for (int q = p + 1; q < 4; q++) {
                if (fabs(a[p][q]) < 1e-300) continue;
                double th = (a[q][q] - a[p][p]) / (2 * a[p][q]);
                double t = (th >= 0 ? 1 : -1) / (fabs(th) + sqrt(th * th + 1)), c = 1 / sqrt(t * t + 1), s = t * c;
                for (int k = 0; k < 4; k++) { /* columns p, q */
                    double akp = a[k][p], akq = a[k][q];
                    a[k][p] = c * akp - s * akq, a[k][q] = s * akp + c * akq;
                }
                for (int k = 0; k < 4; k++) { /* rows p, q */
                    double apk = a[p][k], aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk, a[q][k] = s * apk + c * aqk;
                }
                for (int k = 0; k < 4; k++) {
                    double vkp = v[k][p], vkq = v[k][q];
                    v[k][p] = c * vkp - s * vkq, v[k][q] = s * vkp + c * vkq;
                }
            }
    }
}

double metrics_pa_mpjpe_frame(const float *pred, const float *gt, int J)
{
    double cp[3] = { 0, 0, 0 }, cg[3] = { 0, 0, 0 }, S[3][3] = { { 0 } }, var = 0;
    for (int j = 0; j < J; j++)
        for (int k = 0; k < 3; k++) cp[k] += pred[3 * j + k] / (double)J, cg[k] += gt[3 * j + k] / (double)J;
    for (int j = 0; j < J; j++) {
        double a[3], b[3];
        for (int k = 0; k < 3; k++) a[k] = pred[3 * j + k] - cp[k], b[k] = gt[3 * j + k] - cg[k];
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) S[r][c] += a[r] * b[c]; /* S_rc = sum a_r b_c */
        var += a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
    }
    double N[4][4] = {
        { S[0][0] + S[1][1] + S[2][2], S[1][2] - S[2][1], S[2][0] - S[0][2], S[0][1] - S[1][0] },
        { S[1][2] - S[2][1], S[0][0] - S[1][1] - S[2][2], S[0][1] + S[1][0], S[2][0] + S[0][2] },
        { S[2][0] - S[0][2], S[0][1] + S[1][0], -S[0][0] + S[1][1] - S[2][2], S[1][2] + S[2][1] },
        { S[0][1] - S[1][0], S[2][0] + S[0][2], S[1][2] + S[2][1], -S[0][0] - S[1][1] + S[2][2] },
    }, V[4][4];
    jacobi4(N, V);
    int best = 0;
    for (int i = 1; i < 4; i++)
        if (N[i][i] > N[best][best]) best = i;
    double w = V[0][best], x = V[1][best], y = V[2][best], z = V[3][best], n = sqrt(w * w + x * x + y * y + z * z);
    w /= n, x /= n, y /= n, z /= n;
    double R[3][3] = { { 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y) },
                       { 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x) },
                       { 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y) } };
    double s = var > 1e-30 && N[best][best] > 0 ? N[best][best] / var : 1;
    double err = 0;
    for (int j = 0; j < J; j++) {
        double a[3], d2 = 0;
        for (int k = 0; k < 3; k++) a[k] = pred[3 * j + k] - cp[k];
        for (int r = 0; r < 3; r++) {
            double e = s * (R[r][0] * a[0] + R[r][1] * a[1] + R[r][2] * a[2]) + cg[r] - gt[3 * j + r];
            d2 += e * e;
        }
        err += sqrt(d2);
    }
    return err / J;
}

/* ---- distances ------------------------------------------------------- */

void metrics_distance_matrix(double *dist, const float *a, const float *b, int N1, int N2, int D)
{
    // dist (N1, N2); a (N1, D); b (N2, D)
    for (int i = 0; i < N1; i++) {
        const float *ai = a + (size_t)i * D;
        double aa = 0;
        for (int k = 0; k < D; k++) aa += (double)ai[k] * ai[k];
        for (int j = 0; j < N2; j++) {
            const float *bj = b + (size_t)j * D;
            double bb = 0, ab = 0;
            for (int k = 0; k < D; k++) {
                bb += (double)bj[k] * bj[k];
                ab += (double)ai[k] * bj[k];
            }
            double r = aa + bb - 2.0 * ab;
            dist[(size_t)i * N2 + j] = r > 0 ? sqrt(r) : 0.0;
        }
    }
}

double metrics_distance(const float *a, const float *b, int D)
{
    double s = 0;
    for (int k = 0; k < D; k++) {
        double d = (double)a[k] - (double)b[k];
        s += d * d;
    }
    return sqrt(s);
}

/* ---- R-Precision and MMDist ------------------------------------------- */

int metrics_r_precision(double top[METRICS_TOP_K], double *mm_dist, int *n_used, const float *text,
                        const float *motion, int N, int D, int batch)
{
    if (batch < METRICS_TOP_K || D < 1) {
        mola_error("r_precision: bad sizes (batch %d, D %d)", batch, D);
        return -1;
    }
    if (N < batch) {
        mola_error("r_precision: %d rows, need at least one batch of %d", N, batch);
        return -1;
    }
    int nb = N / batch, used = nb * batch;
    double *dist = mola_malloc((size_t)batch * batch * sizeof(double)); // (batch, batch)
    if (!dist) return -1;
    long hits[METRICS_TOP_K] = { 0 };
    double trace = 0;
    for (int b = 0; b < nb; b++) {
        const float *tb = text + (size_t)b * batch * D;   // (batch, D)
        const float *mb = motion + (size_t)b * batch * D; // (batch, D)
        metrics_distance_matrix(dist, tb, mb, batch, batch, D);
        for (int i = 0; i < batch; i++) {
            const double *row = dist + (size_t)i * batch;
            double dii = row[i];
            trace += dii;
            /* rank of the true motion among the batch for text i (stable order) */
            int rank = 0;
            for (int j = 0; j < batch; j++)
                if (row[j] < dii || (row[j] == dii && j < i)) rank++;
            for (int k = 0; k < METRICS_TOP_K; k++)
                if (rank <= k) hits[k]++;
        }
    }
    free(dist);
    for (int k = 0; k < METRICS_TOP_K; k++) top[k] = (double)hits[k] / used;
    if (mm_dist) *mm_dist = trace / used;
    if (n_used) *n_used = used;
    return 0;
}

/* ---- FID ------------------------------------------------------------- */

int metrics_mean_cov(double *mu, double *cov, const float *x, int N, int D)
{
    // mu (D), cov (D, D), x (N, D)
    if (N < 2 || D < 1) {
        mola_error("covariance: need at least 2 rows (got %d) and 1 column", N);
        return -1;
    }
    double *xc = mola_malloc((size_t)N * D * sizeof(double)); // (N, D) centred rows
    if (!xc) return -1;
    for (int k = 0; k < D; k++) mu[k] = 0;
    for (int i = 0; i < N; i++)
        for (int k = 0; k < D; k++) mu[k] += x[(size_t)i * D + k];
    for (int k = 0; k < D; k++) mu[k] /= N;
    for (int i = 0; i < N; i++)
        for (int k = 0; k < D; k++) xc[(size_t)i * D + k] = x[(size_t)i * D + k] - mu[k];
    /* cov = xc^T xc / (N - 1)  (np.cov ddof 1) */
    cblas_dgemm(CblasRowMajor, CblasTrans, CblasNoTrans, D, D, N, 1.0 / (N - 1), xc, D, xc, D, 0.0, cov, D);
    /* exact symmetry (gemm may round the two triangles differently) */
    for (int i = 0; i < D; i++)
        for (int j = i + 1; j < D; j++) {
            double s = 0.5 * (cov[(size_t)i * D + j] + cov[(size_t)j * D + i]);
            cov[(size_t)i * D + j] = cov[(size_t)j * D + i] = s;
        }
    free(xc);
    return 0;
}

/* Eigen-decomposition of the symmetric a (D, D) in place: eigenvalues to w
 * (D, ascending); with vectors, a's rows become the eigenvectors (the
 * column-major result read row-major: a[i*D + k] is component k of vector i). */
static int sym_eig(double *a, double *w, int D, int vectors)
{
    const char jobz = vectors ? 'V' : 'N', uplo = 'L';
    int lwork = -1, liwork = -1, info = 0, iwq = 0;
    double wq = 0;
    dsyevd_(&jobz, &uplo, &D, a, &D, w, &wq, &lwork, &iwq, &liwork, &info, 1, 1);
    if (info != 0) {
        mola_error("dsyevd workspace query failed (info %d)", info);
        return -1;
    }
    lwork = (int)wq + 1;
    liwork = iwq > 0 ? iwq : 1;
    double *work = mola_malloc((size_t)lwork * sizeof(double));
    int *iwork = mola_malloc((size_t)liwork * sizeof(int));
    if (!work || !iwork) {
        free(work);
        free(iwork);
        return -1;
    }
    dsyevd_(&jobz, &uplo, &D, a, &D, w, work, &lwork, iwork, &liwork, &info, 1, 1);
    free(work);
    free(iwork);
    if (info != 0) {
        mola_error("dsyevd failed (info %d)", info);
        return -1;
    }
    return 0;
}

int metrics_trace_sqrt_psd(double *out, const double *A, int D)
{
    double *a = mola_malloc((size_t)D * D * sizeof(double)); // (D, D)
    double *w = mola_malloc((size_t)D * sizeof(double));     // (D)
    int rc = -1;
    if (!a || !w) goto done;
    for (int i = 0; i < D; i++)
        for (int j = 0; j < D; j++) a[(size_t)i * D + j] = 0.5 * (A[(size_t)i * D + j] + A[(size_t)j * D + i]);
    if (sym_eig(a, w, D, 0) != 0) goto done;
    double s = 0;
    for (int i = 0; i < D; i++) s += w[i] > 0 ? sqrt(w[i]) : 0.0;
    *out = s;
    rc = 0;
done:
    free(a);
    free(w);
    return rc;
}

int metrics_trace_sqrt_product(double *out, const double *S1, const double *S2, int D)
{
    double *v = mola_malloc((size_t)D * D * sizeof(double));  // (D, D) eigenvectors of S1, one per row
    double *l = mola_malloc((size_t)D * sizeof(double));      // (D) eigenvalues of S1
    double *t = mola_malloc((size_t)D * D * sizeof(double));  // (D, D) scratch
    double *m = mola_malloc((size_t)D * D * sizeof(double));  // (D, D) W^T S2 W
    int rc = -1;
    if (!v || !l || !t || !m) goto done;
    for (int i = 0; i < D; i++)
        for (int j = 0; j < D; j++) v[(size_t)i * D + j] = 0.5 * (S1[(size_t)i * D + j] + S1[(size_t)j * D + i]);
    if (sym_eig(v, l, D, 1) != 0) goto done;
    /* Row i of v is eigenvector i; W^T = diag(sqrt l) V^T has rows sqrt(l_i) v_i. */
    for (int i = 0; i < D; i++) {
        double s = l[i] > 0 ? sqrt(l[i]) : 0.0;
        for (int k = 0; k < D; k++) v[(size_t)i * D + k] *= s;
    }
    // t (D, D) = W^T S2 ; m (D, D) = t W = W^T S2 W
    cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, D, D, D, 1.0, v, D, S2, D, 0.0, t, D);
    cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasTrans, D, D, D, 1.0, t, D, v, D, 0.0, m, D);
    rc = metrics_trace_sqrt_psd(out, m, D);
done:
    free(v);
    free(l);
    free(t);
    free(m);
    return rc;
}

int metrics_fid_stats(double *fid, const double *mu1, const double *S1, const double *mu2, const double *S2,
                      int D)
{
    double tr_sqrt;
    if (metrics_trace_sqrt_product(&tr_sqrt, S1, S2, D) != 0) return -1;
    double diff = 0, tr = 0;
    for (int k = 0; k < D; k++) {
        double d = mu1[k] - mu2[k];
        diff += d * d;
        tr += S1[(size_t)k * D + k] + S2[(size_t)k * D + k];
    }
    *fid = diff + tr - 2.0 * tr_sqrt;
    return 0;
}

int metrics_fid(double *fid, const float *x1, int N1, const float *x2, int N2, int D)
{
    if (D < 1) {
        mola_error("fid: bad feature width %d", D);
        return -1;
    }
    double *mu1 = mola_malloc((size_t)D * sizeof(double));
    double *mu2 = mola_malloc((size_t)D * sizeof(double));
    double *S1 = mola_malloc((size_t)D * D * sizeof(double));
    double *S2 = mola_malloc((size_t)D * D * sizeof(double));
    int rc = -1;
    if (!mu1 || !mu2 || !S1 || !S2) goto done;
    if (metrics_mean_cov(mu1, S1, x1, N1, D) != 0) goto done;
    if (metrics_mean_cov(mu2, S2, x2, N2, D) != 0) goto done;
    rc = metrics_fid_stats(fid, mu1, S1, mu2, S2, D);
done:
    free(mu1);
    free(mu2);
    free(S1);
    free(S2);
    return rc;
}

/* ---- random pairs ----------------------------------------------------- */

uint32_t metrics_rand_below(mola_rng *r, uint32_t m) { return (uint32_t)(mola_rng_next(r) % m); }

void metrics_choice(int *idx, int *scratch, int n, int k, mola_rng *r)
{
    for (int i = 0; i < n; i++) scratch[i] = i;
    for (int i = 0; i < k; i++) {
        int j = i + (int)metrics_rand_below(r, (uint32_t)(n - i));
        int t = scratch[i];
        scratch[i] = scratch[j];
        scratch[j] = t;
        idx[i] = scratch[i];
    }
}

int metrics_diversity_pairs(int N)
{
    if (N > 300) return 300;
    if (N > 100) return 100;
    return N >= 2 ? N - 1 : 0;
}

int metrics_diversity(double *out, const float *x, int N, int D, int S, mola_rng *r, int *first, int *second)
{
    if (N < 1 || D < 1 || S < 1 || S > N) {
        mola_error("diversity: %d pairs out of range for %d rows", S, N);
        return -1;
    }
    int *a = mola_malloc((size_t)S * sizeof(int));
    int *b = mola_malloc((size_t)S * sizeof(int));
    int *scratch = mola_malloc((size_t)N * sizeof(int));
    if (!a || !b || !scratch) {
        free(a);
        free(b);
        free(scratch);
        return -1;
    }
    metrics_choice(a, scratch, N, S, r);
    metrics_choice(b, scratch, N, S, r);
    double s = 0;
    for (int i = 0; i < S; i++) s += metrics_distance(x + (size_t)a[i] * D, x + (size_t)b[i] * D, D);
    *out = s / S;
    if (first) memcpy(first, a, (size_t)S * sizeof(int));
    if (second) memcpy(second, b, (size_t)S * sizeof(int));
    free(a);
    free(b);
    free(scratch);
    return 0;
}

int metrics_mmodality(double *out, const float *x, int K, int R, int D, int S, mola_rng *r, int *first,
                      int *second)
{
    if (K < 1 || D < 1 || S < 1 || S >= R) {
        mola_error("mmodality: %d pairs need more than %d motions per text (got %d), K %d", S, S, R, K);
        return -1;
    }
    int *a = mola_malloc((size_t)S * sizeof(int));
    int *b = mola_malloc((size_t)S * sizeof(int));
    int *scratch = mola_malloc((size_t)R * sizeof(int));
    if (!a || !b || !scratch) {
        free(a);
        free(b);
        free(scratch);
        return -1;
    }
    metrics_choice(a, scratch, R, S, r);
    metrics_choice(b, scratch, R, S, r);
    double s = 0;
    for (int k = 0; k < K; k++) {
        const float *xk = x + (size_t)k * R * D; // (R, D) motions of text k
        for (int l = 0; l < S; l++) s += metrics_distance(xk + (size_t)a[l] * D, xk + (size_t)b[l] * D, D);
    }
    *out = s / ((double)K * S);
    if (first) memcpy(first, a, (size_t)S * sizeof(int));
    if (second) memcpy(second, b, (size_t)S * sizeof(int));
    free(a);
    free(b);
    free(scratch);
    return 0;
}

/* ---- protocol -------------------------------------------------------- */

void metrics_interval(double *mean, double *conf, const double *values, int n)
{
    double m = 0, v = 0;
    for (int i = 0; i < n; i++) m += values[i];
    m /= n;
    for (int i = 0; i < n; i++) v += (values[i] - m) * (values[i] - m);
    v /= n; /* population variance (np.std ddof 0) */
    *mean = m;
    *conf = 1.96 * sqrt(v) / sqrt((double)n);
}

void metrics_summarize(metrics_set *mean, metrics_set *conf, const metrics_set *reps, int n)
{
    double *vals = mola_malloc((size_t)(n > 0 ? n : 1) * sizeof(double)); // (n) one field over the repetitions
#define SUMMARIZE(field)                                                                           \
    do {                                                                                           \
        if (!vals) {                                                                               \
            mean->field = conf->field = NAN;                                                       \
            break;                                                                                 \
        }                                                                                          \
        for (int i = 0; i < n; i++) vals[i] = reps[i].field;                                       \
        metrics_interval(&mean->field, &conf->field, vals, n);                                     \
    } while (0)
    SUMMARIZE(fid);
    for (int k = 0; k < METRICS_TOP_K; k++) SUMMARIZE(r_precision[k]);
    SUMMARIZE(mm_dist);
    SUMMARIZE(diversity);
    SUMMARIZE(mmodality);
#undef SUMMARIZE
    free(vals);
}

int metrics_compute(metrics_set *gen_out, metrics_set *real_out, int *n_used, const float *real, const float *gen,
                    const float *text, int N, int D, const float *mm, int K, int R, mola_rng *r)
{
    metrics_set g = { 0 }, rr = { 0 };
    if (metrics_r_precision(g.r_precision, &g.mm_dist, n_used, text, gen, N, D, METRICS_BATCH) ||
        metrics_r_precision(rr.r_precision, &rr.mm_dist, NULL, text, real, N, D, METRICS_BATCH) ||
        metrics_fid(&g.fid, real, N, gen, N, D))
        return -1;
    int S = metrics_diversity_pairs(N);
    if (metrics_diversity(&g.diversity, gen, N, D, S, r, NULL, NULL) ||
        metrics_diversity(&rr.diversity, real, N, D, S, r, NULL, NULL))
        return -1;
    g.mmodality = NAN;
    if (mm && metrics_mmodality(&g.mmodality, mm, K, R, D, METRICS_MM_PAIRS, r, NULL, NULL)) return -1;
    rr.fid = rr.mmodality = NAN;
    *gen_out = g;
    if (real_out) *real_out = rr;
    return 0;
}
