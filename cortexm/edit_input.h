/* edit_input.h — the fixed inputs of the editing program (cortexm/edit_main.c).
 * edit_input.c is written by cortexm/edit_data.sh (tools/edit_input_to_c.py) from the runs
 * of `mola edit --model M.q8 --raw-out` on the host, so the device program and the CLI edit
 * with the same text embedding, controls, seed, steps, guidance and edit scale. */
#ifndef MOLA_EDIT_INPUT_H
#define MOLA_EDIT_INPUT_H

#include <stdint.h>

typedef struct {
    const char *name;         /* the control ("zigzag", "inbetween"): the line ok NAME-edit-TARGET */
    const int32_t *control;   /* (N, J, 3) Q16 metres, 0 = free (the CLI's float boundary) */
    int N, J;                 /* motion frames, joints */
    int L;                    /* latent frames of N (mola_latent_frames) */
    uint32_t host_checksum;   /* FNV-1a of mola edit --raw-out's latent, motion and joints */
} edit_run;

extern const int32_t edit_text_q16[]; /* (dit_dim) text embedding, Q16 */
extern const int edit_text_n;         /* dit_dim */
extern const int edit_steps;          /* DDIM steps */
extern const int32_t edit_cfg_q16;    /* guidance scale, Q16 */
extern const uint32_t edit_seed;      /* seed of the initial latent (mola_rng, then time travel) */
extern const int32_t edit_scale_q16;  /* edit scale s, Q16 (rho_t quadratic, one repeat a step) */
extern const int edit_n_runs;
extern const edit_run edit_runs[];

#endif
