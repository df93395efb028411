/* cmd_train_vae.c — `mola train-vae`: stage-1 training of the VAE with the SAN
 * discriminator (ref/train/train_vae.h).
 *
 *   mola train-vae --data DIR --config C --out M.safetensors [--iters N]
 *       [--batch B] [--window W] [--lr LR] [--seed S] [--checkpoint-every N]
 *       [--resume] [--gan-weight W] [--kl-weight W] [--vel-weight W]
 *       [--warmup N] [--milestone N] [--split NAME] [--max-clips N]
 *       [--threads N] [--log F.tsv] [--val-every N --val-log V.tsv]
 *       [--val-split NAME] [--val-clips N]
 *
 * Writes M.safetensors (vae.* and discriminator.*, the config, mean/std) at
 * the end and M.safetensors.ckpt every --checkpoint-every iterations, at the
 * end and on Ctrl-C (then exits 0); --resume continues from the checkpoint
 * to the same numbers as an uninterrupted run (also after moving a --milestone
 * that the run has not reached).  --val-every N writes the held-out clips'
 * reconstruction figures to V.tsv every N iterations (ref/train/train_vae.h).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "train/train_common.h"
#include "train/train_vae.h"
#include "io/util.h"
#include "cli.h"

int cmd_train_vae(int argc, char **argv)
{
    tvae_options o;
    tvae_defaults(&o);
    const char *data = NULL, *config = NULL, *out = NULL, *logp = NULL, *split = NULL, *val_log = NULL;
    const char *val_split = "val";
    long val_every = 0, val_clips = 0;
    long iters = o.iters, batch = o.batch, window = o.window, seed = (long)o.seed, every = 0, warmup = o.warmup;
    long milestone = o.milestone, threads = 2, max_clips = 0, stop_after = 0;
    double lr = o.lr, gan = o.gan_w, kl = o.kl_w, vel = o.vel_w;
    int resume = 0;
    cli_opt opts[] = {
        { "--data", OPT_STR, &data, 0, 0, 1, NULL },
        { "--config", OPT_STR, &config, 0, 0, 1, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--iters", OPT_INT, &iters, 0, 1e9, 0, NULL },
        { "--batch", OPT_INT, &batch, 1, 4096, 0, NULL },
        { "--window", OPT_INT, &window, 4, 4096, 0, NULL },
        { "--lr", OPT_FLOAT, &lr, 0, 1, 0, NULL },
        { "--seed", OPT_INT, &seed, 0, 9.2e18, 0, NULL },
        { "--checkpoint-every", OPT_INT, &every, 0, 1e9, 0, NULL },
        { "--resume", OPT_FLAG, &resume, 0, 0, 0, NULL },
        { "--gan-weight", OPT_FLOAT, &gan, 0, 1e6, 0, NULL },
        { "--kl-weight", OPT_FLOAT, &kl, 0, 1e6, 0, NULL },
        { "--vel-weight", OPT_FLOAT, &vel, 0, 1e6, 0, NULL },
        { "--warmup", OPT_INT, &warmup, 0, 1e9, 0, NULL },
        { "--milestone", OPT_INT, &milestone, 0, 1e9, 0, NULL },
        { "--split", OPT_STR, &split, 0, 0, 0, NULL },
        { "--max-clips", OPT_INT, &max_clips, 0, 1e9, 0, NULL },
        { "--threads", OPT_INT, &threads, 1, 64, 0, NULL },
        { "--log", OPT_STR, &logp, 0, 0, 0, NULL },
        { "--stop-after", OPT_INT, &stop_after, 0, 1e9, 0, NULL }, /* testing: stop as on Ctrl-C after iteration N */
        { "--val-every", OPT_INT, &val_every, 0, 1e9, 0, NULL },
        { "--val-log", OPT_STR, &val_log, 0, 0, 0, NULL },
        { "--val-split", OPT_STR, &val_split, 0, 0, 0, NULL },
        { "--val-clips", OPT_INT, &val_clips, 0, 1e9, 0, NULL },
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0]))) return 2;
    if (train_read_config(&o.cfg, config)) return 2;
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
    o.val_every = val_every;
    o.val_log = val_log;
    o.val_split = val_split;
    o.val_clips = val_clips;
    tvae_result r;
    if (train_vae(&o, &r)) return 2;
    if (!mola_quiet && !r.interrupted)
        fprintf(stderr, "train-vae: %ld iterations in %.1f s (%.1f samples/s; %.1f samples per CPU second) on %d clips; "
                "recon %.4f -> %.4f; wrote %s\n",
                r.iters_done, r.seconds, r.seconds > 0 ? r.iters_done * (double)o.batch / r.seconds : 0.0,
                r.cpu_seconds > 0 ? r.iters_done * (double)o.batch / r.cpu_seconds : 0.0, r.clips,
                r.recon_first, r.recon_last, out);
    if (!mola_quiet && !r.interrupted && r.val_clips)
        fprintf(stderr, "train-vae: validation on %d clips: feat %.4f, MPJPE %.1f mm, root-relative %.1f mm\n", r.val_clips,
                r.val_feat, r.val_mpjpe_mm, r.val_mpjpe_rel_mm);
    return 0;
}
