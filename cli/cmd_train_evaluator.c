/* cmd_train_evaluator.c — `mola train-evaluator`: the T2M-style evaluator
 * trained contrastively in C (ref/train/train_match.h).
 *
 *   mola train-evaluator --data DIR --out EVAL.safetensors [--iters N]
 *       [--seed S] [--resume] [--small] [--batch B] [--lr LR]
 *       [--checkpoint-every N] [--eval-split NAME | --no-eval] [--split NAME]
 *       [--max-clips N] [--threads N] [--log F.tsv]
 *
 * Default sizes: the official T2M evaluator (21.7 M parameters, for users
 * with HumanML3D); --small: hidden widths 128 (word vectors 64) for the
 * procedural corpus.  The word vectors are learned (no GloVe here).  Writes
 * EVAL.safetensors (ref/text/evaluator.h's format, word_vectors + vocab) and
 * EVAL.safetensors.ckpt; then prints the R-Precision of real pairs on the
 * test split (--eval-split).
 */
#include <stdio.h>
#include <string.h>

#include "eval/metrics.h"
#include "train/train_match.h"
#include "io/util.h"
#include "cli.h"

int cmd_train_evaluator(int argc, char **argv)
{
    tm_options o;
    tm_defaults(&o);
    const char *data = NULL, *out = NULL, *logp = NULL, *split = NULL, *eval_split = "test";
    long iters = 1000, batch = 32, seed = 1, every = 500, threads = 2, max_clips = 0, stop_after = 0;
    double lr = o.lr;
    int resume = 0, small = 0, no_eval = 0;
    cli_opt opts[] = {
        { "--data", OPT_STR, &data, 0, 0, 1, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--iters", OPT_INT, &iters, 0, 1e9, 0, NULL },
        { "--batch", OPT_INT, &batch, 2, EVAL_MAX_BATCH, 0, NULL },
        { "--lr", OPT_FLOAT, &lr, 0, 1, 0, NULL },
        { "--seed", OPT_INT, &seed, 0, 9.2e18, 0, NULL },
        { "--resume", OPT_FLAG, &resume, 0, 0, 0, NULL },
        { "--small", OPT_FLAG, &small, 0, 0, 0, NULL },
        { "--checkpoint-every", OPT_INT, &every, 0, 1e9, 0, NULL },
        { "--split", OPT_STR, &split, 0, 0, 0, NULL },
        { "--eval-split", OPT_STR, &eval_split, 0, 0, 0, NULL },
        { "--no-eval", OPT_FLAG, &no_eval, 0, 0, 0, NULL },
        { "--max-clips", OPT_INT, &max_clips, 0, 1e9, 0, NULL },
        { "--threads", OPT_INT, &threads, 1, 64, 0, NULL },
        { "--log", OPT_STR, &logp, 0, 0, 0, NULL },
        { "--stop-after", OPT_INT, &stop_after, 0, 1e9, 0, NULL }, /* testing: stop as on Ctrl-C after iteration N */
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0]))) return 2;
    evaluator_config_official(&o.cfg, 0);
    o.cfg.dim_pose = 0; /* the corpus width - 4 (259 for HumanML3D, 247 for KIT) */
    if (small) {
        o.cfg.movement_hidden = 128;
        o.cfg.movement_latent = 128;
        o.cfg.motion_hidden = 128;
        o.cfg.word_dim = 64;
        o.cfg.text_hidden = 128;
        o.cfg.coemb = 128;
    } else {
        o.lr = 1e-4; /* T2M's rate for the official sizes */
    }
    for (int i = 1; i < argc; i++)
        if (!strcmp(argv[i], "--lr")) o.lr = lr;
    if (small) o.lr = lr;
    o.data_dir = data;
    o.out_path = out;
    o.log_path = logp;
    if (split) o.split = split;
    o.stage = "evaluator";
    o.iters = iters;
    o.batch = (int)batch;
    o.seed = (uint64_t)seed;
    o.checkpoint_every = every;
    o.resume = resume;
    o.threads = (int)threads;
    o.max_clips = max_clips;
    o.stop_after = stop_after;
    if (!no_eval) { /* the R-Precision after training needs one batch: check before training */
        int n = 0;
        if (tm_split_clips(data, eval_split, &n)) return 2;
        if (n < METRICS_BATCH) {
            mola_error("--data %s: the %s split has %d clips; the R-Precision after training needs at least %d "
                       "(a larger corpus, another --eval-split, or --no-eval)",
                       data, eval_split, n, METRICS_BATCH);
            return 2;
        }
    }
    evaluator ev;
    tm_result r;
    if (train_match(&o, &ev, &r)) return 2;
    if (r.interrupted) {
        evaluator_free(&ev);
        return 0;
    }
    if (evaluator_save(&ev, out)) {
        evaluator_free(&ev);
        return 2;
    }
    if (!mola_quiet)
        fprintf(stderr, "train-evaluator: %ld iterations in %.1f s on %d clips (vocab %d, %lld parameters); loss %.4f -> %.4f; "
                "wrote %s\n",
                r.iters_done, r.seconds, r.clips, r.vocab, (long long)evaluator_param_count(&ev.cfg), r.loss_first,
                r.loss_last, out);
    int rc = 0;
    if (!no_eval) {
        double top[3], mm;
        int n;
        if (tm_r_precision(&ev, data, eval_split, (uint64_t)seed, top, &mm, &n)) {
            rc = 2;
        } else {
            printf("{\"split\": \"%s\", \"n\": %d, \"r_precision\": [%.4f, %.4f, %.4f], \"mm_dist\": %.4f}\n", eval_split,
                   n, top[0], top[1], top[2], mm);
        }
    }
    evaluator_free(&ev);
    return rc;
}
