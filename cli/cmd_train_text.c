/* cmd_train_text.c — `mola train-text`: the built-in text encoder
 * (ref/text/textenc.h, ref/train/train_match.h, doc/text.md).
 *
 *   mola train-text --data DIR --model M --out M2 [--iters N] [--batch B]
 *       [--seed S] [--resume] [--lr LR] [--word-dim W] [--hidden H]
 *       [--checkpoint-every N] [--split NAME] [--max-clips N] [--threads N]
 *       [--log F.tsv]
 *
 * Trains a text encoder (learned word embeddings + POS one-hot -> Linear ->
 * BiGRU -> Linear -> LayerNorm -> LeakyReLU -> Linear to dit_dim) against a
 * small motion encoder used only here, contrastively (InfoNCE), on the
 * corpus' train split; writes M2 = every tensor and metadata entry of M plus
 * the text_encoder.* tensors, "vocab" and "text_encoder" metadata (an older
 * text encoder of M is replaced).  Checkpoint: M2.ckpt (--resume).
 * Its sizes and seed differ from `mola train-evaluator`'s on purpose: the
 * evaluator must not grade its own conditioning.
 */
#include <stdio.h>
#include <string.h>

#include "infer/model.h"
#include "text/textenc.h"
#include "train/train_match.h"
#include "io/util.h"
#include "cli.h"

/* M2 = M without any text encoder + the text side of ev. */
static int write_model(const char *in, const char *out, const evaluator *ev, const char *training)
{
    safetensors st;
    if (st_open(&st, in)) return -1;
    st_writer *w = st_writer_new();
    int rc = -1;
    if (!w) goto done;
    for (int i = 0; i < st.n; i++) {
        const st_tensor *t = &st.tensors[i];
        if (!strncmp(t->name, "text_encoder.", 13)) continue;
        if (st_writer_add(w, t->name, t->dtype, t->ndim, t->shape, t->data)) goto done;
    }
    for (int i = 0; i < st.n_meta; i++) {
        const char *k = st.meta_keys[i];
        if (!strcmp(k, "vocab") || !strcmp(k, "text_encoder") || !strcmp(k, "text_training")) continue;
        if (st_writer_meta(w, k, st.meta_values[i])) goto done;
    }
    if (textenc_write(w, ev) || st_writer_meta(w, "text_training", training)) goto done;
    rc = st_writer_save(w, out);
done:
    st_writer_free(w);
    st_close(&st);
    return rc;
}

int cmd_train_text(int argc, char **argv)
{
    tm_options o;
    tm_defaults(&o);
    const char *data = NULL, *model = NULL, *out = NULL, *logp = NULL, *split = NULL;
    long iters = 800, batch = 32, seed = 7, every = 500, threads = 2, max_clips = 0, stop_after = 0;
    long word_dim = 48, hidden = 96;
    double lr = 1e-3;
    int resume = 0;
    cli_opt opts[] = {
        { "--data", OPT_STR, &data, 0, 0, 1, NULL },
        { "--model", OPT_STR, &model, 0, 0, 1, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--iters", OPT_INT, &iters, 0, 1e9, 0, NULL },
        { "--batch", OPT_INT, &batch, 2, EVAL_MAX_BATCH, 0, NULL },
        { "--seed", OPT_INT, &seed, 0, 9.2e18, 0, NULL },
        { "--resume", OPT_FLAG, &resume, 0, 0, 0, NULL },
        { "--lr", OPT_FLOAT, &lr, 0, 1, 0, NULL },
        { "--word-dim", OPT_INT, &word_dim, 1, 4096, 0, NULL },
        { "--hidden", OPT_INT, &hidden, 1, 4096, 0, NULL },
        { "--checkpoint-every", OPT_INT, &every, 0, 1e9, 0, NULL },
        { "--split", OPT_STR, &split, 0, 0, 0, NULL },
        { "--max-clips", OPT_INT, &max_clips, 0, 1e9, 0, NULL },
        { "--threads", OPT_INT, &threads, 1, 64, 0, NULL },
        { "--log", OPT_STR, &logp, 0, 0, 0, NULL },
        { "--stop-after", OPT_INT, &stop_after, 0, 1e9, 0, NULL }, /* testing: stop as on Ctrl-C after iteration N */
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0]))) return 2;
    if (!strcmp(model, out)) {
        mola_error("--out must differ from --model (%s)", model);
        return 2;
    }
    mola_model m;
    if (mola_model_load(&m, model, 0)) return 2;
    int dit_dim = m.cfg.dit_dim;
    mola_model_free(&m);
    /* the text side at the requested sizes, output dit_dim; a small motion
     * side (only for training, dropped afterwards) */
    evaluator_config_official(&o.cfg, 0);
    o.cfg.dim_pose = 0;
    o.cfg.movement_hidden = 64;
    o.cfg.movement_latent = 64;
    o.cfg.motion_hidden = 96;
    o.cfg.word_dim = (int)word_dim;
    o.cfg.text_hidden = (int)hidden;
    o.cfg.coemb = dit_dim;
    o.data_dir = data;
    o.out_path = out;
    o.log_path = logp;
    if (split) o.split = split;
    o.stage = "text";
    o.iters = iters;
    o.batch = (int)batch;
    o.lr = lr;
    o.seed = (uint64_t)seed;
    o.checkpoint_every = every;
    o.resume = resume;
    o.threads = (int)threads;
    o.max_clips = max_clips;
    o.stop_after = stop_after;
    evaluator ev;
    tm_result r;
    if (train_match(&o, &ev, &r)) return 2;
    if (r.interrupted) {
        evaluator_free(&ev);
        return 0;
    }
    char training[256];
    snprintf(training, sizeof training, "mola train-text: %ld iterations, batch %d, seed %ld, %d clips, word_dim %d, hidden %d",
             r.first_iter + r.iters_done, o.batch, seed, r.clips, o.cfg.word_dim, o.cfg.text_hidden);
    int rc = write_model(model, out, &ev, training) ? 2 : 0;
    if (!rc && !mola_quiet)
        fprintf(stderr, "train-text: %ld iterations in %.1f s on %d clips (vocab %d); loss %.4f -> %.4f; wrote %s\n",
                r.iters_done, r.seconds, r.clips, r.vocab, r.loss_first, r.loss_last, out);
    evaluator_free(&ev);
    return rc;
}
