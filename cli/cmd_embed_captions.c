/* cmd_embed_captions.c — `mola embed-captions --model M --data DIR --out D
 * [--split NAME] [--max-clips N]`: every caption line of the split's clips
 * through M's built-in text encoder (ref/text/textenc.h), written as D/NAME.npy,
 * float32 (n_captions, dit_dim): the --text-emb-dir format of
 * `mola train-diffusion`.
 *
 * The embeddings are those train-diffusion computes itself when it has no
 * --text-emb-dir (the same caption parsing, ds_parse_caption, and the same
 * skips: a clip without a caption file or without a parsable line gets no
 * file), so a trainer elsewhere (tools/train_torch.py, doc/training.md
 * "Training with PyTorch") sees the C encoder's numbers.  The folder is
 * written as D.tmp.PID and renamed at the end; an error leaves no D.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "data/dataset.h"
#include "io/io.h"
#include "infer/model.h"
#include "io/util.h"
#include "cli.h"

/* Embed the captions of one clip into tmp/NAME.npy; 1 = no caption (skipped), 0, -1. */
static int embed_clip(const mola_model *m, const char *data, const char *name, const char *tmp, float *rows, int max_rows)
{
    char path[4096], rel[320];
    snprintf(rel, sizeof rel, "texts/%s.txt", name);
    if (mola_path_join(path, sizeof path, data, rel)) return -1;
    uint8_t *text = NULL;
    size_t n = 0;
    if (mola_read_file(path, 16 << 20, &text, &n)) {
        mola_clear_error();
        return 1;
    }
    const int D = m->cfg.dit_dim;
    int k = 0, rc = 0;
    char *save = NULL;
    for (char *line = strtok_r((char *)text, "\r\n", &save); line && k < max_rows; line = strtok_r(NULL, "\r\n", &save)) {
        ds_caption cap;
        if (ds_parse_caption(&cap, line, path)) {
            mola_clear_error();
            continue;
        }
        int q = mola_quiet; /* the corpus' words are the vocabulary: no per-caption warnings */
        mola_quiet = 1;
        int er = mola_text_encode(m, rows + (size_t)k * D, cap.text);
        mola_quiet = q;
        ds_caption_free(&cap);
        if (er) {
            rc = -1;
            break;
        }
        k++;
    }
    free(text);
    if (rc || !k) return rc ? -1 : 1;
    char out[4096];
    snprintf(rel, sizeof rel, "%s.npy", name);
    if (mola_path_join(out, sizeof out, tmp, rel)) return -1;
    int64_t shape[2] = { k, D };
    return npy_write_f32(out, rows, 2, shape) ? -1 : 0;
}

/* rm -r of the temporary folder (only the .npy files this command wrote). */
static void remove_tmp(const char *tmp, char **names, int n)
{
    for (int i = 0; i < n; i++) {
        char p[4096], rel[320];
        snprintf(rel, sizeof rel, "%s.npy", names[i]);
        if (!mola_path_join(p, sizeof p, tmp, rel)) unlink(p);
    }
    rmdir(tmp);
}

int cmd_embed_captions(int argc, char **argv)
{
    const char *model = NULL, *data = NULL, *out = NULL, *split = "train";
    long max_clips = 0;
    cli_opt opts[] = {
        { "--model", OPT_STR, &model, 0, 0, 1, "the float model whose built-in text encoder embeds" },
        { "--data", OPT_STR, &data, 0, 0, 1, "the corpus folder (DIR/NAME.txt lists the split's clips)" },
        { "--out", OPT_STR, &out, 0, 0, 1, "the output folder D: D/NAME.npy (n_captions, dit_dim)" },
        { "--split", OPT_STR, &split, 0, 0, 0, "the split's name (default train)" },
        { "--max-clips", OPT_INT, &max_clips, 0, 1e9, 0, "embed only the first N clips (0: all)" },
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0]))) return 2;
    struct stat sb;
    if (stat(out, &sb) == 0) {
        mola_error("%s: exists (embed-captions writes a new folder)", out);
        return 2;
    }
    mola_model m;
    if (mola_model_load(&m, model, 0)) return 2;
    if (!m.textenc) {
        mola_error("%s: no built-in text encoder (add one with mola train-text)", model);
        mola_model_free(&m);
        return 2;
    }
    char listp[4096], rel[320], tmp[4200];
    snprintf(rel, sizeof rel, "%s.txt", split);
    uint8_t *list = NULL;
    size_t n = 0;
    if (mola_path_join(listp, sizeof listp, data, rel) || mola_read_file(listp, 64 << 20, &list, &n)) {
        mola_model_free(&m);
        return 2;
    }
    snprintf(tmp, sizeof tmp, "%s.tmp.%ld", out, (long)getpid());
    if (mkdir(tmp, 0777)) {
        mola_error("%s: %s", tmp, strerror(errno));
        free(list);
        mola_model_free(&m);
        return 2;
    }
    const int max_rows = 4096;
    float *rows = malloc(sizeof(float) * (size_t)max_rows * m.cfg.dit_dim);
    char **names = calloc(n / 2 + 2, sizeof *names);
    int nn = 0, rc = 2;
    long written = 0, skipped = 0;
    if (!rows || !names) {
        mola_error("out of memory");
        goto done;
    }
    char *save = NULL;
    for (char *line = strtok_r((char *)list, "\r\n", &save); line; line = strtok_r(NULL, "\r\n", &save)) {
        while (*line == ' ' || *line == '\t') line++;
        size_t k = strlen(line);
        while (k && (line[k - 1] == ' ' || line[k - 1] == '\t')) line[--k] = 0;
        if (!k) continue;
        if (strchr(line, '/') || line[0] == '.' || k > 200) {
            mola_error("%s: bad clip name \"%.40s\"", listp, line);
            goto done;
        }
        if (max_clips > 0 && nn >= max_clips) break;
        names[nn++] = line;
        int er = embed_clip(&m, data, line, tmp, rows, max_rows);
        if (er < 0) goto done;
        if (er) skipped++;
        else written++;
    }
    if (rename(tmp, out)) {
        mola_error("%s: %s", out, strerror(errno));
        goto done;
    }
    if (!mola_quiet)
        fprintf(stderr, "embed-captions: %ld clips embedded, %ld without a caption skipped; wrote %s\n", written, skipped,
                out);
    rc = 0;
done:
    if (rc) remove_tmp(tmp, names, nn);
    free(names);
    free(rows);
    free(list);
    mola_model_free(&m);
    return rc;
}
