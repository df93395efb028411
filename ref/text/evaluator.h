/* evaluator.h — the T2M evaluator (Guo et al. 2022, text-to-motion
 * networks/modules.py), forward pass: text and motion features of width
 * `coemb` (512) on which the metrics (metrics.h) are computed.
 * doc/model.md "Evaluator networks".
 *
 *   movement encoder  motion (T, dim_pose) -> Conv1d(k4 s2 p1) -> LeakyReLU 0.2
 *                     -> Conv1d(k4 s2 p1) -> LeakyReLU 0.2 -> per-frame Linear
 *                     : (T/4, movement_latent)   (Dropout is identity at eval)
 *   motion encoder    Linear(latent -> H) -> BiGRU(H), learned h0, over
 *                     len // 4 steps -> [h_fwd | h_bwd] (2H) -> Linear(2H -> H)
 *                     -> LayerNorm -> LeakyReLU 0.2 -> Linear(H -> coemb)
 *   text encoder      per token word vector + Linear(pos_dim -> word_dim)(POS
 *                     one-hot) -> Linear(word_dim -> Ht) -> BiGRU(Ht), learned
 *                     h0, over cap_len tokens -> same head (2Ht -> Ht -> coemb)
 * GRU: PyTorch's, gates stacked r, z, n in weight_ih (3H, in) / weight_hh (3H, H):
 *   r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
 *   z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
 *   n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
 *   h' = (1 - z) * n + z * h
 * The backward direction reads a sequence of length S from position S-1 down
 * to 0 (pack_padded_sequence semantics: padding is never seen).
 *
 * Weights: a safetensors file whose tensor names are the official
 * checkpoint's state-dict names under the prefixes movement_encoder.,
 * motion_encoder. and text_encoder. (tools/convert_evaluator.py makes one
 * from text_mot_match/model/finest.tar), plus an optional "word_vectors"
 * (vocab, word_dim) table with its words in metadata "vocab" (one per line).
 * All sizes are read from the tensor shapes, so the official 21.7 M
 * evaluator and a small one share this code.
 *
 * Layout for training (a later task): all parameters live in one float
 * array `params` in evaluator_tensors() order, `w` points into it, so a
 * gradient array of the same size and an evaluator_weights view of it are
 * all a backward pass needs; the forward functions keep every intermediate
 * a backward pass reads in the *_acts structs.
 */
#ifndef MOLA_EVALUATOR_H
#define MOLA_EVALUATOR_H

#include <stddef.h>
#include <stdint.h>

#define EVAL_NAME_MAX 64
#define EVAL_LEAKY_SLOPE 0.2f
#define EVAL_LN_EPS 1e-5f
#define EVAL_MAX_BATCH 1024 /* items per forward call */

typedef struct {
    int dim_pose;        /* movement encoder input channels: 259 (T2M: 263 minus 4 foot contacts), 247 (KIT) */
    int movement_hidden; /* first conv's output channels, 512 */
    int movement_latent; /* second conv's and the per-frame Linear's width, 512 */
    int motion_hidden;   /* motion-encoder GRU hidden size H, 1024 */
    int word_dim;        /* word vector width, 300 (GloVe) */
    int pos_dim;         /* part-of-speech classes, 15 */
    int text_hidden;     /* text-encoder GRU hidden size Ht, 512 */
    int coemb;           /* width of both encoders' output, 512 */
    int unit_length;     /* frames per GRU step: 4 (two stride-2 convs) */
    int max_motion_len;  /* the conv input is zero-padded to this many frames: 196 */
    int max_tokens;      /* longest token sequence: 22 (sos + 20 words + eos) */
    int vocab;           /* rows of the word-vector table, 0 when the file has none */
} evaluator_config;

/* Official sizes (doc/model.md "Evaluator networks"): dataset 0 = HumanML3D (dim_pose 259), 1 = KIT (247); vocab 0. */
void evaluator_config_official(evaluator_config *c, int dataset);
/* NULL when consistent, else a static message naming the first bad field. */
const char *evaluator_config_check(const evaluator_config *c);

/* One GRU direction. */
typedef struct {
    float *w_ih; /* (3H, In) rows r, z, n */
    float *w_hh; /* (3H, H) */
    float *b_ih; /* (3H) */
    float *b_hh; /* (3H) */
} evaluator_gru;

/* The shared output head: Linear(2H -> H) -> LayerNorm(H) -> LeakyReLU -> Linear(H -> coemb). */
typedef struct {
    float *lin1_w, *lin1_b; /* (H, 2H), (H)        output_net.0 */
    float *ln_w, *ln_b;     /* (H), (H)            output_net.1 */
    float *lin2_w, *lin2_b; /* (coemb, H), (coemb) output_net.3 */
} evaluator_head;

typedef struct {
    /* movement_encoder. */
    float *conv1_w, *conv1_b; /* (movement_hidden, dim_pose, 4), (movement_hidden)        main.0 */
    float *conv2_w, *conv2_b; /* (movement_latent, movement_hidden, 4), (movement_latent) main.3 */
    float *mov_w, *mov_b;     /* (movement_latent, movement_latent), (movement_latent)    out_net */
    /* motion_encoder. */
    float *mot_in_w, *mot_in_b; /* (H, movement_latent), (H)  input_emb */
    evaluator_gru mot_gru[2];   /* gru.*_l0, gru.*_l0_reverse: In = H */
    float *mot_h0;              /* (2, 1, H) hidden: [forward, backward] initial states */
    evaluator_head mot_head;
    /* text_encoder. */
    float *pos_w, *pos_b;       /* (word_dim, pos_dim), (word_dim)   pos_emb */
    float *txt_in_w, *txt_in_b; /* (Ht, word_dim), (Ht)              input_emb */
    evaluator_gru txt_gru[2];   /* In = Ht */
    float *txt_h0;              /* (2, 1, Ht) hidden */
    evaluator_head txt_head;
    /* word vectors (not a trained parameter of the official model) */
    float *word_vectors; /* (vocab, word_dim) or NULL */
} evaluator_weights;

/* One entry of the tensor table. */
typedef struct {
    char name[EVAL_NAME_MAX]; /* "motion_encoder.gru.weight_hh_l0_reverse" */
    int ndim;
    int64_t shape[3];
    size_t offset; /* in floats, into the params array */
    size_t size;   /* floats */
} evaluator_tensor;

typedef struct {
    evaluator_config cfg;
    evaluator_weights w;    /* views into params */
    float *params;          /* every tensor, in evaluator_tensors() order */
    size_t n_params;        /* floats in params (word vectors included) */
    int n_tensors;
    evaluator_tensor *tensors;
    char *vocab_text;       /* the "vocab" metadata, '\n' turned into '\0' (NULL when absent) */
    char **vocab_words;     /* (vocab) pointers into vocab_text */
} evaluator;

/* The tensor table for a config: writes up to max entries to out (offsets
 * consecutive from 0), returns the total count (call with max 0 to size). */
int evaluator_tensors(const evaluator_config *c, evaluator_tensor *out, int max);
/* Parameters of the three networks (word vectors excluded): 21.7 M for the
 * official HumanML3D sizes. */
int64_t evaluator_param_count(const evaluator_config *c);
/* Point a weights struct into a params-shaped array (for gradients too). */
void evaluator_weights_view(evaluator_weights *w, const evaluator_config *c, float *params);

/* Allocate a zeroed evaluator of config c.  Errors: bad config, out of memory. */
int evaluator_init(evaluator *ev, const evaluator_config *c);
/* Load from a safetensors file: sizes from the tensor shapes (and metadata
 * "max_motion_len", "max_tokens", "unit_length" when present, else 196 / 22
 * / 4); every tensor required, F32, with exactly the expected shape
 * ("path: missing tensor X", "path: tensor X has shape ..., expected ...");
 * "word_vectors" and "vocab" optional (the vocab must have one line per row). */
int evaluator_load(evaluator *ev, const char *path);
/* Write ev atomically in the same format (metadata included). */
int evaluator_save(const evaluator *ev, const char *path);
void evaluator_free(evaluator *ev);
/* Row of `word` in the word-vector table, or -1 (also when there is no vocab). */
int evaluator_word_index(const evaluator *ev, const char *word);

/* ---- forward ---------------------------------------------------------- */

/* What a BiGRU direction leaves behind for a backward pass (B rows, S steps). */
typedef struct {
    float *xg;    /* (B, S, 3H) W_ih x_t + b_ih at every input position */
    float *hg;    /* (S, B, 3H) W_hh h + b_hh at every step */
    float *gates; /* (S, B, 3H) r, z, n after their nonlinearities */
    float *h;     /* (S + 1, B, H) state before step s (h[0] = h0); a row is frozen after its last step */
    float *hbuf;  /* (B, H) scratch: the states of the rows still running */
    float *gbuf;  /* (B, 3H) scratch: their W_hh h + b_hh */
} evaluator_gru_acts;

typedef struct {
    float *cat;  /* (B, 2H) [forward last state | backward last state] */
    float *lin1; /* (B, H) LayerNorm input */
    float *ln;   /* (B, H) LeakyReLU input */
    float *act;  /* (B, H) last Linear input */
} evaluator_head_acts;

/* Activations of one motion batch: capacity B motions of max_motion_len frames. */
typedef struct {
    int B;           /* capacity */
    int Tc;          /* conv input length = max_motion_len (even, multiple of 4) */
    int S;           /* GRU steps capacity = Tc / 4 */
    int steps[EVAL_MAX_BATCH]; /* GRU steps of the last batch (len // unit_length) */
    float *inp;      /* (B, dim_pose, Tc) zero-padded, channel-major */
    float *conv1;    /* (B, movement_hidden, Tc/2) before LeakyReLU */
    float *act1;     /* (B, movement_hidden, Tc/2) */
    float *conv2;    /* (B, movement_latent, Tc/4) before LeakyReLU */
    float *act2;     /* (B, Tc/4, movement_latent) after LeakyReLU, frame-major */
    float *movement; /* (B, Tc/4, movement_latent) movement encoder output */
    float *emb;      /* (B, Tc/4, H) input_emb output = GRU input */
    evaluator_gru_acts gru[2];
    evaluator_head_acts head;
    float *scratch;  /* conv1d im2col */
} evaluator_motion_acts;

typedef struct {
    int B;           /* capacity */
    int L;           /* tokens capacity = max_tokens */
    int steps[EVAL_MAX_BATCH]; /* cap_lens of the last batch */
    float *x;        /* (B, L, word_dim) word vector + pos_emb(one-hot) */
    float *emb;      /* (B, L, Ht) input_emb output = GRU input */
    evaluator_gru_acts gru[2];
    evaluator_head_acts head;
} evaluator_text_acts;

/* Allocate activations for batches of up to B (1..EVAL_MAX_BATCH) items. */
int evaluator_motion_acts_init(evaluator_motion_acts *a, const evaluator_config *c, int B);
void evaluator_motion_acts_free(evaluator_motion_acts *a);
int evaluator_text_acts_init(evaluator_text_acts *a, const evaluator_config *c, int B);
void evaluator_text_acts_free(evaluator_text_acts *a);

/* out (B, coemb) = motion features of B motions.
 * motion (B, T, Dm): normalised features (z-scored with the dataset's
 * statistics), Dm >= dim_pose, of which the first dim_pose channels are used
 * (for HumanML3D's 263 that drops the 4 foot contacts, as the official
 * wrapper's motions[..., :-4]); T <= max_motion_len.
 * lens (B): frames of each motion, unit_length <= lens[b] <= T.  Frames at
 * and after lens[b] are replaced by zeros and the input is zero-padded to
 * max_motion_len (the official loader pads with zeros to 196); the GRU runs
 * lens[b] // unit_length steps.  B <= a->B.  Results are in input order
 * (the official wrapper returns them sorted by length).
 * Errors: a length or size out of range ("motion 3: length 2 ..."). */
int evaluator_motion_forward(const evaluator *ev, evaluator_motion_acts *a, float *out, const float *motion,
                             const int *lens, int B, int T, int Dm);

/* out (B, coemb) = text features of B token sequences.
 * word_emb (B, L, word_dim): word vectors; pos_onehot (B, L, pos_dim): the
 * part-of-speech one-hots (any values are accepted: it is a Linear);
 * cap_lens (B): tokens of each text, 1 <= cap_lens[b] <= L <= max_tokens;
 * tokens at and after cap_lens[b] are ignored.  B <= a->B. */
int evaluator_text_forward(const evaluator *ev, evaluator_text_acts *a, float *out, const float *word_emb,
                           const float *pos_onehot, const int *cap_lens, int B, int L);

/* The same with token ids: word_ids (B, L) rows of the word-vector table
 * (in [0, vocab)), pos_ids (B, L) classes in [0, pos_dim).
 * Errors: no word-vector table, an id out of range. */
int evaluator_text_forward_ids(const evaluator *ev, evaluator_text_acts *a, float *out, const int *word_ids,
                               const int *pos_ids, const int *cap_lens, int B, int L);

#endif
