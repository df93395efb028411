/* model.h — the integer MoLA model, every stage of the integer pipeline:
 *   the .q8 container, parsed in place from a byte buffer, no malloc (fixed/model.c);
 *   the integer VAE, encode and decode (fixed/vae.c);
 *   normalisation and recover_from_ric in integers (fixed/motion.c);
 *   the integer denoiser, classifier-free guidance, DDIM and the whole
 *   generation (fixed/dit.c, fixed/sampler.c);
 *   editing: the control loss, its gradient and the guided sampler with time
 *   travel (fixed/edit.c, fixed/edit_sample.c).
 *
 * C99, no floating point.  The layer lists are the ones of arch/mola_arch.h
 * (mola_arch_vae_encoder / _heads / _decoder): the parser walks them and takes
 * the records of the file in that order, so ref/infer/vae.c and fixed/vae.c read
 * side by side.  Format: doc/fixed-point.md "The .q8 file".
 *
 * Number formats (doc/fixed-point.md "Number formats"):
 *   activations inside the VAE  s16 (channels, time), symmetric, one scale per tensor
 *   weights                     w8 per output channel, int64 bias (scale S_in*S_w[o])
 *   latents                     int32 Q16 (the sampler's format)
 *   motion out                  s16 per channel, symmetric; real value
 *                               = q * scale[c] (dequantised by the caller)
 */
#ifndef MOLA_FIXED_MODEL_H
#define MOLA_FIXED_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "fixed_kernels.h"
#include "mola_arch.h"

/* The .q8 image is used in place: its int16 / int32 / int64 arrays are read as the
 * target's own integers, so the target must be little-endian (doc/porting.md
 * "Little-endian"); a big-endian one would compute other integers without a word. */
#if defined(__BYTE_ORDER__) && defined(__ORDER_LITTLE_ENDIAN__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "fixed/ reads the little-endian .q8 image in place: a big-endian target needs a byte-swapped copy"
#endif

#define MOLA_Q8_MAGIC "MOLAQ8\r\n" /* 8 bytes at offset 0 */
#define MOLA_Q8_VERSION 3           /* 3: the parts with their CRC-32s; versions 2 and 1 still load */
#define MOLA_Q8_VERSION_NO_CRC 2    /* VAE + denoiser, no part table, no CRC (read, never written) */
#define MOLA_Q8_VERSION_VAE_ONLY 1  /* the VAE alone, the layout before the denoiser (read, never written) */
#define MOLA_Q8_HEADER_BYTES 128
/* Version 3: the part table follows the header (doc/fixed-point.md "The .q8 file",
 * "Integrity"): at 128 + 8 i, for each part i of MOLA_Q8_N_PARTS in file order,
 * {u32 bytes, u32 CRC-32 of those bytes}; zeros to 252; at 252 the CRC-32 of bytes
 * 0..251 (the header and the table).  The records start at 256. */
#define MOLA_Q8_PART_TABLE_BYTES 128
#define MOLA_Q8_N_PARTS 5           /* statistics, encoder, decoder, denoiser, text (in file order) */
#define MOLA_Q8_HEADER_CRC_AT 252
#define MOLA_Q8_ALIGN 16           /* every record and the buffer itself */
#define MOLA_Q8_PARAMS 32          /* int32 scalars of one layer record */
/* Parts mask bit of a .q8 (version 2) without the VAE encoder's records
 * (`mola quantize --no-encoder`): the VAE decoder alone, in place of
 * MOLA_PART_VAE (1, both halves).  Generation and editing need the decoder and
 * the denoiser only, so this is the deployable image (doc/fixed-point.md
 * "The .q8 file").  arch/mola_arch.h's MOLA_PART_* are 1, 2, 4. */
#define MOLA_Q8_PART_VAE_DECODER 8
/* Parts mask bit of the built-in text encoder (version 3, with the denoiser): its
 * records follow the denoiser's, part 4 of the part table (doc/fixed-point.md
 * "The integer text encoder"). */
#define MOLA_Q8_PART_TEXT 16

/* A real positive scale as a Q31 mantissa and an exponent:
 * S = m * 2^(e - 31), m in [2^30, 2^31) (or 0 for a zero scale).  Only the
 * float boundary (cli/) turns it into a number. */
typedef struct {
    int32_t m, e;
} fxq_scale;

/* One quantised convolution on s16 activations (zp 0, padding = real 0):
 * out = clamp(mbqm64(acc + bias[o], mult[o], shift[o]), act_min, act_max),
 * acc = sum x * w in int64; weight (Cout, Cin, K) w8, bias (Cout) int64 of
 * scale S_in * S_w[o]; the output is s16 (act range within int16) or, for
 * the encoder heads, int32 Q16. */
typedef struct {
    const int8_t *w;
    const int64_t *bias;
    const int32_t *mult, *shift; /* (Cout) */
    int32_t act_min, act_max;
} fxq_conv;

/* ACT on s16, same scale in and out: ReLU max(x, 0), or LeakyReLU
 * x >= 0 ? x : mbqm(x, m_neg, e_neg) with (m_neg, e_neg) = 0.01. */
typedef struct {
    int32_t leaky, m_neg, e_neg;
} fxq_act;

/* Residual add on s16 (add_s16, TFLM form, left_shift 15). */
typedef struct {
    int32_t a_m, a_e, b_m, b_e, out_m, out_e;
} fxq_add;

/* One op of an arch layer list with its integer parameters. */
typedef struct {
    mola_op op;
    fxq_conv conv;   /* CONV1D; RESBLOCK: conv1 (k3) */
    fxq_conv conv2;  /* RESBLOCK: conv2 (k1) */
    fxq_act act;     /* ACT; RESBLOCK: the act before conv1 */
    fxq_act act2;    /* RESBLOCK: the act before conv2 */
    fxq_add add;     /* RESBLOCK: x + conv2(...) */
} fxq_layer;

/* A head / output conv whose output scale is per channel (the per-channel
 * multiplier of the conv gives it for free). */
typedef struct {
    fxq_layer l;              /* a CONV1D */
    const int32_t *scale_m;   /* (Cout) real scale of the output: scale_m * 2^(scale_e - 31) */
    const int32_t *scale_e;
} fxq_head;

/* ---- the integer denoiser's parameters (fixed/dit.c; doc/fixed-point.md
 * "The integer denoiser").  Every activation is s16 (zp 0, one scale per
 * tensor), weights w8 per output channel, accumulators int64. */
#define MOLA_Q8_MAX_DIT_DEPTH 16 /* blocks a .q8 may hold (the official model has 9) */
#define MOLA_T_SCHEDULE MOLA_T_TRAIN

/* out (N, Dout) = clamp(mbqm64(sum_i x[n,i] w[o,i] + bias[o], mult[o], shift[o])) on s16 x:
 * linear_s16 of fixed_kernels.h.  bias NULL for the bias-free layers of the model. */
typedef struct {
    const int8_t *w;             /* (Dout, Din) w8 */
    const int64_t *bias;         /* (Dout) of scale S_in * S_w[o], or NULL */
    const int32_t *mult, *shift; /* (Dout) */
} fxq_linear;

/* layernorm_s16: gamma (D) int16, beta (D) int64 (scale S_gamma / 4096). */
typedef struct {
    const int16_t *gamma;
    const int64_t *beta;
    int32_t eps_q, mult, shift;
} fxq_ln;

/* SiLU on s16 (no table: 2^16 entries would not fit): e = 2^(t/2^16) with
 * t = mbqm(-x, t_m, t_e) = -x S_x log2(e) in Q16, sigmoid = 2^31 / (2^16 + e) in
 * Q15, y = mbqm(x * sigmoid, y_m, y_e), (y_m, y_e) = S_x / (2^15 S_y). */
typedef struct {
    int32_t t_m, t_e, y_m, y_e;
} fxq_silu;

/* One transformer block (spec Stage 2 item 7). */
typedef struct {
    fxq_ln ln1;            /* pre_norm: x (S_x) -> h s16 (S_h1) */
    fxq_linear qkv;        /* (3D, D), no bias: q, k, v each at its own scale (per-channel multipliers) */
    int32_t sm_m, sm_e;    /* softmax: S_q S_k 2^FXQ_SCORE_SHIFT / sqrt(head_dim) * log2(e) * 2^16 */
    int32_t av_m, av_e;    /* sum_j P_ij v_j (P Q15) -> attention out s16: S_v / (2^15 S_att) */
    fxq_linear out;        /* to_out (D, D), no bias */
    fxq_add add1;          /* x + to_out(...) -> S_x1 */
    fxq_ln ln2;            /* ff_norm */
    fxq_linear ff_in;      /* (2H, D) + bias: value a (S_a) then gate g (S_g) */
    fxq_silu sw;           /* the gate's sigmoid (t_m, t_e); y_m, y_e = S_a S_g / S_sw */
    fxq_linear ff_out;     /* (D, H) + bias */
    fxq_add add2;          /* x + ff(...) -> S_x2 */
} fxq_dit_block;

/* Attention logits: the int64 dot products of s16 q and k are shifted right by
 * this many bits (RDBPOT) into int32 before the softmax (|q.k| < head_dim 2^30). */
#define FXQ_SCORE_SHIFT 8
/* P[0] of the denoiser's parameter records (after the VAE's op kinds). */
#define FXQ_DIT_KIND_GLOBAL 16
#define FXQ_DIT_KIND_BLOCK 17

typedef struct {
    int32_t text_m, text_e;     /* text_emb Q16 -> s16: mbqm(x, text_m, text_e) = x / (S_text 2^16) */
    int32_t z_m, z_e;           /* z_t Q16 -> s16 (S_z) */
    const int32_t *fourier_q26; /* (F) learned frequencies, Q26 */
    const uint32_t *rot_inc;    /* (R/2) rotary phase increments inv_freq / 2 pi, Q32 turns */
    const int32_t *sqrt_ab_q30, *sqrt_1mab_q30, *inv_sqrt_ab_q26; /* (1000) the noise schedule */
    fxq_linear t1, t2;          /* to_timestep_embed: (D, 2F) + b, (D, D) + b; Fourier in Q15 */
    fxq_silu t_silu;
    fxq_linear g1, g2;          /* to_global_embed: (D, D), (D, D), no bias */
    fxq_silu g_silu;
    fxq_add glob_add;           /* g + temb -> the residual stream scale S_x0 */
    fxq_linear proj_in;         /* (D, Z): project_in (I + preprocess_conv), folded by the quantiser */
    fxq_dit_block blocks[MOLA_Q8_MAX_DIT_DEPTH];
    fxq_linear proj_out;        /* (Z, D): (I + postprocess_conv) project_out, folded; output int32 Q16 */
} fxq_dit;

/* ---- the integer text encoder (fixed/textenc.c; ref/text/textenc.h, the T2M
 * evaluator's text side): tokens (word ids, POS classes) -> text_emb (dit_dim) Q16.
 *   x_t (W) s16 at S_x = word_tab[id] + pos_tab[pos]       word vectors + pos_emb (bias folded)
 *   gi (3H) s16 Q11  = gi[d](x_t)                          input_emb folded into W_ih
 *   h (H) s16 Q15, from h0[d], gru_step_s16 over the tokens (d = 1: backwards)
 *   [h_fwd | h_bwd] -> lin1 (H) s16 -> LayerNorm -> LeakyReLU 0.2 -> lin2 (D) Q16 */
#define MOLA_Q8_MAX_TEXT_HIDDEN 256 /* H a .q8 may hold (the built-in encoder has 96) */
#define MOLA_Q8_MAX_TEXT_TOKENS 64  /* max_tokens (sos + words + eos; the built-in 22) */
#define FXQ_TEXT_KIND 18            /* P[0] of the text part's parameter record */
typedef struct {
    int vocab, word_dim, pos_dim, hidden, max_tokens;
    const char *words;          /* vocab NUL-terminated words, row order ("unk", "sos", "eos" first) */
    size_t words_bytes;
    const int16_t *word_tab;    /* (vocab, W) at S_x */
    const int16_t *pos_tab;     /* (pos_dim, W) at S_x: pos_emb.weight column + pos_emb.bias */
    const int16_t *h0;          /* (2, H) Q15: the learned initial states */
    fxq_linear gi[2], gh[2];    /* per direction: (3H, W) + b -> Q11; (3H, H) + b_hh -> Q11 */
    int32_t sig_m, sig_e, tanh_m, tanh_e;
    fxq_linear lin1;            /* (H, 2H) + b, input Q15 -> s16 */
    fxq_ln ln;                  /* LayerNorm (H) */
    int32_t leaky_m, leaky_e;   /* LeakyReLU 0.2 */
    fxq_linear lin2;            /* (D, H) + b -> Q16 text_emb */
} fxq_text;

typedef struct {
    mola_config cfg;
    int parts;                    /* MOLA_PART_VAE (| MOLA_PART_DENOISER, version 2), or
                                     MOLA_Q8_PART_VAE_DECODER (| MOLA_PART_DENOISER): no encoder */
    int version;                  /* of the file: 1, 2 or 3 */
    size_t records_at;            /* first record: 128 (versions 1, 2), 256 (3: header + part table) */
    /* Version 3: the CRC-32 of each part as the part table gives it (statistics,
     * encoder, decoder, denoiser, text); crc_checked 1 when the parser computed
     * and compared them (0: a version 1 / 2 file, or fixed/ built with
     * -DFXQ_SKIP_CRC, the device's boot-time option). */
    uint32_t part_crc[MOLA_Q8_N_PARTS];
    int crc_checked;
    fxq_dit dit;                  /* valid when parts & MOLA_PART_DENOISER */
    fxq_text text;                /* valid when parts & MOLA_Q8_PART_TEXT */
    size_t text_bytes;            /* the text part's record bytes (0 without it) */
    int n_enc, n_dec;             /* n_enc 0: no encoder in the file (MOLA_Q8_PART_VAE_DECODER) */
    fxq_scale enc_in_scale;       /* encoder input s16 (Cin, T): real = q * S (the float boundary quantises) */
    fxq_layer enc[MOLA_MAX_OPS];  /* trunk (mola_arch_vae_encoder) */
    fxq_head enc_mu, enc_logvar;  /* heads: output int32 Q16 directly */
    int32_t dec_in_m, dec_in_e;   /* latent Q16 -> s16: mbqm(z, m, e) */
    fxq_layer dec[MOLA_MAX_OPS];  /* all but the last op of mola_arch_vae_decoder */
    fxq_head dec_out;             /* the decoder's last conv, s16 per-channel output scales */
    int32_t flag_end_q;           /* flag rule: raw flag q <= flag_end_q  <=>  sigmoid(raw) <= 0.999 */
    const int32_t *mean_q16, *std_q16; /* (n_feats) normalisation statistics, Q16 */
    size_t weight_bytes;          /* bytes after the header: weights, biases, multipliers, tables */
    size_t file_bytes;
    /* The flash split of the records (record headers and padding included):
     * stats_bytes + enc_bytes + dec_bytes + dit_bytes = weight_bytes; enc_bytes
     * is 0 without the encoder, dit_bytes 0 without the denoiser. */
    size_t stats_bytes, enc_bytes, dec_bytes, dit_bytes;
} fxq_model;

/* Parse a .q8 image in place: buf (n bytes, MOLA_Q8_ALIGN-aligned, little-endian
 * host) must outlive m.  Returns NULL, or a static message naming the first
 * problem (bad magic, version, rounding id, config, truncated or misordered
 * record, out-of-range zero point / shift / clamp).  No allocation. */
const char *fxq_model_parse(fxq_model *m, const uint8_t *buf, size_t n);
/* The names of the parts in the error messages ("part decoder: CRC mismatch"):
 * i in [0, MOLA_Q8_N_PARTS) in file order, MOLA_Q8_N_PARTS = "header". */
const char *fxq_part_name(int i);
/* Make img (n bytes: the 128-byte header with version 3, the zero part table,
 * the records) a sealed version-3 image: write part_bytes[MOLA_Q8_N_PARTS]
 * (each part's record bytes, 0 for an absent part; they must add up to
 * n - 256) and every part's CRC-32 into the table, then the header's CRC.
 * The quantiser calls it last; a test that patches a record calls it again to
 * reach the checks behind the CRCs.  Returns 0, -1 when the sizes do not add up. */
int fxq_model_seal(uint8_t *img, size_t n, const uint32_t *part_bytes);

/* ---- the integer text encoder (fixed/textenc.c) ----------------------------
 * text_emb (dit_dim) Q16 of one token sequence: ids, pos (n) the word indices and
 * POS classes of sos, the words, eos (ref/text/textenc.c textenc_sequence makes them;
 * n in [1, max_tokens], no padding), as the float encoder's evaluator_text_forward_ids.
 * Returns 0, -1 on bad sizes / ids / no text part / arena too small. */
#define FXQ_HAVE_TEXT_ENCODER 1 /* programs built before the text part existed test for it */
size_t fxq_text_arena_size(const fxq_model *m);
int fxq_text_encode(const fxq_model *m, int32_t *text_q16, const int32_t *ids, const int32_t *pos, int n,
                    void *arena, size_t arena_bytes);
/* The word index of word in the text part's vocabulary, or -1. */
int fxq_text_word_index(const fxq_model *m, const char *word);

/* ---- the integer VAE (fixed/vae.c) -------------------------------------- */

/* Bytes of arena the decoder needs for L latent frames / the encoder for T
 * motion frames (three s16 activation buffers of the largest inner tensor;
 * the decoder's output goes straight to the caller's motion buffer). */
size_t fxq_decode_arena_size(const fxq_model *m, int L);
size_t fxq_encode_arena_size(const fxq_model *m, int T);
/* 1 when the file holds the VAE encoder (parts has MOLA_PART_VAE), 0 for an
 * encoder-less (--no-encoder) image. */
int fxq_has_encoder(const fxq_model *m);

/* Decoder: latent (Z, L) Q16 -> motion (4L, C) s16, C = n_feats + 1, per-channel
 * symmetric (real = q * dec_out scale[c]); the flag channel is the raw
 * (pre-sigmoid) output.  arena: fxq_decode_arena_size(m, L) bytes, 16-aligned.
 * Returns 0, -1 on bad sizes. */
int fxq_vae_decode(const fxq_model *m, int16_t *motion, const int32_t *latent_q16, int L, void *arena,
                   size_t arena_bytes);
/* Encoder: motion (T, Cm) s16 quantised with enc_in_scale (q = round(x / S)), all motion
 * channels (the encoder picks mola_enc_channel) -> mu, logvar (Z, T/4) Q16
 * (logvar may be NULL).  arena: fxq_encode_arena_size(m, T).  -1 on bad sizes
 * or when m has no encoder (fxq_has_encoder). */
int fxq_vae_encode(const fxq_model *m, int32_t *mu_q16, int32_t *logvar_q16, const int16_t *motion, int T,
                   void *arena, size_t arena_bytes);
/* The flag rule of forward_decoder_clip on a decoded s16 motion (4L = T frames):
 * first frame whose raw flag q <= flag_end_q, else T - 1; at least min_frames, at most T. */
int fxq_flag_length(const fxq_model *m, const int16_t *motion, int T);

/* The layers as kernel parameters (fixed/vae.c; fixed/edit.c runs the same convs):
 * the fx_act_kind of an ACT (NULL: FX_ACT_NONE), the conv1d_s16 parameters of a conv
 * with the activation a fused on its output (NULL: none; dense output), and the ACT op
 * that follows conv layer i of ls[0..n) (run fused on its output), or NULL. */
int fxq_act_kind(const fxq_act *a);
fx_conv1d_params fxq_conv_params(const fxq_conv *c, int K, int stride, int pad, int dil, const fxq_act *a);
const fxq_act *fxq_fused_act(const fxq_layer *ls, int n, int i);

/* ---- motion (fixed/motion.c) --------------------------------------------- */

/* joints (T, J, 3) Q16 metres from de-normalised feats (T, n_feats) Q16: the
 * integer recover_from_ric (ref/infer/motion.h), yaw through fx_sin_q15/fx_cos_q15.
 * Other shapes zero the output (as the float one). */
void fxq_recover_from_ric(int32_t *joints, const int32_t *feats, int T, int J, int n_feats);
/* feats (T, n_feats) Q16 = norm (T, C_in) Q16 * std + mean (the model's Q16 statistics). */
void fxq_denormalize(int32_t *feats, const int32_t *norm, const fxq_model *m, int T, int C_in);


/* ---- the integer denoiser, CFG and DDIM (fixed/dit.c, fixed/sampler.c) -----
 * Contract shared by the integer generation and editing paths.
 * The denoiser's records follow the VAE's in a .q8 of version 2 whose parts
 * mask has MOLA_PART_DENOISER (the layout: doc/fixed-point.md "The .q8 file");
 * its fields live in fxq_model (fxq_dit, filled by fxq_model_parse).
 *   latent z, eps, noise      int32 Q16 (Z, L), as the kernels_sched.c kernels
 *   text_emb                  int32 Q16 (dit_dim): the conditioning vector,
 *                             quantised at the float boundary (NULL: the
 *                             unconditional pass, exactly the float's zero text)
 *   cfg scale s               Q16 (11 -> 720896); s == 1<<16 runs one pass
 * Same seed, same initial noise as ref/infer/sampler.c (mola_randn_q16 of arch/).
 */

/* Bytes of arena for one denoiser call / one guided call on L latent frames. */
size_t fxq_dit_arena_size(const fxq_model *m, int L);
/* eps (Z, L) Q16 = denoiser(z (Z, L) Q16, t in [0, 999], text_emb (D) Q16 or NULL).
 * Returns 0, -1 on bad sizes / no denoiser in m / arena too small. */
int fxq_dit_forward(const fxq_model *m, int32_t *eps_q16, const int32_t *z_q16, int t, const int32_t *text_q16,
                    int L, void *arena, size_t arena_bytes);
/* Classifier-free guidance (spec "Classifier-free guidance", Eq. 17):
 * eps = eps_u + s (eps_c - eps_u) through cfg_q16; the two passes run one
 * after the other in the same arena (RAM over speed). */
int fxq_dit_guided(const fxq_model *m, int32_t *eps_q16, const int32_t *z_q16, int t, const int32_t *text_q16,
                   int32_t cfg_q16, int L, void *arena, size_t arena_bytes);
/* The noise schedule at timestep t in [0, 999] from the model's tables:
 * sqrt(alpha_bar_t) Q30, sqrt(1 - alpha_bar_t) Q30, 1/sqrt(alpha_bar_t) Q26. */
void fxq_schedule(const fxq_model *m, int t, int32_t *sqrt_ab_q30, int32_t *sqrt_1mab_q30, int32_t *inv_sqrt_ab_q26);
/* Guided DDIM (trailing timesteps, eta 0, arch mola_ddim_timesteps):
 * latent (Z, L) Q16 holds the initial noise on entry and z_0 on return. */
size_t fxq_sample_arena_size(const fxq_model *m, int L);
int fxq_sample(const fxq_model *m, int32_t *latent_q16, const int32_t *text_q16, int L, int steps, int32_t cfg_q16,
               void *arena, size_t arena_bytes);
/* Whole generation: noise from mola_rng seeded with seed (or init_q16 when not
 * NULL), fxq_sample, fxq_vae_decode -> motion (4L, n_feats+1) s16 as
 * fxq_vae_decode's; latent_q16 (Z, L) receives z_0.  The generation arena
 * (at most 256 KiB for the bundled model: doc/porting.md) is fxq_generate_arena_size. */
size_t fxq_generate_arena_size(const fxq_model *m, int L);
int fxq_generate(const fxq_model *m, int16_t *motion, int32_t *latent_q16, const int32_t *text_q16, int L, int steps,
                 int32_t cfg_q16, uint64_t seed, const int32_t *init_q16, void *arena, size_t arena_bytes);


/* ---- integer editing (fixed/edit.c): Algorithm 1 in integers ---------------
 * The twin of ref/infer/edit.h (same loss, same sampler, same r_t semantics, the
 * time-travel noise from the same shared generator).
 *   control (N, J, 3) int32 Q16 metres, 0 = free (the release's mask rule)
 *   grad    (Z, L)    int32 Q16 of dL/dz0 (the format chosen and documented
 *                     in doc/fixed-point.md "Editing in integers")
 *   rho_t   the step size of mola_edit_step_size in Q16 (edit_scale_q16). */
size_t fxq_edit_arena_size(const fxq_model *m, int L, int N);
/* Control loss (*loss_q16: metres Q16, summed over constrained entries; may be
 * NULL) and its gradient (grad_q16 may be NULL) at the clean latent z0 (Z, L). */
int fxq_edit_loss_grad(const fxq_model *m, int32_t *grad_q16, int64_t *loss_q16, const int32_t *z0_q16,
                       const int32_t *control_q16, int L, int N, void *arena, size_t arena_bytes);
/* Guided sampling in place (latent: the initial noise in, z_0 out).
 * repeats [steps] r_t >= 1 or NULL (all 1); step_mode MOLA_STEP_* of arch/mola_arch.h
 * (0 quadratic, 1 constant); rng supplies the time-travel noise. */
int fxq_edit_sample(const fxq_model *m, int32_t *latent_q16, const int32_t *text_q16, int L,
                    const int32_t *control_q16, int N, int steps, int32_t cfg_q16, int32_t edit_scale_q16,
                    int step_mode, const int *repeats, mola_rng *rng, void *arena, size_t arena_bytes);

#endif
