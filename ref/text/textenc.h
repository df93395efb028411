/* textenc.h — the built-in text encoder: caption ->
 * text_emb (dit_dim), so `mola generate --text "..."` works without CLIP.
 * Documented in doc/text.md.
 *
 * Architecture: the T2M evaluator's text encoder (evaluator.h) with learned
 * word embeddings (GloVe is not available here) and an output of width
 * dit_dim:
 *   per token word_emb[id] (word_dim) + Linear(15 -> word_dim)(POS one-hot)
 *   -> Linear(word_dim -> Ht) -> BiGRU(Ht, learned h0) over sos, <= 20
 *   words, eos -> [h_fwd | h_bwd] (2Ht) -> Linear(2Ht -> Ht) -> LayerNorm
 *   -> LeakyReLU 0.2 -> Linear(Ht -> dit_dim)
 * It is trained contrastively against a small motion encoder (train_match.h,
 * `mola train-text`); only the text side is kept in the model file.
 *
 * In a model file (safetensors, next to vae.* / denoiser.*):
 *   text_encoder.word_emb                   (vocab, word_dim)
 *   text_encoder.pos_emb.weight / .bias     (word_dim, 15) / (word_dim)
 *   text_encoder.input_emb.weight / .bias   (Ht, word_dim) / (Ht)
 *   text_encoder.hidden                     (2, 1, Ht)
 *   text_encoder.gru.{weight_ih,weight_hh,bias_ih,bias_hh}_l0[_reverse]
 *   text_encoder.output_net.{0,1,3}.{weight,bias}
 * (the evaluator's state-dict names), metadata "vocab" = JSON array of the
 * vocab words in row order ("unk", "sos", "eos" first) and "text_encoder" =
 * {"word_dim":W,"pos_dim":15,"hidden":Ht,"dim":D,"max_tokens":22}.
 */
#ifndef MOLA_TEXTENC_H
#define MOLA_TEXTENC_H

#include "evaluator.h"
#include "io/io.h"
#include "text.h"

typedef struct mola_textenc {
    /* An evaluator whose motion side is a 1-wide placeholder: only the
     * text_encoder.* tensors and word_vectors (= text_encoder.word_emb) are
     * used, through evaluator_text_forward. */
    evaluator ev;
} mola_textenc;

/* The evaluator config of a text encoder: the text sizes given, the motion
 * side 1 wide (unused), coemb = dim, max_tokens 22. */
void textenc_config(evaluator_config *c, int word_dim, int hidden, int dim, int vocab);

/* Load from an open model file: every tensor above (shapes consistent with
 * the "text_encoder" metadata and dim == dit_dim), the vocab JSON (one
 * string per word_emb row, "unk", "sos", "eos" at 0..2, no duplicates).
 * Errors "PATH: ..." naming the tensor or key. */
int textenc_load_st(mola_textenc *te, const safetensors *st, int dit_dim);
/* Add the tensors and the two metadata entries of the text side of ev
 * (which must hold word_vectors and vocab_words) to a writer. */
int textenc_write(st_writer *w, const evaluator *ev);
void textenc_free(mola_textenc *te);

/* Token ids of a caption: tokenised with text_tokenize (or given tokens),
 * sos, up to max_tokens-2 words, eos, padded with unk; ids and pos
 * (max_tokens).  Words missing from the vocabulary become unk / OTHER;
 * their names are written to unknown (comma-separated, NUL-terminated,
 * size n_unknown, may be NULL) and their count returned in *n_unk.
 * Returns the sequence length (tokens before the padding). */
int textenc_sequence(int *ids, int *pos, const evaluator *ev, const text_token *tok, int n_tok, int *n_unk,
                     char *unknown, size_t n_unknown);

/* text_emb (dim) of one caption; unknown words: one warning on stderr
 * naming them (not an error). */
int textenc_encode(const mola_textenc *te, float *text_emb, const char *caption);

#endif
