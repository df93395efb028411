/* optim.c — AdamW and learning-rate schedules (see optim.h). */
#include "optim.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "io/util.h"

int param_set_add(param_set *s, const char *name, float *value, int ndim, const int64_t *shape)
{
    if (param_set_find(s, name)) {
        mola_error("parameter %s registered twice", name);
        return -1;
    }
    if (s->n == s->cap) {
        int cap = s->cap ? 2 * s->cap : 64;
        param *np = realloc(s->p, (size_t)cap * sizeof *np);
        if (!np) {
            mola_error("out of memory");
            return -1;
        }
        s->p = np;
        s->cap = cap;
    }
    param *p = &s->p[s->n];
    memset(p, 0, sizeof *p);
    snprintf(p->name, sizeof p->name, "%s", name);
    p->ndim = ndim;
    p->n = 1;
    for (int i = 0; i < ndim && i < 4; i++) {
        p->shape[i] = shape[i];
        p->n *= (size_t)shape[i];
    }
    p->value = value;
    p->grad = mola_calloc(p->n, sizeof(float));
    p->m = mola_calloc(p->n, sizeof(float));
    p->v = mola_calloc(p->n, sizeof(float));
    if (!p->grad || !p->m || !p->v) {
        free(p->grad);
        free(p->m);
        free(p->v);
        return -1;
    }
    s->n++;
    return 0;
}

void param_set_free(param_set *s)
{
    for (int i = 0; i < s->n; i++) {
        free(s->p[i].grad);
        free(s->p[i].m);
        free(s->p[i].v);
    }
    free(s->p);
    memset(s, 0, sizeof *s);
}

void param_set_zero_grad(param_set *s)
{
    for (int i = 0; i < s->n; i++) memset(s->p[i].grad, 0, s->p[i].n * sizeof(float));
}

size_t param_set_count(const param_set *s)
{
    size_t n = 0;
    for (int i = 0; i < s->n; i++) n += s->p[i].n;
    return n;
}

param *param_set_find(param_set *s, const char *name)
{
    for (int i = 0; i < s->n; i++)
        if (!strcmp(s->p[i].name, name)) return &s->p[i];
    return NULL;
}

void adamw_init(adamw *o, double lr, double beta1, double beta2, double eps, double weight_decay)
{
    o->lr = lr;
    o->beta1 = beta1;
    o->beta2 = beta2;
    o->eps = eps;
    o->weight_decay = weight_decay;
    o->step = 0;
}

/* torch.optim.AdamW (single-tensor path), per element:
 *   p  *= 1 - lr * wd                      (decoupled weight decay)
 *   m   = b1 m + (1 - b1) g
 *   v   = b2 v + (1 - b2) g^2
 *   p  -= (lr / bc1) * m / (sqrt(v) / sqrt(bc2) + eps),  bc_i = 1 - b_i^step
 * State and parameters are float32; the scalar factors are computed in double
 * and rounded to float once, as torch does with Python floats. */
void adamw_step(adamw *o, param_set *s)
{
    o->step++;
    double bc1 = 1.0 - pow(o->beta1, (double)o->step);
    double bc2 = 1.0 - pow(o->beta2, (double)o->step);
    float decay = (float)(1.0 - o->lr * o->weight_decay);
    float b1 = (float)o->beta1, b2 = (float)o->beta2;
    float a1 = (float)(1.0 - o->beta1), a2 = (float)(1.0 - o->beta2); /* torch's alpha=1-beta */
    float step_size = (float)(o->lr / bc1);
    float bc2_sqrt = (float)sqrt(bc2);
    float eps = (float)o->eps;
    for (int i = 0; i < s->n; i++) {
        param *p = &s->p[i];
        for (size_t k = 0; k < p->n; k++) {
            float g = p->grad[k];
            float w = p->value[k];
            if (o->weight_decay != 0) w *= decay;
            float m = p->m[k] * b1 + a1 * g;
            float v = p->v[k] * b2 + a2 * (g * g);
            p->m[k] = m;
            p->v[k] = v;
            float denom = sqrtf(v) / bc2_sqrt + eps;
            p->value[k] = w - step_size * (m / denom);
        }
    }
}

double clip_grad_norm(param_set *s, double max_norm)
{
    double ss = 0;
    for (int i = 0; i < s->n; i++)
        for (size_t k = 0; k < s->p[i].n; k++) ss += (double)s->p[i].grad[k] * s->p[i].grad[k];
    double norm = sqrt(ss);
    if (max_norm > 0 && norm > max_norm) {
        float scale = (float)(max_norm / (norm + 1e-6));
        for (int i = 0; i < s->n; i++)
            for (size_t k = 0; k < s->p[i].n; k++) s->p[i].grad[k] *= scale;
    }
    return norm;
}

double lr_multistep(long it, double lr, long warmup, const long *milestones, int n_milestones,
                    double gamma)
{
    if (it < warmup) return lr * (double)(it + 1) / (double)(warmup + 1);
    for (int i = 0; i < n_milestones; i++)
        if (it >= milestones[i]) lr *= gamma;
    return lr;
}

double lr_cosine(long it, double lr, long warmup, long total, double start, double floor)
{
    if (it < warmup) return start + (lr - start) * (double)it / (double)warmup;
    if (it >= total) return floor;
    double x = (double)(it - warmup) / (double)(total - warmup > 0 ? total - warmup : 1);
    return floor + (lr - floor) * 0.5 * (1.0 + cos(M_PI * x));
}
