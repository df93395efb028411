/* cmd_info.c — `mola info [MODEL]`: config, parameter counts, memory needed
 * (README "Command line").  MODEL defaults to the bundled model (cli_default_model). */
#include <stdio.h>
#include <stdlib.h>

#include <string.h>

#include "data/synth.h"
#include "infer/model.h"
#include "text/evaluator.h"
#include "text/text.h"
#include "text/textenc.h"
#include "../quant/quantize.h"
#include "io/util.h"
#include "../fixed/fixed_kernels.h"
#include "cli.h"

/* A .q8 model: config, flash bytes (the split by part, and the
 * deployable generation + editing image against the 1 MiB target) and the
 * arenas of fixed/ at max_frames (the *_arena_size functions). */
static int info_q8(const char *path)
{
    fxq_model q;
    uint8_t *buf;
    if (mola_q8_load(path, &q, &buf)) return 2;
    const mola_config *c = &q.cfg;
    int L = mola_latent_frames(c, 0), T = L * mola_latent_factor(c);
    size_t dec = fxq_decode_arena_size(&q, L), enc = fxq_encode_arena_size(&q, T);
    size_t motion = (size_t)T * mola_motion_channels(c) * sizeof(int16_t), lat = (size_t)c->latent_dim * L * 4;
    printf("model: %s (.q8 version %d, rounding %s)\n", path, q.version, "double-rounding-v1");
    printf("dataset: %s, %d joints, %d features, encoder input %s, act %s\n", mola_dataset_name(c->dataset),
           c->n_joints, c->n_feats, mola_enc_input_name(c->encoder_input), mola_act_name(c->vae_act));
    printf("vae: latent %d, width %d, down_t %d, depth %d, growth %d\n", c->latent_dim, c->width, c->down_t,
           c->depth, c->dilation_growth);
    const int has_enc = fxq_has_encoder(&q), has_dit = (q.parts & MOLA_PART_DENOISER) != 0;
    printf("parts: %s%s%s\n", has_enc ? "vae" : "vae-decoder", has_dit ? " denoiser" : " (no integer denoiser in this file)",
           (q.parts & MOLA_Q8_PART_TEXT) ? " text" : "");
    if (!has_enc) printf("encoder: none (no VAE encoder: quantised with --no-encoder)\n");
    printf("flash: %zu bytes (%.1f KiB) in the file\n", q.file_bytes, q.file_bytes / 1024.0);
    if (has_dit) {
        size_t vae = q.stats_bytes + q.enc_bytes + q.dec_bytes;
        printf("weight bytes: %zu VAE + %zu denoiser (weights, biases, multipliers, tables)\n", vae, q.dit_bytes);
    }
    /* the flash split (record headers and padding included): the file is
     * header + statistics + encoder + decoder + denoiser */
    if (q.parts & MOLA_Q8_PART_TEXT)
        printf("flash split: header %zu + statistics %zu + encoder %zu + decoder %zu + denoiser %zu + text %zu bytes\n",
               q.records_at, q.stats_bytes, q.enc_bytes, q.dec_bytes, q.dit_bytes, q.text_bytes);
    else
        printf("flash split: header %zu + statistics %zu + encoder %zu + decoder %zu + denoiser %zu bytes\n",
               q.records_at, q.stats_bytes, q.enc_bytes, q.dec_bytes, q.dit_bytes);
    if (q.parts & MOLA_Q8_PART_TEXT) { /* fixed/textenc.c: caption tokens -> text_emb in integers */
        const fxq_text *t = &q.text;
        printf("text encoder: integer, vocabulary %d words, word dim %d, %d POS classes, BiGRU hidden %d, "
               "%d tokens, output %d; %zu bytes of flash, arena %zu bytes\n",
               t->vocab, t->word_dim, t->pos_dim, t->hidden, t->max_tokens, c->dit_dim, q.text_bytes,
               fxq_text_arena_size(&q));
    } else {
        printf("text encoder: none in this file (give --text-emb; `mola quantize` adds it from a model with one)\n");
    }
    if (q.version == MOLA_Q8_VERSION) { /* fixed/model.c checked every CRC before reading a record */
        printf("integrity: CRC-32 of the header and of every part checked:");
        const size_t pb[MOLA_Q8_N_PARTS] = { q.stats_bytes, q.enc_bytes, q.dec_bytes, q.dit_bytes, q.text_bytes };
        for (int i = 0; i < MOLA_Q8_N_PARTS; i++)
            if (pb[i]) printf(" %s %08lx", fxq_part_name(i), (unsigned long)q.part_crc[i]);
        printf("\n");
    } else {
        printf("integrity: none (version %d carries no CRCs: `mola quantize` writes version %d)\n", q.version,
               MOLA_Q8_VERSION);
    }
    if (has_dit) { /* what generation and editing on the device link: everything but the encoder */
        const size_t target = (size_t)1 << 20, img = q.file_bytes - q.enc_bytes;
        printf("flash deployable (generation + editing: header, statistics, decoder, denoiser%s and tables; the "
               "--no-encoder image): %zu bytes (%.1f KiB), target 1 MiB (%zu): %s (%s %zu bytes)\n",
               (q.parts & MOLA_Q8_PART_TEXT) ? ", text encoder" : "", img, img / 1024.0, target, img <= target ? "met" : "NOT met", img <= target ? "margin" : "over by",
               img <= target ? target - img : img - target);
    } else {
        printf("flash deployable: n/a (no integer denoiser in this file)\n");
    }
    printf("arena decode (L=%d): %zu bytes (%.1f KiB) + motion out %zu + latent %zu\n", L, dec, dec / 1024.0, motion,
           lat);
    if (has_enc)
        printf("arena encode (T=%d): %zu bytes (%.1f KiB)\n", T, enc, enc / 1024.0);
    else
        printf("arena encode: n/a (no VAE encoder in this file)\n");
    if (q.parts & MOLA_PART_DENOISER) {
        size_t gen = fxq_generate_arena_size(&q, L), dit = fxq_dit_arena_size(&q, L);
        printf("denoiser: dim %d, depth %d, heads %d, ff hidden %d, fourier %d\n", c->dit_dim, c->dit_depth,
               c->dit_heads, c->ff_hidden, c->n_fourier);
        printf("arena guided denoiser call (L=%d): %zu bytes (%.1f KiB)\n", L, dit, dit / 1024.0);
        printf("arena generation (L=%d, guided DDIM + decode): %zu bytes (%.1f KiB) + motion out %zu + latent %zu = "
               "%zu bytes (%.1f KiB)\n",
               L, gen, gen / 1024.0, motion, lat, gen + motion + lat, (gen + motion + lat) / 1024.0);
    } else {
        printf("arena generation: n/a (no integer denoiser in this file)\n");
    }
    if (q.parts & MOLA_PART_DENOISER) { /* fixed/edit_sample.c: denoiser and gradient share one region */
        const int N = L * mola_latent_factor(c) - 4; /* the longest control of L latent frames */
        size_t ed = fxq_edit_arena_size(&q, L, N);
        printf("arena editing (L=%d, N=%d, guided DDIM + control gradient): %zu bytes (%.1f KiB) + motion out %zu + "
               "latent %zu = %zu bytes (%.1f KiB)\n",
               L, N, ed, ed / 1024.0, motion, lat, ed + motion + lat, (ed + motion + lat) / 1024.0);
    } else {
        printf("arena editing: n/a (no integer denoiser in this file)\n");
    }
    /* the host's SIMD level of the integer kernels (fixed/kernels_x86.c; -1: not built in) */
    static const char *const level_name[3] = {"portable C", "AVX2", "AVX-512 VNNI"};
    const int lv = fx_x86_level();
    if (lv >= 0 && lv <= 2) printf("integer kernels: x86-64 level %d (%s; MOLA_X86_LEVEL=0..2 lowers it)\n", lv, level_name[lv]);
    free(buf);
    return 0;
}

/* --vocab: the built-in text encoder's words (metadata "vocab", ref/text/textenc.h)
 * and, for every motion family of the procedural corpus (ref/data/synth.h, doc/data.md),
 * its example caption with the words the vocabulary lacks: what the model can be asked. */
static int info_vocab(const mola_model *m)
{
    if (!m->has_text_encoder || !m->textenc) {
        printf("vocabulary: none (%s has no built-in text encoder: give --text-emb or --clip)\n", m->path);
        return 0;
    }
    const evaluator *ev = &m->textenc->ev;
    const int n = ev->cfg.vocab;
    printf("vocabulary: %d words (unk, sos, eos included); other words are read as unk\n", n);
    for (int i = 0, col = 0; i < n; i++) {
        const int w = (int)strlen(ev->vocab_words[i]) + 1;
        if (col + w > 78) col = 0, printf("\n");
        printf("%s%s", col ? " " : "  ", ev->vocab_words[i]);
        col += w + (col ? 0 : 1);
    }
    printf("\n");
    const int nf = synth_n_families(SYNTH_DEFAULT_VERSION);
    printf("families of the procedural corpus (mola synth --list; v1 = the first %d, the bundled model's training "
           "set, with v1 captions), each with an example caption and the words this vocabulary lacks:\n",
           SYN_N_FAMILIES_V1);
    for (int f = 0; f < nf; f++) {
        char cap[SYNTH_CAPTION_LEN], unk[256] = "";
        text_token tok[64];
        synth_example_caption(cap, sizeof cap, f < SYN_N_FAMILIES_V1 ? SYNTH_V1 : SYNTH_V2, f);
        const int nt = text_tokenize(tok, 64, cap);
        size_t u = 0;
        for (int k = 0; k < nt; k++)
            if (evaluator_word_index(ev, tok[k].word) < 0 && u + strlen(tok[k].word) + 3 < sizeof unk)
                u += (size_t)snprintf(unk + u, sizeof unk - u, "%s%s", u ? ", " : "", tok[k].word);
        printf("  %2d %-16s %-8s \"%s\"%s%s\n", f, synth_family_name(f), u ? "partly" : "covered", cap,
               u ? "  unknown words: " : "", unk);
    }
    return 0;
}

int cmd_info(int argc, char **argv)
{
    const char *path = NULL, *model = NULL;
    int vocab = 0;
    cli_opt opts[] = {
        { "MODEL", OPT_POS, &path, 0, 0, 0, "the model file (default the bundled one)" },
        { "--model", OPT_STR, &model, 0, 0, 0, "the same as MODEL" },
        { "--vocab", OPT_FLAG, &vocab, 0, 0, 0, "print the text encoder's vocabulary and the motion families it covers" },
    };
    if (cli_parse(argc, argv, opts, 3)) return 2;
    if (path && model) {
        mola_error("give the model once (MODEL or --model)");
        return 2;
    }
    if (!path) path = model ? model : cli_default_model();
    if (vocab && mola_is_q8(path)) {
        mola_error("--vocab: %s is a .q8 model, which carries no text encoder (ask the float model)", path);
        return 2;
    }
    if (mola_is_q8(path)) return info_q8(path);
    mola_model m;
    if (mola_model_load(&m, path, 0)) return 2;
    if (vocab) {
        int rc = info_vocab(&m);
        mola_model_free(&m);
        return rc;
    }
    mola_model_info(stdout, &m);
    mola_model_free(&m);
    return 0;
}
