/* optim.h — AdamW and the learning-rate schedules of both training stages.
 *
 * doc/model.md "Released run": stage 1 uses AdamW (betas 0.9, 0.99, weight decay 0),
 * 10 warm-up iterations with a linear ramp, then MultiStepLR (gamma 0.1 at
 * 10 000); stage 2 uses AdamW with a cosine schedule after a warm-up that
 * starts at 1e-8, with a floor of 1e-6.
 *
 * A training run registers its tensors once in a param_set (value, gradient
 * and the two Adam moments per tensor, all float32 of n elements); the
 * set is what a checkpoint saves and restores (ref/train/checkpoint.h).
 */
#ifndef MOLA_OPTIM_H
#define MOLA_OPTIM_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    char name[112];  /* the official state-dict name, e.g. "vae.encoder.model.0.weight" */
    float *value;    /* (n) the parameter, owned by the model */
    float *grad;     /* (n) accumulated gradient, owned by the set */
    float *m, *v;    /* (n) Adam first and second moments, owned by the set */
    size_t n;
    int ndim;
    int64_t shape[4];
} param;

typedef struct {
    param *p;
    int n, cap;
} param_set;

/* Add a tensor (value owned by the caller; grad, m, v allocated zeroed).
 * Returns 0, or -1 on allocation failure or a duplicate name. */
int param_set_add(param_set *s, const char *name, float *value, int ndim, const int64_t *shape);
void param_set_free(param_set *s);
void param_set_zero_grad(param_set *s);
size_t param_set_count(const param_set *s); /* total elements */
param *param_set_find(param_set *s, const char *name);

typedef struct {
    double lr;            /* current learning rate, set by a schedule */
    double beta1, beta2;  /* 0.9, 0.99 */
    double eps;           /* 1e-8 (torch's default) */
    double weight_decay;  /* decoupled (AdamW), 0 in the released stage 1 */
    long step;            /* completed updates; bias corrections use step + 1 */
} adamw;

void adamw_init(adamw *o, double lr, double beta1, double beta2, double eps, double weight_decay);
/* One AdamW update of every tensor of s from its grad (torch.optim.AdamW's
 * arithmetic, float32 state; see optim.c). Increments o->step. */
void adamw_step(adamw *o, param_set *s);
/* Scale all gradients so their global L2 norm is at most max_norm (<= 0: no
 * clipping); returns the norm before clipping. */
double clip_grad_norm(param_set *s, double max_norm);

/* Stage 1: linear ramp lr*(it+1)/(warmup+1) for it < warmup, then
 * lr * gamma^(number of milestones <= it). */
double lr_multistep(long it, double lr, long warmup, const long *milestones, int n_milestones,
                    double gamma);
/* Stage 2: linear from `start` to lr over `warmup` iterations, then cosine
 * from lr down to `floor` at iteration `total`. */
double lr_cosine(long it, double lr, long warmup, long total, double start, double floor);

#endif
