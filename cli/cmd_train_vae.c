/* cmd_train_vae.c — `mola train-vae`: stage-1 training of the VAE with the SAN
 * discriminator (issue 4, items 3 and 6; ref/train_vae.h).
 *
 *   mola train-vae --data DIR --config C --out M.safetensors [--iters N]
 *       [--batch B] [--window W] [--lr LR] [--seed S] [--checkpoint-every N]
 *       [--resume] [--gan-weight W] [--kl-weight W] [--vel-weight W]
 *       [--warmup N] [--milestone N] [--split NAME] [--max-clips N]
 *       [--threads N] [--log F.tsv]
 *
 * Writes M.safetensors (vae.* and discriminator.*, the config, mean/std) at
 * the end and M.safetensors.ckpt every --checkpoint-every iterations, at the
 * end and on Ctrl-C (then exits 0); --resume continues from the checkpoint
 * to the same numbers as an uninterrupted run.
 */
#include <cblas.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

#include "../ref/train_vae.h"
#include "../ref/util.h"
#include "cli.h"

/* OpenBLAS picks its kernels once, when the library loads, and this Debian
 * build files AMD Zen 4 (AVX-512) under its AVX2 "Haswell" kernels.  Its
 * AVX-512 "SkylakeX" sgemm is about twice as fast here (bench/train_bench.py,
 * doc/training.md), and the choice can only be made through the
 * environment before the library loads: so on an AVX-512 machine where
 * OpenBLAS chose Haswell/Zen, set OPENBLAS_CORETYPE=SkylakeX and re-run the
 * same command line once.  OPENBLAS_CORETYPE set by the user (or
 * MOLA_KEEP_BLAS=1) keeps whatever it says.  Results stay deterministic for
 * a given kernel set. */
static void prefer_avx512_blas(void)
{
#if defined(__x86_64__) && defined(__linux__) && defined(__GNUC__)
    if (getenv("OPENBLAS_CORETYPE") || getenv("MOLA_KEEP_BLAS")) return;
    const char *core = openblas_get_corename();
    if (!core || (strcasecmp(core, "Haswell") != 0 && strcasecmp(core, "Zen") != 0)) return;
    __builtin_cpu_init();
    if (!(__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
          __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl")))
        return;
    FILE *f = fopen("/proc/self/cmdline", "rb");
    if (!f) return;
    static char buf[65536];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    if (n == 0 || n >= sizeof buf - 1) return;
    buf[n] = 0;
    static char *args[1024];
    int k = 0;
    for (size_t i = 0; i < n && k < 1023; i += strlen(buf + i) + 1) args[k++] = buf + i;
    args[k] = NULL;
    if (setenv("OPENBLAS_CORETYPE", "SkylakeX", 1) != 0) return;
    fflush(NULL);
    execv("/proc/self/exe", args);
    unsetenv("OPENBLAS_CORETYPE"); /* exec failed: carry on with the kernels we have */
#endif
}

int cmd_train_vae(int argc, char **argv)
{
    prefer_avx512_blas();
    tvae_options o;
    tvae_defaults(&o);
    const char *data = NULL, *config = NULL, *out = NULL, *logp = NULL, *split = NULL;
    long iters = o.iters, batch = o.batch, window = o.window, seed = (long)o.seed, every = 0, warmup = o.warmup;
    long milestone = o.milestone, threads = 2, max_clips = 0, stop_after = 0;
    double lr = o.lr, gan = o.gan_w, kl = o.kl_w, vel = o.vel_w;
    int resume = 0;
    cli_opt opts[] = {
        { "--data", OPT_STR, &data, 0, 0, 1 },
        { "--config", OPT_STR, &config, 0, 0, 1 },
        { "--out", OPT_STR, &out, 0, 0, 1 },
        { "--iters", OPT_INT, &iters, 0, 1e9, 0 },
        { "--batch", OPT_INT, &batch, 1, 4096, 0 },
        { "--window", OPT_INT, &window, 4, 4096, 0 },
        { "--lr", OPT_FLOAT, &lr, 0, 1, 0 },
        { "--seed", OPT_INT, &seed, 0, 9.2e18, 0 },
        { "--checkpoint-every", OPT_INT, &every, 0, 1e9, 0 },
        { "--resume", OPT_FLAG, &resume, 0, 0, 0 },
        { "--gan-weight", OPT_FLOAT, &gan, 0, 1e6, 0 },
        { "--kl-weight", OPT_FLOAT, &kl, 0, 1e6, 0 },
        { "--vel-weight", OPT_FLOAT, &vel, 0, 1e6, 0 },
        { "--warmup", OPT_INT, &warmup, 0, 1e9, 0 },
        { "--milestone", OPT_INT, &milestone, 0, 1e9, 0 },
        { "--split", OPT_STR, &split, 0, 0, 0 },
        { "--max-clips", OPT_INT, &max_clips, 0, 1e9, 0 },
        { "--threads", OPT_INT, &threads, 1, 64, 0 },
        { "--log", OPT_STR, &logp, 0, 0, 0 },
        { "--stop-after", OPT_INT, &stop_after, 0, 1e9, 0 }, /* testing: stop as on Ctrl-C after iteration N */
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0]))) return 2;
    if (tvae_read_config(&o.cfg, config)) return 2;
    o.data_dir = data;
    o.out_path = out;
    o.log_path = logp;
    if (split) o.split = split;
    o.iters = iters;
    o.batch = (int)batch;
    o.window = (int)window;
    o.lr = lr;
    o.seed = (uint64_t)seed;
    o.checkpoint_every = every;
    o.resume = resume;
    o.gan_w = gan;
    o.kl_w = kl;
    o.vel_w = vel;
    o.warmup = warmup;
    o.milestone = milestone;
    o.threads = (int)threads;
    o.max_clips = max_clips;
    o.stop_after = stop_after;
    tvae_result r;
    if (train_vae(&o, &r)) return 2;
    if (!mola_quiet && !r.interrupted)
        fprintf(stderr, "train-vae: %ld iterations in %.1f s (%.1f samples/s; %.1f samples per CPU second) on %d clips; "
                "recon %.4f -> %.4f; wrote %s\n",
                r.iters_done, r.seconds, r.seconds > 0 ? r.iters_done * (double)o.batch / r.seconds : 0.0,
                r.cpu_seconds > 0 ? r.iters_done * (double)o.batch / r.cpu_seconds : 0.0, r.clips,
                r.recon_first, r.recon_last, out);
    return 0;
}
