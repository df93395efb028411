/* quantize.h — the quantiser: a float model + calibration data -> a .q8 image
 * (doc/fixed-point.md "The .q8 file", "Calibration").
 *
 * Float code (it lives in ref/): it runs the float VAE of ref/ on real
 * motions from a HumanML3D-format folder, records the range of every
 * activation tensor, and writes int8 per-output-channel weights, int32
 * biases, the double-rounding multipliers (round half away from zero,
 * tools/fixed_oracle.py:quantize_multiplier) and the zero points in the
 * order fixed/model.c parses them.
 */
#ifndef MOLA_QUANTIZE_H
#define MOLA_QUANTIZE_H

#include <stddef.h>
#include <stdint.h>

#include "../fixed/model.h"
#include "infer/model.h"

/* A real multiplier M >= 0 -> (q, e) with M = q * 2^(e - 31), q in [2^30, 2^31):
 * frexp, q = round(mantissa * 2^31) halves away from zero, q = 2^31 -> 2^30 and e + 1;
 * below e = -31 (or M = 0, NaN) -> (0, 0); above e = 30 saturates to (2^31 - 1, 30). */
void mola_quantize_multiplier(double M, int32_t *q, int32_t *e);
/* A real value as int32 Q16 at the float boundary of the integer engine:
 * floor(x * 2^16 + 0.5), saturated to the int32 range (text embeddings,
 * latents, controls and features handed to fixed/). */
int32_t mola_q16_of(double x);

/* The real value of a (q, e) pair: q * 2^(e - 31). */
double mola_q8_scale(int32_t q, int32_t e);

typedef struct {
    const char *calib_dir; /* HumanML3D-format folder (mola synth makes one) */
    long max_clips;        /* clips used for calibration (0 -> 200) */
    int verbose;
    int dit_clips;         /* clips the denoiser is calibrated on (0 -> 16; each costs 4 passes per step) */
    int dit_steps;         /* DDIM steps of the calibration runs (0 -> 50) */
    int vae_only;          /* 1: the VAE only (parts mask 1; written as version 3 since the CRCs) */
    int dit_act_bits;      /* 0 / 16: s16 activations in the denoiser; 8: int8 resolution (max/127) in
                              every non-residual tensor, to measure what s8 would cost (doc/fixed-point.md) */
    int no_encoder;        /* 1: leave out the VAE encoder's records (parts MOLA_Q8_PART_VAE_DECODER, version 2):
                              the deployable generation + editing image; the rest byte for byte as without */
    int no_bias_correction; /* 1: biases as rounded from the float model; 0 (default): bias correction,
                              b + (W - W_q) E[x] per output channel with E[x] from the calibration
                              (doc/fixed-point.md "Bias correction") */
    int no_gptq;            /* 1: the denoiser's weights rounded to nearest; 0 (default): GPTQ rounding
                              with the calibration's E[x x^T] (doc/fixed-point.md "Bias correction") */
    int no_text;            /* 1: leave out the built-in text encoder (part MOLA_Q8_PART_TEXT); 0: written
                              when the float model has one and the denoiser is quantised */
} mola_quantize_opts;

/* Calibrate m on the folder and serialise the .q8 image into *img (*n bytes,
 * malloc'd, 16-byte aligned).  -1 after mola_error (no clip, bad folder,
 * no_encoder with vae_only).  The calibration is the same with no_encoder (the
 * float encoder still makes the latents the decoder and denoiser see). */
int mola_quantize(const mola_model *m, const mola_quantize_opts *o, uint8_t **img, size_t *n);

/* Write DIR/mola_q8.h and DIR/mola_q8.c: the image as one
 * `const uint8_t mola_q8_model[]` 16-byte aligned array (flash) and its size. */
int mola_q8_emit_c(const uint8_t *img, size_t n, const char *dir);

/* --text on a .q8 (quant/q8_text.c): the caption's text_emb (dit_dim) Q16 from the
 * model's integer text encoder (ref/text/text.c's tokenizer, ref/text/textenc.c's sequence
 * rule with the .q8's vocabulary, fixed/textenc.c); the _f form as floats (q / 2^16,
 * exact; a new buffer).  Errors name the model ("carries no text encoder ..."). */
int mola_q8_text_embed(const fxq_model *q, const char *model, const char *caption, int32_t *text_q16);
int mola_q8_text_embed_f(const fxq_model *q, const char *model, const char *caption, float **emb);

/* Is this file a .q8 (by magic, not by name)?  1 yes, 0 no (or unreadable). */
int mola_is_q8(const char *path);

/* Read a .q8 file into a new 16-byte aligned buffer *buf (free()) and parse it
 * into q.  -1 after mola_error("PATH: <parser message>"). */
int mola_q8_load(const char *path, fxq_model *q, uint8_t **buf);

#endif
