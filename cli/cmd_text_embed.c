/* cmd_text_embed.c — `mola text-embed --clip C.safetensors --text "..."
 * [--tokens-out T.npy] --out E.npy`: CLIP ViT-B/32's encode_text(clip.tokenize(text,
 * truncate=True)) in C (ref/text/clip.h; doc/text.md, "CLIP text encoder").
 *
 * Writes E.npy, the embed_dim (512) float32 text features (the --text-emb of
 * the official model), and with --tokens-out the context_length (77) token
 * ids as int32.  C is the file of tools/convert_clip.py.  A blank caption, a
 * missing or foreign file are one-line errors, exit 2, no output.
 *
 * cli_clip_embed is also the --clip path of `mola generate` and `mola edit`. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "text/clip.h"
#include "io/io.h"
#include "io/util.h"
#include "cli.h"

int cli_clip_embed(const char *clip_path, const char *text, int dim, float **emb, int32_t **ids, clip_config *cfg)
{
    clip_model m;
    *emb = NULL;
    if (ids) *ids = NULL;
    if (clip_load(&m, clip_path)) return -1;
    int rc = -1;
    if (dim > 0 && m.cfg.embed != dim) {
        mola_error("%s: CLIP embeddings have %d floats, the model takes %d", clip_path, m.cfg.embed, dim);
        goto done;
    }
    float *e = mola_malloc((size_t)m.cfg.embed * sizeof *e);
    int32_t *t = mola_malloc((size_t)m.cfg.context * sizeof *t);
    if (!e || !t || clip_encode_text(&m, e, t, text, "--text")) {
        free(e), free(t);
        goto done;
    }
    *emb = e;
    if (cfg) *cfg = m.cfg;
    if (ids) *ids = t;
    else free(t);
    rc = 0;
done:
    clip_free(&m);
    return rc;
}

int cmd_text_embed(int argc, char **argv)
{
    const char *clip = NULL, *text = NULL, *out = NULL, *tokens_out = NULL;
    cli_opt opts[] = {
        { "--clip", OPT_STR, &clip, 0, 0, 1, NULL },
        { "--text", OPT_STR, &text, 0, 0, 1, NULL },
        { "--tokens-out", OPT_STR, &tokens_out, 0, 0, 0, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
    };
    if (cli_parse(argc, argv, opts, 4) || cli_check_caption(text)) return 2;
    if (tokens_out && !strcmp(tokens_out, out)) {
        mola_error("--tokens-out: %s is also the --out file", tokens_out);
        return 2;
    }
    float *emb = NULL;
    int32_t *ids = NULL;
    clip_config c;
    if (cli_clip_embed(clip, text, 0, &emb, &ids, &c)) return 2;
    int rc = 2;
    int64_t es[1] = { c.embed }, ts[1] = { c.context };
    if (npy_write_f32(out, emb, 1, es)) goto done;
    if (tokens_out && npy_write(tokens_out, NPY_I32, ids, 1, ts)) {
        remove(out);
        goto done;
    }
    rc = 0;
done:
    free(emb);
    free(ids);
    return rc;
}
