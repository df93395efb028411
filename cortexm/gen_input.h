/* gen_input.h — the fixed inputs of the whole-generation test program (cortexm/gen_main.c).
 * gen_input.c is written by cortexm/gen_data.sh (tools/gen_input_to_c.py) next to the
 * model's flash arrays (mola quantize --emit-c: mola_q8.h / mola_q8.c), so the device
 * program, the host builds of it and `mola generate --model M.q8 --raw-out` all run the
 * same generation. */
#ifndef MOLA_GEN_INPUT_H
#define MOLA_GEN_INPUT_H

#include <stdint.h>

extern const char gen_caption[];      /* the caption the text embedding was made from (report only) */
extern const int32_t gen_text_q16[];  /* (dit_dim) text embedding, Q16: floor(x * 2^16 + 0.5) of the float one */
extern const int gen_text_n;          /* dit_dim */
extern const int gen_L;               /* latent frames (motion frames 4 L) */
extern const int gen_steps;           /* DDIM steps */
extern const int32_t gen_cfg_q16;     /* guidance scale, Q16 */
extern const uint32_t gen_seed;       /* seed of the initial noise (mola_rng) */
extern const uint32_t gen_host_checksum; /* FNV-1a of mola generate --raw-out's latent and motion (0: not known) */

#endif
