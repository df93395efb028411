/* cmd_train_diffusion.c — `mola train-diffusion`: stage-2 training of the
 * diffusion transformer on the latents of a trained VAE
 * (ref/train/train_diffusion.h).
 *
 *   mola train-diffusion --data DIR --vae M --out M2 [--iters N] [--batch B]
 *       [--lr LR] [--seed S] [--checkpoint-every N] [--resume]
 *       [--text-emb-dir D] [--config C] [--log F.tsv] [--split NAME]
 *       [--max-clips N] [--threads N] [--cond-drop P] [--warmup N]
 *       [--weight-decay W] [--init M0]
 *
 * --init M0 starts the denoiser from M0's (fine-tuning a finished run with a
 * new optimizer and learning-rate schedule); without it, from random weights.
 *
 * Writes M2 (M's VAE + denoiser.*, the config, mean/std) at the end and
 * M2.ckpt every --checkpoint-every iterations, at the end and on Ctrl-C
 * (then exits 0); --resume continues from the checkpoint to the same numbers
 * as an uninterrupted run.
 */
#include <stdio.h>
#include <string.h>

#include "train/train_common.h"
#include "train/train_diffusion.h"
#include "io/util.h"
#include "cli.h"

int cmd_train_diffusion(int argc, char **argv)
{
    tdiff_options o;
    tdiff_defaults(&o);
    const char *data = NULL, *vae = NULL, *out = NULL, *logp = NULL, *split = NULL, *emb = NULL, *config = NULL, *init = NULL;
    long iters = o.iters, batch = o.batch, seed = (long)o.seed, every = 0, threads = 2, max_clips = 0, stop_after = 0;
    long warmup = o.warmup;
    double lr = o.lr, drop = o.cond_drop, wd = o.weight_decay;
    int resume = 0;
    cli_opt opts[] = {
        { "--data", OPT_STR, &data, 0, 0, 1, NULL },
        { "--vae", OPT_STR, &vae, 0, 0, 1, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--iters", OPT_INT, &iters, 0, 1e9, 0, NULL },
        { "--batch", OPT_INT, &batch, 1, 4096, 0, NULL },
        { "--lr", OPT_FLOAT, &lr, 0, 1, 0, NULL },
        { "--seed", OPT_INT, &seed, 0, 9.2e18, 0, NULL },
        { "--checkpoint-every", OPT_INT, &every, 0, 1e9, 0, NULL },
        { "--resume", OPT_FLAG, &resume, 0, 0, 0, NULL },
        { "--text-emb-dir", OPT_STR, &emb, 0, 0, 0, NULL },
        { "--config", OPT_STR, &config, 0, 0, 0, NULL },
        { "--init", OPT_STR, &init, 0, 0, 0, NULL },
        { "--log", OPT_STR, &logp, 0, 0, 0, NULL },
        { "--split", OPT_STR, &split, 0, 0, 0, NULL },
        { "--max-clips", OPT_INT, &max_clips, 0, 1e9, 0, NULL },
        { "--threads", OPT_INT, &threads, 1, 64, 0, NULL },
        { "--cond-drop", OPT_FLOAT, &drop, 0, 1, 0, NULL },
        { "--warmup", OPT_INT, &warmup, 0, 1e9, 0, NULL },
        { "--weight-decay", OPT_FLOAT, &wd, 0, 1, 0, NULL },
        { "--stop-after", OPT_INT, &stop_after, 0, 1e9, 0, NULL }, /* testing: stop as on Ctrl-C after iteration N */
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0]))) return 2;
    o.data_dir = data;
    o.vae_path = vae;
    o.out_path = out;
    o.log_path = logp;
    o.text_emb_dir = emb;
    o.config_path = config;
    o.init_path = init;
    if (split) o.split = split;
    o.iters = iters;
    o.batch = (int)batch;
    o.lr = lr;
    o.seed = (uint64_t)seed;
    o.checkpoint_every = every;
    o.resume = resume;
    o.max_clips = max_clips;
    o.threads = (int)threads;
    o.cond_drop = drop;
    o.warmup = warmup;
    o.weight_decay = wd;
    o.stop_after = stop_after;
    tdiff_result r;
    if (train_diffusion(&o, &r)) return 2;
    if (!mola_quiet && !r.interrupted)
        fprintf(stderr,
                "train-diffusion: %ld iterations in %.1f s (%.1f samples/s; %.1f samples per CPU second) on %d clips "
                "(%ld skipped; corpus encoded in %.1f s); loss %.4f -> %.4f; wrote %s\n",
                r.iters_done, r.seconds, r.seconds > 0 ? r.iters_done * (double)o.batch / r.seconds : 0.0,
                r.cpu_seconds > 0 ? r.iters_done * (double)o.batch / r.cpu_seconds : 0.0, r.clips, r.skipped,
                r.prep_seconds, r.loss_first, r.loss_last, out);
    return 0;
}
