/* textenc.c — the built-in text encoder (see textenc.h, doc/text.md). */
#include "textenc.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/util.h"

void textenc_config(evaluator_config *c, int word_dim, int hidden, int dim, int vocab)
{
    memset(c, 0, sizeof *c);
    c->dim_pose = 1; /* the motion side is a placeholder (never run) */
    c->movement_hidden = 1;
    c->movement_latent = 1;
    c->motion_hidden = 1;
    c->word_dim = word_dim;
    c->pos_dim = POS_N_CLASSES;
    c->text_hidden = hidden;
    c->coemb = dim;
    c->unit_length = 4;
    c->max_motion_len = 4;
    c->max_tokens = 22;
    c->vocab = vocab;
}

void textenc_free(mola_textenc *te)
{
    if (te) evaluator_free(&te->ev);
}

static int is_text_tensor(const char *name) { return !strncmp(name, "text_encoder.", 13); }

/* The file name of an evaluator tensor on the text side, or NULL. */
static const char *file_name(const evaluator_tensor *e)
{
    if (!strcmp(e->name, "word_vectors")) return "text_encoder.word_emb";
    return is_text_tensor(e->name) ? e->name : NULL;
}

int textenc_load_st(mola_textenc *te, const safetensors *st, int dit_dim)
{
    memset(te, 0, sizeof *te);
    const char *path = st->path;
    const char *cj = st_meta(st, "text_encoder"), *vj = st_meta(st, "vocab");
    if (!cj) {
        mola_error("%s: text_encoder.* tensors without the \"text_encoder\" metadata", path);
        return -1;
    }
    if (!vj) {
        mola_error("%s: text_encoder.* tensors without the \"vocab\" metadata", path);
        return -1;
    }
    json cfg, voc;
    if (json_parse(cj, strlen(cj), path, &cfg)) return -1;
    long W, P, H, D, L;
    int bad = cfg.type != JSON_OBJECT || json_get_int(&cfg, "word_dim", path, 1, 1 << 16, &W) ||
              json_get_int(&cfg, "pos_dim", path, 1, 1 << 16, &P) || json_get_int(&cfg, "hidden", path, 1, 1 << 16, &H) ||
              json_get_int(&cfg, "dim", path, 1, 1 << 16, &D) || json_get_int(&cfg, "max_tokens", path, 3, 4096, &L);
    if (cfg.type != JSON_OBJECT) mola_error("%s: metadata text_encoder is not a JSON object", path);
    json_free(&cfg);
    if (bad) return -1;
    if (P != POS_N_CLASSES) {
        mola_error("%s: text_encoder pos_dim %ld, expected %d", path, P, POS_N_CLASSES);
        return -1;
    }
    if (D != dit_dim) {
        mola_error("%s: text_encoder dim %ld does not match the denoiser width dit_dim %d", path, D, dit_dim);
        return -1;
    }
    if (json_parse(vj, strlen(vj), path, &voc)) return -1;
    int rc = -1;
    if (voc.type != JSON_ARRAY || voc.n < 3) {
        mola_error("%s: metadata vocab must be a JSON array of at least 3 words", path);
        goto done;
    }
    for (int i = 0; i < voc.n; i++) {
        const json *e = &voc.items[i];
        if (e->type != JSON_STRING || !e->string[0] || strlen(e->string) >= TEXT_MAX_WORD || strpbrk(e->string, " \t\n\r")) {
            mola_error("%s: metadata vocab entry %d is not a word", path, i);
            goto done;
        }
    }
    if (strcmp(voc.items[0].string, "unk") || strcmp(voc.items[1].string, "sos") || strcmp(voc.items[2].string, "eos")) {
        mola_error("%s: metadata vocab must start with \"unk\", \"sos\", \"eos\"", path);
        goto done;
    }
    evaluator_config c;
    textenc_config(&c, (int)W, (int)H, (int)D, voc.n);
    c.max_tokens = (int)L;
    if (evaluator_init(&te->ev, &c)) goto done;
    evaluator *ev = &te->ev;
    for (int i = 0; i < ev->n_tensors; i++) {
        const evaluator_tensor *e = &ev->tensors[i];
        const char *fn = file_name(e);
        if (!fn) continue; /* placeholder motion side: stays zero */
        float *data;
        if (st_get_f32(st, fn, e->ndim, e->shape, &data)) goto done;
        memcpy(ev->params + e->offset, data, e->size * sizeof(float));
        free(data);
        for (size_t k = 0; k < e->size; k++)
            if (!(ev->params[e->offset + k] == ev->params[e->offset + k]) || ev->params[e->offset + k] > 3e38f ||
                ev->params[e->offset + k] < -3e38f) {
                mola_error("%s: tensor %s has NaN or Inf", path, fn);
                goto done;
            }
    }
    /* every text_encoder.* tensor of the file must be one of ours */
    for (int i = 0; i < st->n; i++) {
        const char *nm = st->tensors[i].name;
        if (!is_text_tensor(nm)) continue;
        int found = 0;
        for (int k = 0; k < ev->n_tensors && !found; k++) {
            const char *fn = file_name(&ev->tensors[k]);
            found = fn && !strcmp(fn, nm);
        }
        if (!found) {
            mola_error("%s: unexpected tensor %s", path, nm);
            goto done;
        }
    }
    /* the vocab as evaluator_word_index reads it; duplicates refused */
    strbuf b = { 0 };
    for (int i = 0; i < voc.n; i++) sb_printf(&b, i ? "\n%s" : "%s", voc.items[i].string);
    if (b.failed) {
        mola_error("%s: out of memory", path);
        sb_free(&b);
        goto done;
    }
    ev->vocab_text = b.buf;
    ev->vocab_words = mola_malloc((size_t)voc.n * sizeof(char *));
    if (!ev->vocab_words) goto done;
    for (int i = 0, k = 0; i < voc.n; i++) {
        ev->vocab_words[i] = b.buf + k;
        k += (int)strlen(voc.items[i].string);
        b.buf[k++] = 0;
    }
    for (int i = 0; i < voc.n; i++)
        if (evaluator_word_index(ev, ev->vocab_words[i]) != i) {
            mola_error("%s: metadata vocab has \"%s\" twice", path, ev->vocab_words[i]);
            goto done;
        }
    rc = 0;
done:
    json_free(&voc);
    if (rc) textenc_free(te);
    return rc;
}

int textenc_write(st_writer *w, const evaluator *ev)
{
    if (!ev->w.word_vectors || !ev->vocab_words) {
        mola_error("text encoder: no word vectors / vocabulary to write");
        return -1;
    }
    for (int i = 0; i < ev->n_tensors; i++) {
        const evaluator_tensor *e = &ev->tensors[i];
        const char *fn = file_name(e);
        if (fn && st_writer_add(w, fn, NPY_F32, e->ndim, e->shape, ev->params + e->offset)) return -1;
    }
    strbuf b = { 0 };
    sb_printf(&b, "[");
    for (int i = 0; i < ev->cfg.vocab; i++) {
        if (i) sb_printf(&b, ",");
        sb_json_string(&b, ev->vocab_words[i]);
    }
    sb_printf(&b, "]");
    char cfg[160];
    snprintf(cfg, sizeof cfg, "{\"word_dim\":%d,\"pos_dim\":%d,\"hidden\":%d,\"dim\":%d,\"max_tokens\":%d}",
             ev->cfg.word_dim, ev->cfg.pos_dim, ev->cfg.text_hidden, ev->cfg.coemb, ev->cfg.max_tokens);
    int rc = b.failed ? -1 : 0;
    if (b.failed) mola_error("text encoder: out of memory");
    if (!rc) rc = st_writer_meta(w, "vocab", b.buf) || st_writer_meta(w, "text_encoder", cfg) ? -1 : 0;
    sb_free(&b);
    return rc;
}

int textenc_sequence(int *ids, int *pos, const evaluator *ev, const text_token *tok, int n_tok, int *n_unk,
                     char *unknown, size_t n_unknown)
{
    int L = ev->cfg.max_tokens, n = n_tok < L - 2 ? n_tok : L - 2;
    int unk = evaluator_word_index(ev, "unk"), sos = evaluator_word_index(ev, "sos"),
        eos = evaluator_word_index(ev, "eos");
    if (unk < 0) unk = 0;
    if (sos < 0) sos = unk;
    if (eos < 0) eos = unk;
    size_t used = 0;
    if (unknown && n_unknown) unknown[0] = 0;
    *n_unk = 0;
    ids[0] = sos;
    pos[0] = POS_OTHER;
    for (int i = 0; i < n; i++) {
        int id = evaluator_word_index(ev, tok[i].word);
        if (id < 0) { /* the WordVectorizer rule: unk with class OTHER */
            ids[1 + i] = unk;
            pos[1 + i] = POS_OTHER;
            if (unknown && used + strlen(tok[i].word) + 3 < n_unknown) {
                used += (size_t)snprintf(unknown + used, n_unknown - used, "%s%s", *n_unk ? ", " : "", tok[i].word);
            }
            (*n_unk)++;
        } else {
            ids[1 + i] = id;
            pos[1 + i] = tok[i].pos;
        }
    }
    ids[n + 1] = eos;
    pos[n + 1] = POS_OTHER;
    for (int i = n + 2; i < L; i++) {
        ids[i] = unk;
        pos[i] = POS_OTHER;
    }
    return n + 2;
}

int textenc_encode(const mola_textenc *te, float *text_emb, const char *caption)
{
    const evaluator *ev = &te->ev;
    int L = ev->cfg.max_tokens;
    text_token tok[64];
    int n = text_tokenize(tok, 64, caption), words = text_word_count(caption);
    if (words == 0 && !mola_mute_warnings)
        fprintf(stderr, "mola: warning: the caption has no words; the text encoder reads an empty sentence\n");
    int ids[4096], pos[4096], n_unk;
    char unknown[512];
    int len = textenc_sequence(ids, pos, ev, tok, n, &n_unk, unknown, sizeof unknown);
    if (n_unk && !mola_mute_warnings) /* a warning, not progress: printed under --quiet too */
        fprintf(stderr, "mola: warning: %d word%s not in the text encoder's vocabulary (read as unk): %s\n", n_unk,
                n_unk > 1 ? "s" : "", unknown);
    if (words > L - 2 && !mola_mute_warnings)
        fprintf(stderr, "mola: warning: the caption has %d words; the text encoder reads the first %d\n", words, L - 2);
    evaluator_text_acts a;
    if (evaluator_text_acts_init(&a, &ev->cfg, 1)) return -1;
    int rc = evaluator_text_forward_ids(ev, &a, text_emb, ids, pos, &len, 1, L);
    evaluator_text_acts_free(&a);
    return rc;
}
