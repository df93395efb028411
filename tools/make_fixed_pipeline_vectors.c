/* make_fixed_pipeline_vectors.c — the pipeline-stage vectors of the integer engine
 * (fixed engine): vectors/fixed/<group>/ with its STAGES.tsv, turned into
 * `fixed.<group>.<id>` manifest rows (rule exact) by tools/make_manifest.py and run by
 * `mola conform --engine fixed` (conform/conform.c, the fixed stages).
 *
 *   make_fixed_pipeline_vectors MODEL.q8 MODEL_REF TEXT_EMB.npy OUT_DIR MODEL_NAME L
 *
 * MODEL_REF is how STAGES.tsv names the model (a vectors-root path "/fixed/dit/small.q8"),
 * TEXT_EMB a float32 (D) text embedding (rounded to Q16 as the CLI's boundary does:
 * floor(x 2^16 + 0.5)), L the latent frames of the vectors.  Every other input is drawn
 * from the shared integer generator (arch mola_rng) with a fixed seed per vector, and every
 * output is computed by fixed/ itself — "fixed vectors from the integer reference": the
 * vectors pin the integers of this engine so any port (compiler, chip, faster kernel)
 * proves it computes the same ones.  Stages (doc/vectors.md "Fixed-point pipeline stages"):
 *   decode            latent (Z, L) int32 Q16                   -> motion (4L, C) int16
 *   encode            motion (4L, C) int16 (input scale)        -> mu, logvar (Z, L) int32 Q16
 *   denoise           zt (Z, L) Q16, text (D) Q16, t [, s Q16]  -> eps (Z, L) Q16 (no s: one pass)
 *   ddim_step         zt, text, steps=1, s                      -> latent: one guided DDIM step
 *                                                                  (t 999 -> alpha_bar_0, fxq_sample)
 *   sample            zt, text, steps, s                        -> latent z_0
 *   generate          text, steps, s, seed, L                   -> latent, motion (fxq_generate)
 *   recover_from_ric  feats (T, F) Q16 de-normalised, j          -> joints (T, J, 3) Q16 metres
 *   edit_grad         z0 (Z, L) Q16, control (N, J, 3) Q16      -> grad (Z, L) Q16, loss (1) int64 Q16
 *   edit_sample       zt, text, control, steps, s, scale, mode, r, seed -> latent: guided editing steps
 *                                                                  with time travel (fxq_edit_sample)
 * Deterministic: the same files on every run and machine. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "infer/model.h"
#include "../quant/quantize.h"
#include "io/util.h"

static const char *dir;
static FILE *stages;
static char model_ref[512], model_name[64];

static void path_of(char *p, size_t n, const char *file) { snprintf(p, n, "%s/%s", dir, file); }

static void put(const char *file, npy_dtype t, const void *data, int ndim, const int64_t *shape)
{
    char p[1024];
    path_of(p, sizeof p, file);
    if (npy_write(p, t, data, ndim, shape)) {
        fprintf(stderr, "%s\n", mola_last_error());
        exit(2);
    }
}

static void row(const char *id, const char *stage, const char *params, const char *ins, const char *outs)
{
    fprintf(stages, "%s\t%s\t%s\tdouble-rounding-v1\t%s\t%s\t%s\n", id, stage, model_name, params, ins, outs);
}

static void randn(int32_t *x, size_t n, uint64_t seed, int shift)
{
    mola_rng r;
    mola_rng_seed(&r, seed);
    for (size_t i = 0; i < n; i++) x[i] = mola_randn_q16(&r) >> shift;
}

static void *xalloc(size_t n)
{
    void *p = aligned_alloc(16, (n + 15) / 16 * 16 + 16);
    if (!p) exit(2);
    memset(p, 0, (n + 15) / 16 * 16 + 16);
    return p;
}

int main(int argc, char **argv)
{
    if (argc != 7) {
        fprintf(stderr, "usage: make_fixed_pipeline_vectors MODEL.q8 MODEL_REF TEXT_EMB.npy OUT_DIR MODEL_NAME L\n");
        return 2;
    }
    fxq_model m;
    uint8_t *buf;
    if (mola_q8_load(argv[1], &m, &buf)) {
        fprintf(stderr, "%s\n", mola_last_error());
        return 2;
    }
    snprintf(model_ref, sizeof model_ref, "%s", argv[2]);
    dir = argv[4];
    snprintf(model_name, sizeof model_name, "%s", argv[5]);
    const int L = atoi(argv[6]);
    const mola_config *c = &m.cfg;
    const int Z = c->latent_dim, D = c->dit_dim, C = mola_motion_channels(c), T = 4 * L, J = c->n_joints,
              F = c->n_feats;
    tensor te;
    if (npy_read_f32(argv[3], &te, 1, 1) || te.size != D) {
        fprintf(stderr, "%s: want a float32 (%d) text embedding\n", argv[3], D);
        return 2;
    }
    int32_t *text = xalloc(sizeof(int32_t) * D);
    for (int i = 0; i < D; i++) text[i] = (int32_t)floor((double)((float *)te.data)[i] * 65536.0 + 0.5);
    tensor_free(&te);
    char p[1024];
    path_of(p, sizeof p, "STAGES.tsv.tmp");
    stages = fopen(p, "w");
    if (!stages) return 2;
    fprintf(stages, "# written by tools/make_fixed_pipeline_vectors.sh (tools/make_fixed_pipeline_vectors.c); "
                    "model %s\n# id\tstage\tmodel\trounding\tparams\tinputs\toutputs\n", model_ref);
    const size_t nz = (size_t)Z * L;
    const int64_t zs[2] = { Z, L }, ms[2] = { T, C }, ds[1] = { D }, one[1] = { 1 };
    put("text.npy", NPY_I32, text, 1, ds);
    char ins[1400], outs[600], par[200];

    /* decode: latent N(0, I) */
    int32_t *lat = xalloc(sizeof(int32_t) * nz);
    int16_t *mot = xalloc(sizeof(int16_t) * (size_t)T * C);
    size_t asz = fxq_generate_arena_size(&m, L);
    size_t e = fxq_encode_arena_size(&m, T), g = fxq_edit_arena_size(&m, L, T);
    if (e > asz) asz = e;
    if (g > asz) asz = g;
    void *arena = xalloc(asz);
    randn(lat, nz, 101, 0);
    if (fxq_vae_decode(&m, mot, lat, L, arena, asz)) return 3;
    put("decode_latent.npy", NPY_I32, lat, 2, zs);
    put("decode_motion.npy", NPY_I16, mot, 2, ms);
    snprintf(ins, sizeof ins, "model=%s,latent=decode_latent.npy", model_ref);
    row("decode", "decode", "-", ins, "motion=decode_motion.npy");

    /* encode: a motion in the encoder's input scale, N(0, 1) features at ~1/6 of full scale */
    {
        int32_t *r = xalloc(sizeof(int32_t) * (size_t)T * C);
        randn(r, (size_t)T * C, 102, 0);
        for (size_t i = 0; i < (size_t)T * C; i++) {
            int32_t v = r[i] / 12;
            mot[i] = (int16_t)(v > 32767 ? 32767 : v < -32767 ? -32767 : v);
        }
        free(r);
        int32_t *mu = xalloc(sizeof(int32_t) * nz), *lv = xalloc(sizeof(int32_t) * nz);
        if (fxq_vae_encode(&m, mu, lv, mot, T, arena, asz)) return 3;
        put("encode_motion.npy", NPY_I16, mot, 2, ms);
        put("encode_mu.npy", NPY_I32, mu, 2, zs);
        put("encode_logvar.npy", NPY_I32, lv, 2, zs);
        snprintf(ins, sizeof ins, "model=%s,motion=encode_motion.npy", model_ref);
        row("encode", "encode", "-", ins, "mu=encode_mu.npy,logvar=encode_logvar.npy");
        free(mu), free(lv);
    }

    /* one denoiser call without (t 999, t 57) and with CFG (t 57, s 11) */
    int32_t *zt = xalloc(sizeof(int32_t) * nz), *eps = xalloc(sizeof(int32_t) * nz);
    randn(zt, nz, 103, 0);
    put("zt.npy", NPY_I32, zt, 2, zs);
    const int tt[2] = { 999, 57 };
    for (int k = 0; k < 2; k++) {
        if (fxq_dit_forward(&m, eps, zt, tt[k], text, L, arena, asz)) return 3;
        char f[64], id[64];
        snprintf(f, sizeof f, "denoise_t%d.npy", tt[k]);
        snprintf(id, sizeof id, "denoise_t%d", tt[k]);
        put(f, NPY_I32, eps, 2, zs);
        snprintf(ins, sizeof ins, "model=%s,zt=zt.npy,text=text.npy", model_ref);
        snprintf(par, sizeof par, "t=%d", tt[k]);
        snprintf(outs, sizeof outs, "eps=%s", f);
        row(id, "denoise", par, ins, outs);
    }
    if (fxq_dit_forward(&m, eps, zt, 57, NULL, L, arena, asz)) return 3;
    put("denoise_uncond_t57.npy", NPY_I32, eps, 2, zs);
    snprintf(ins, sizeof ins, "model=%s,zt=zt.npy", model_ref);
    row("denoise_uncond_t57", "denoise", "t=57", ins, "eps=denoise_uncond_t57.npy");
    const int32_t s11 = 11 * 65536;
    if (fxq_dit_guided(&m, eps, zt, 57, text, s11, L, arena, asz)) return 3;
    put("denoise_cfg_t57.npy", NPY_I32, eps, 2, zs);
    snprintf(ins, sizeof ins, "model=%s,zt=zt.npy,text=text.npy", model_ref);
    snprintf(par, sizeof par, "t=57,s=%ld", (long)s11);
    row("denoise_cfg_t57", "denoise", par, ins, "eps=denoise_cfg_t57.npy");

    /* one guided DDIM step (steps 1: t 999 -> alpha_bar_0) and a 5-step guided sampler */
    const int nsteps[2] = { 1, 5 };
    for (int k = 0; k < 2; k++) {
        memcpy(lat, zt, sizeof(int32_t) * nz);
        if (fxq_sample(&m, lat, text, L, nsteps[k], s11, arena, asz)) return 3;
        char f[64];
        snprintf(f, sizeof f, k ? "sample5_latent.npy" : "ddim_step_latent.npy");
        put(f, NPY_I32, lat, 2, zs);
        snprintf(par, sizeof par, "steps=%d,s=%ld", nsteps[k], (long)s11);
        snprintf(outs, sizeof outs, "latent=%s", f);
        row(k ? "sample5" : "ddim_step", k ? "sample" : "ddim_step", par, ins, outs);
    }

    /* a full (short) generation: seed 7, 5 guided steps, decode */
    if (fxq_generate(&m, mot, lat, text, L, 5, s11, 7, NULL, arena, asz)) return 3;
    put("generate_latent.npy", NPY_I32, lat, 2, zs);
    put("generate_motion.npy", NPY_I16, mot, 2, ms);
    snprintf(ins, sizeof ins, "model=%s,text=text.npy", model_ref);
    snprintf(par, sizeof par, "steps=5,s=%ld,seed=7,L=%d", (long)s11, L);
    row("generate", "generate", par, ins, "latent=generate_latent.npy,motion=generate_motion.npy");

    /* recover_from_ric on de-normalised features: the generation's motion through the
     * model's statistics (its output scales applied in integers: q * S in Q16) */
    {
        int32_t *norm = xalloc(sizeof(int32_t) * (size_t)T * F), *feats = xalloc(sizeof(int32_t) * (size_t)T * F);
        int32_t *joints = xalloc(sizeof(int32_t) * (size_t)T * J * 3);
        for (int t = 0; t < T; t++)
            for (int ch = 0; ch < F; ch++) {
                const double v = mot[(size_t)t * C + ch] * mola_q8_scale(m.dec_out.scale_m[ch], m.dec_out.scale_e[ch]);
                norm[(size_t)t * F + ch] = (int32_t)floor(v * 65536.0 + 0.5);
            }
        fxq_denormalize(feats, norm, &m, T, F);
        fxq_recover_from_ric(joints, feats, T, J, F);
        const int64_t fs[2] = { T, F }, js[3] = { T, J, 3 };
        put("ric_feats.npy", NPY_I32, feats, 2, fs);
        put("ric_joints.npy", NPY_I32, joints, 3, js);
        snprintf(par, sizeof par, "j=%d", J);
        row("recover_from_ric", "recover_from_ric", par, "feats=ric_feats.npy", "joints=ric_joints.npy");

        /* one editing step's loss and gradient at the generated z_0: the root joint pinned to
         * its own position + 10 cm in x for the first 8 frames, a wrist at frame T/2 */
        const int N = T;
        int32_t *ctl = xalloc(sizeof(int32_t) * (size_t)N * J * 3), *grad = xalloc(sizeof(int32_t) * nz);
        for (int t = 0; t < 8; t++)
            for (int k = 0; k < 3; k++) {
                int32_t v = joints[((size_t)t * J) * 3 + k] + (k == 0 ? 6554 : 0);
                ctl[((size_t)t * J) * 3 + k] = v ? v : 1;
            }
        for (int k = 0; k < 3; k++) {
            const int32_t v = joints[((size_t)(T / 2) * J + 20) * 3 + k] + 3277;
            ctl[((size_t)(T / 2) * J + 20) * 3 + k] = v ? v : 1;
        }
        int64_t loss = 0;
        if (fxq_edit_loss_grad(&m, grad, &loss, lat, ctl, L, N, arena, asz)) return 3;
        const int64_t cs[3] = { N, J, 3 };
        put("edit_z0.npy", NPY_I32, lat, 2, zs);
        put("edit_control.npy", NPY_I32, ctl, 3, cs);
        put("edit_grad.npy", NPY_I32, grad, 2, zs);
        put("edit_loss.npy", NPY_I64, &loss, 1, one);
        snprintf(ins, sizeof ins, "model=%s,z0=edit_z0.npy,control=edit_control.npy", model_ref);
        row("edit_grad", "edit_grad", "-", ins, "grad=edit_grad.npy,loss=edit_loss.npy");

        /* two guided editing steps with time travel (r = 2) from zt: Algorithm 1 in integers,
         * edit scale 0.6 (the release's) in Q16, quadratic step size, noise seed 11 */
        const int steps = 2, r = 2, rep[2] = { 2, 2 };
        const int32_t scale = 39322; /* round(0.6 * 2^16) */
        mola_rng rng;
        mola_rng_seed(&rng, 11);
        memcpy(lat, zt, sizeof(int32_t) * nz);
        if (fxq_edit_sample(&m, lat, text, L, ctl, N, steps, s11, scale, 0, rep, &rng, arena, asz)) return 3;
        put("edit_sample_latent.npy", NPY_I32, lat, 2, zs);
        snprintf(ins, sizeof ins, "model=%s,zt=zt.npy,text=text.npy,control=edit_control.npy", model_ref);
        snprintf(par, sizeof par, "steps=%d,s=%ld,scale=%ld,mode=0,r=%d,seed=11", steps, (long)s11, (long)scale, r);
        row("edit_sample", "edit_sample", par, ins, "latent=edit_sample_latent.npy");
        free(norm), free(feats), free(joints), free(ctl), free(grad);
    }
    fclose(stages);
    char q[1024];
    path_of(q, sizeof q, "STAGES.tsv");
    if (rename(p, q)) return 2;
    free(lat), free(mot), free(arena), free(zt), free(eps), free(text), free(buf);
    return 0;
}
