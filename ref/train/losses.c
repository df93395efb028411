/* losses.c — training losses and their gradients (see losses.h). */
#include "losses.h"

#include <math.h>

double loss_smooth_l1_masked(float *dpred, const float *pred, const float *gt, int rows, int C, int c0, int c1,
                             float weight)
{
    double sum = 0;
    double inv_n = 1.0 / ((double)rows * (c1 - c0));
    for (int r = 0; r < rows; r++) {
        const float *p = pred + (size_t)r * C, *g = gt + (size_t)r * C;
        float mask = g[C - 1];
        for (int c = c0; c < c1; c++) {
            float d = mask * p[c] - mask * g[c];
            float ad = fabsf(d);
            sum += ad < 1.0f ? 0.5 * d * d : ad - 0.5;
            if (dpred) {
                float gd = ad < 1.0f ? d : (d > 0 ? 1.0f : -1.0f);
                dpred[(size_t)r * C + c] += (float)(weight * inv_n) * gd * mask;
            }
        }
    }
    return sum * inv_n;
}

double loss_flag_bce(float *dpred, const float *pred, const float *gt, int rows, int C, float weight)
{
    double sum = 0;
    for (int r = 0; r < rows; r++) {
        float x = pred[(size_t)r * C + C - 1], y = gt[(size_t)r * C + C - 1];
        /* stable form: max(x, 0) - x y + log(1 + exp(-|x|)) */
        sum += (x > 0 ? x : 0) - x * y + log1p(exp(-fabs(x)));
        if (dpred) {
            double s = 1.0 / (1.0 + exp(-x));
            dpred[(size_t)r * C + C - 1] += (float)(weight * (s - y) / rows);
        }
    }
    return sum / rows;
}

double loss_kl(float *dmu, float *dlogvar, const float *mu, const float *logvar, size_t n, float weight)
{
    double sum = 0;
    for (size_t i = 0; i < n; i++) {
        double e = exp(logvar[i]);
        sum += 0.5 * ((double)mu[i] * mu[i] + e - 1.0 - logvar[i]);
        if (dmu) dmu[i] += (float)(weight * mu[i] / n);
        if (dlogvar) dlogvar[i] += (float)(weight * 0.5 * (e - 1.0) / n);
    }
    return sum / n;
}

double loss_mse(float *dpred, const float *pred, const float *target, size_t n, float weight)
{
    double sum = 0;
    for (size_t i = 0; i < n; i++) {
        double d = (double)pred[i] - target[i];
        sum += d * d;
        if (dpred) dpred[i] += (float)(weight * 2.0 * d / n);
    }
    return sum / n;
}

double loss_san(float *dfun, float *ddir, const float *fun, const float *dir, size_t n, int which, float weight)
{
    double sum = 0;
    float g = (float)(weight / n);
    for (size_t i = 0; i < n; i++) {
        float f = fun[i], d = dir[i];
        switch (which) {
        case SAN_REAL: /* hinge on fun, Wasserstein on dir */
            if (f - 1.0f < 0) {
                sum -= f - 1.0f;
                if (dfun) dfun[i] -= g;
            }
            sum -= d;
            if (ddir) ddir[i] -= g;
            break;
        case SAN_FAKE:
            if (-f - 1.0f < 0) {
                sum -= -f - 1.0f;
                if (dfun) dfun[i] += g;
            }
            sum += d;
            if (ddir) ddir[i] += g;
            break;
        default: /* generator */
            sum -= f + d;
            if (dfun) dfun[i] -= g;
            if (ddir) ddir[i] -= g;
        }
    }
    return sum / n;
}
