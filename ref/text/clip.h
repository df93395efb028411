/* clip.h — CLIP ViT-B/32's text side in C: the tokenizer of clip.tokenize(text,
 * truncate=True) and the text transformer of encode_text (doc/text.md, "CLIP
 * text encoder", which also gives the file format of tools/convert_clip.py).
 *
 *   clip_tokenizer.c  cleaning (html.unescape twice, whitespace, lower-case),
 *                     the split pattern, bytes_to_unicode, BPE, the framing
 *   clip_unicode.c,   tables generated from Python and the `regex` module
 *   clip_entities.c   (tools/gen_clip_tables.py)
 *   clip.c            the .safetensors reader and the transformer forward
 *
 * Errors follow ref/io/util.h: -1 after one mola_error() naming the file or flag.
 */
#ifndef MOLA_CLIP_H
#define MOLA_CLIP_H

#include <stddef.h>
#include <stdint.h>

#include "io/io.h"

/* ---- generated tables (clip_unicode.c, clip_entities.c) ---------------- */

/* Classes of the split pattern (clip_tokenizer.c:clip_split). */
enum clip_class { CLIP_OTHER = 0, CLIP_LETTER = 1, CLIP_NUMBER = 2, CLIP_SPACE = 3, CLIP_NONE = 4 };
extern const int clip_class_n, clip_isspace_n, clip_lower_n, clip_ci_n, clip_cased_n;
extern const uint32_t clip_class_start[], clip_isspace[], clip_lower_from[], clip_lower_to[];
extern const uint8_t clip_class_kind[];
extern const uint32_t clip_ci_start[], clip_ci_end[], clip_cased_start[], clip_cased_end[];
extern const int clip_entity_n, clip_charref_n, clip_invalid_cp_n;
extern const char *const clip_entity_name[], *const clip_entity_value[];
extern const uint32_t clip_charref_num[], clip_charref_value[], clip_invalid_cp[];

/* ---- tokenizer ------------------------------------------------------------ */

#define CLIP_N_BYTES 256            /* byte symbols; then the same with "</w>" */
#define CLIP_MAX_TEXT_BYTES 65536   /* longer captions are refused (doc/text.md) */

typedef struct {
    int n_merges;       /* merge lines; the vocabulary is 512 + n_merges + 2 */
    int sot, eot;       /* <|startoftext|> = 512 + n_merges, <|endoftext|> = sot + 1 */
    int byte_id[256];   /* bytes_to_unicode's order: byte -> its symbol's id */
    char *strs;         /* the symbol strings, id after id */
    uint32_t *str_off;  /* (n_symbols + 1) offsets into strs */
    uint32_t *sym_slot; /* open-addressing hash: string -> id + 1 (0 empty) */
    uint64_t *pair_key; /* open-addressing hash: (left id, right id) -> rank */
    int32_t *pair_rank; /* rank + 1 (0 empty) */
    uint32_t sym_mask, pair_mask;
} clip_tokenizer;

/* Build the tokenizer from the merges text (n_merges lines "a b", '\n'
 * separated, the last newline optional: lines 1 .. 48894 of the released
 * bpe_simple_vocab_16e6.txt).  Refused: a line without exactly one space,
 * a symbol no earlier line (or byte) makes, a repeated merge or result. */
int clip_tokenizer_init(clip_tokenizer *t, const uint8_t *merges, size_t n, const char *name);
void clip_tokenizer_free(clip_tokenizer *t);
/* The same from the tensor tokenizer.bpe_merges (uint8, 1-D) of a CLIP file (clip.c). */
int clip_tokenizer_from_st(clip_tokenizer *t, const safetensors *st);

/* Cleaning, on code points (each returns the new length; out has room for
 * the sizes said).  clip_unescape: html.unescape (out <= n).  clip_strip_ws:
 * str.strip, every run of \s to one space, str.strip (out <= n).  clip_lower:
 * str.lower (out <= 2n). */
size_t clip_unescape(uint32_t *out, const uint32_t *in, size_t n);
size_t clip_strip_ws(uint32_t *out, const uint32_t *in, size_t n);
size_t clip_lower(uint32_t *out, const uint32_t *in, size_t n);
int clip_class_of(uint32_t cp);
/* The split pattern: the next piece at or after *pos, as [*start, *start + *len);
 * 0 when there is none. */
int clip_split(const uint32_t *cp, size_t n, size_t *pos, size_t *start, size_t *len);

/* clip.tokenize(text, truncate=True): ids (context) = <|startoftext|>, the
 * first context - 2 BPE ids, <|endoftext|>, zeros.  text: len bytes of UTF-8
 * (invalid UTF-8 and more than CLIP_MAX_TEXT_BYTES are errors naming `name`).
 * Returns the number of BPE ids before truncation is applied (capped at
 * context - 1: any larger count means the same ids), or -1. */
int clip_tokenize(const clip_tokenizer *t, int32_t *ids, int context, const char *text, size_t len,
                  const char *name);

/* ---- the text transformer ------------------------------------------------- */

typedef struct {
    int vocab;   /* 49408 */
    int context; /* 77 */
    int width;   /* 512 */
    int heads;   /* 8 */
    int layers;  /* 12 */
    int embed;   /* 512: the text projection's output */
} clip_config;

typedef struct {
    const float *ln1_w, *ln1_b; /* (W) */
    const float *in_w, *in_b;   /* (3W, W), (3W): rows q | k | v */
    const float *out_w, *out_b; /* (W, W), (W) */
    const float *ln2_w, *ln2_b; /* (W) */
    const float *fc_w, *fc_b;   /* (4W, W), (4W) */
    const float *proj_w, *proj_b; /* (W, 4W), (W) */
} clip_block;

typedef struct {
    clip_config cfg;
    clip_tokenizer tok;
    safetensors st;           /* the file; the weights point into it (or into owned copies) */
    const float *tok_emb;     /* (vocab, W) */
    const float *pos_emb;     /* (context, W) */
    const float *lnf_w, *lnf_b; /* (W) */
    const float *text_proj;   /* (W, embed): used as x @ text_projection */
    clip_block *blocks;       /* (layers) */
    float **owned;            /* copies of tensors whose data was not float-aligned */
    int n_owned;
} clip_model;

/* Read and validate a CLIP text file (format "clip-text", doc/text.md). */
int clip_load(clip_model *m, const char *path);
/* The same from memory (buf must outlive m; for the fuzz target). */
int clip_parse(clip_model *m, const uint8_t *buf, size_t n, const char *name);
void clip_free(clip_model *m);

/* Floats of scratch for clip_encode_tokens on n positions (n <= context). */
size_t clip_encode_buffer_size(const clip_config *c, int n);
/* out (embed) = encode_text(ids (context)): the row of the first largest id
 * after ln_final, times text_projection.  Positions after that row are not
 * computed (the causal mask makes them irrelevant to it).  Ids must lie in
 * [0, vocab).  scratch: clip_encode_buffer_size(cfg, context) floats. */
int clip_encode_tokens(const clip_model *m, float *out, const int32_t *ids, float *scratch);
/* Tokenize, then encode; ids (context) may be NULL.  A caption that cleans
 * to nothing is an error ("--text: blank caption"). */
int clip_encode_text(const clip_model *m, float *out, int32_t *ids, const char *text, const char *flag);

#endif
