/* edit_main.c — editing on a device of cortexm/targets.tsv (qemu; cortexm/platform.h) or on
 * the host (cortexm/plat_host.c), from the model's flash arrays: the integer editing path of
 * fixed/ (fixed/edit_sample.c: Algorithm 1 of the paper with the release's quadratic step size,
 * fixed/edit.c: the control loss and its gradient through the decoder and recover_from_ric;
 * doc/editing.md, doc/fixed-point.md "Editing in integers").
 *
 * The model is the deployable .q8 image (mola_q8.c, cortexm/gen_data.sh); the controls, the
 * text embedding, seed, steps, guidance and edit scale come from edit_input.c
 * (cortexm/edit_data.sh: the release's zigzag path and one in-betweening control, each run
 * on the host with `mola edit --model M.q8 --raw-out`).  Per control the program does what
 * cli/cmd_edit.c edit_q8 does: the initial latent from mola_rng (seed), fxq_edit_sample,
 * the integer decoder, the first N frames' features in Q16, fxq_denormalize and
 * fxq_recover_from_ric, all in one static RAM pool, and prints
 *
 *   edit NAME checksum latent H motion H joints H all H
 *
 * the FNV-1a (32-bit) of the latent z_0 (Z, L) int32, the decoded motion (4L, C) int16 and
 * the joints (N, J, 3) int32 Q16, each value as its little-endian bytes: the checksum
 * tools/edit_input_to_c.py computes from the CLI's latent_q16.npy, motion_s16.npy and
 * joints_q16.npy.  Then its RAM and, on a device, its stack and instruction count.
 *
 * Exit status 0 when every run's checksum equals the host's.  C99. */
#include <stdint.h>
#include <string.h>

#include "edit_input.h"
#include "mola_q8.h"
#include "model.h"
#include "platform.h"

/* One static pool for everything the editing writes: 384 KiB, so that the pool and the
 * 72 KiB of stack the link reserves stay within the editing budget of 512 KiB of RAM. */
#ifndef EDIT_POOL_BYTES
#define EDIT_POOL_BYTES (384u * 1024u)
#endif
static uint64_t pool[EDIT_POOL_BYTES / 8] __attribute__((aligned(16))); /* the arena must be 16-aligned */

static size_t up16(size_t n) { return (n + 15u) / 16u * 16u; }

static uint32_t fnv_bytes(uint32_t h, uint32_t v, int nbytes)
{
    for (int b = 0; b < nbytes; b++) h = (h ^ ((v >> (8 * b)) & 0xffu)) * 16777619u;
    return h;
}

static const char *u64s(char *buf, uint64_t v) /* newlib-nano's printf has no long long */
{
    char t[24];
    int n = 0;
    do t[n++] = (char)('0' + (int)(v % 10u)), v /= 10u;
    while (v);
    for (int i = 0; i < n; i++) buf[i] = t[n - 1 - i];
    buf[n] = 0;
    return buf;
}

#if defined(__arm__) || defined(__riscv)
#define ON_DEVICE 1
/* Stack high-water mark, as cortexm/gen_main.c: paint below main's frame, find the deepest
 * overwritten word. */
#define STACK_PAINT (64u * 1024u)
#define PAINT 0x5AA5C33Cu
static uint32_t *paint_lo, *paint_hi;
static void __attribute__((noinline)) stack_paint(void)
{
    uint32_t here;
    paint_hi = (uint32_t *)(void *)((uintptr_t)&here & ~(uintptr_t)3) - 64;
    paint_lo = paint_hi - STACK_PAINT / 4;
    for (volatile uint32_t *w = paint_lo; w < paint_hi; w++) *w = PAINT;
}
static uint32_t stack_used(void)
{
    const uint32_t *w = paint_lo;
    while (w < paint_hi && *w == PAINT) w++;
    return (uint32_t)((uintptr_t)paint_hi - (uintptr_t)w);
}
#else
#define ON_DEVICE 0
#endif

/* The decoder's s16 output of channel ch in Q16: round(v * scale[ch] * 2^16), ties away from
 * zero — cli/cmd_edit.c out_q16, the boundary the CLI's joints go through. */
static int32_t out_q16(const fxq_model *q, int16_t v, int ch)
{
    const int64_t p = (int64_t)v * q->dec_out.scale_m[ch];
    const int sh = 15 - q->dec_out.scale_e[ch];
    if (sh <= 0) return (int32_t)(p * ((int64_t)1 << (sh < -30 ? 30 : -sh)));
    if (sh >= 63) return 0;
    const int64_t half = (int64_t)1 << (sh - 1), mag = (p < 0 ? -p : p);
    const int64_t r = (mag + half) >> sh;
    return (int32_t)(p < 0 ? -r : r);
}

/* The pool's layout for one run: [arena][latent (Z, L) int32][motion (4L, C) int16]
 * [joints (N, J, 3) int32]; after the decode the features (N, n_feats) int32 reuse the arena
 * (or follow the joints if it is too small): normalised, then de-normalised in place
 * (fxq_denormalize works element by element, fixed/motion.c). */
typedef struct {
    size_t arena, latent, motion, joints, feats, used;
} edit_layout;

static int layout_of(edit_layout *lo, const fxq_model *m, const edit_run *r)
{
    const mola_config *c = &m->cfg;
    const size_t ea = fxq_edit_arena_size(m, r->L, r->N), da = fxq_decode_arena_size(m, r->L);
    if (!ea || !da) return -1;
    lo->arena = up16(ea > da ? ea : da);
    lo->latent = up16((size_t)c->latent_dim * (size_t)r->L * sizeof(int32_t));
    lo->motion = up16((size_t)r->L * 4u * (size_t)mola_motion_channels(c) * sizeof(int16_t));
    lo->joints = up16((size_t)r->N * (size_t)r->J * 3u * sizeof(int32_t));
    lo->feats = up16((size_t)r->N * (size_t)c->n_feats * sizeof(int32_t));
    lo->used = lo->arena + lo->latent + lo->motion + lo->joints + (lo->feats > lo->arena ? lo->feats : 0);
    return 0;
}

/* One editing run; returns 0 when its checksum is the host's. */
static int edit_one(const fxq_model *m, const edit_run *r)
{
    char b1[24];
    const mola_config *c = &m->cfg;
    const int Z = c->latent_dim, C = mola_motion_channels(c), NF = c->n_feats, L = r->L, N = r->N, J = r->J;
    edit_layout lo;
    if (r->J != c->n_joints || mola_latent_frames(c, N) != L || layout_of(&lo, m, r)) {
        plat_printf("edit %s FAIL: the control (%d, %d, 3) does not fit the model\n", r->name, N, J);
        return 1;
    }
    plat_printf("edit %s RAM: arena %lu + latent %lu + motion %lu + joints %lu = %lu bytes (pool %lu)\n", r->name,
                (unsigned long)lo.arena, (unsigned long)lo.latent, (unsigned long)lo.motion, (unsigned long)lo.joints,
                (unsigned long)lo.used, (unsigned long)sizeof pool);
    if (lo.used > sizeof pool) {
        plat_printf("edit %s FAIL: needs %lu bytes of RAM, the pool has %lu\n", r->name, (unsigned long)lo.used,
                    (unsigned long)sizeof pool);
        return 1;
    }
    uint8_t *p = (uint8_t *)pool;
    void *arena = p;
    int32_t *latent = (int32_t *)(void *)(p + lo.arena);                          // (Z, L) Q16
    int16_t *motion = (int16_t *)(void *)(p + lo.arena + lo.latent);              // (4L, C) s16
    int32_t *joints = (int32_t *)(void *)(p + lo.arena + lo.latent + lo.motion);  // (N, J, 3) Q16
    uint8_t *fb = lo.feats > lo.arena ? (uint8_t *)joints + lo.joints : p;
    int32_t *fq = (int32_t *)(void *)fb;                                          // (N, NF) Q16
    mola_rng rng;
    mola_rng_seed(&rng, (uint64_t)edit_seed);
    for (int i = 0; i < Z * L; i++) latent[i] = mola_randn_q16(&rng); /* cli/cmd_edit.c: no --init-noise */
    const int timed = plat_counter_start() == 0;
#if ON_DEVICE
    stack_paint();
#endif
    const uint64_t t0 = plat_now();
    /* the release's quadratic rho_t (step mode 0), one repeat a step (repeats NULL) */
    if (fxq_edit_sample(m, latent, edit_text_q16, L, r->control, N, edit_steps, edit_cfg_q16, edit_scale_q16, 0, NULL,
                        &rng, arena, lo.arena) ||
        fxq_vae_decode(m, motion, latent, L, arena, lo.arena)) {
        plat_printf("edit %s FAIL: fxq_edit_sample / fxq_vae_decode rejected the sizes\n", r->name);
        return 1;
    }
    for (int t = 0; t < N; t++)
        for (int ch = 0; ch < NF; ch++) fq[t * NF + ch] = out_q16(m, motion[t * C + ch], ch);
    fxq_denormalize(fq, fq, m, N, NF);
    fxq_recover_from_ric(joints, fq, N, J, NF);
    const uint64_t n_edit = plat_instructions(t0);
#if ON_DEVICE
    plat_printf("edit %s stack: %lu bytes below main's frame during the editing (of %lu painted)\n", r->name,
                (unsigned long)stack_used(), (unsigned long)STACK_PAINT);
#endif
    uint32_t hl = 2166136261u, hm = 2166136261u, hj = 2166136261u, ha;
    for (int i = 0; i < Z * L; i++) hl = fnv_bytes(hl, (uint32_t)latent[i], 4);
    ha = hl;
    for (int i = 0; i < 4 * L * C; i++) {
        hm = fnv_bytes(hm, (uint32_t)(uint16_t)motion[i], 2);
        ha = fnv_bytes(ha, (uint32_t)(uint16_t)motion[i], 2);
    }
    for (int i = 0; i < N * J * 3; i++) {
        hj = fnv_bytes(hj, (uint32_t)joints[i], 4);
        ha = fnv_bytes(ha, (uint32_t)joints[i], 4);
    }
    plat_printf("edit %s checksum latent %08lx motion %08lx joints %08lx all %08lx\n", r->name, (unsigned long)hl,
                (unsigned long)hm, (unsigned long)hj, (unsigned long)ha);
    if (timed)
        plat_printf("edit %s instructions: editing %s (%d guided steps with the control gradient, decode, joints)\n",
                    r->name, u64s(b1, n_edit), edit_steps);
    else if (ON_DEVICE)
        plat_printf("edit %s instructions: the counter does not count here (under qemu: -icount shift=0)\n", r->name);
    const int same = r->host_checksum == ha;
    plat_printf("edit %s host checksum %08lx: %s\n", r->name, (unsigned long)r->host_checksum, same ? "same" : "DIFFERENT");
    return same ? 0 : 1;
}

int main(void)
{
    fxq_model m;
    const char *err = fxq_model_parse(&m, mola_q8_model, mola_q8_model_size);
    if (err) {
        plat_printf("edit FAIL: the flash image does not parse: %s\n", err);
        return 1;
    }
    if (!(m.parts & MOLA_PART_DENOISER) || edit_text_n != m.cfg.dit_dim) {
        plat_printf("edit FAIL: the model has no denoiser or the text embedding is not (%d)\n", m.cfg.dit_dim);
        return 1;
    }
    plat_printf("edit model: %lu bytes of flash (.q8 version %d); %d runs, seed %lu, %d DDIM steps, cfg_q16 %ld, "
                "edit scale_q16 %ld\n",
                (unsigned long)mola_q8_model_size, m.version, edit_n_runs, (unsigned long)edit_seed, edit_steps,
                (long)edit_cfg_q16, (long)edit_scale_q16);
    int rc = 0;
    for (int i = 0; i < edit_n_runs; i++) rc |= edit_one(&m, &edit_runs[i]);
    plat_printf("edit %s\n", rc ? "FAIL" : "ok");
    return rc;
}
