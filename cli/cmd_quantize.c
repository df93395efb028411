/* cmd_quantize.c — `mola quantize --model M.safetensors --calib DIR --out M.q8
 * [--emit-c DIR] [--max-clips N] [--dit-clips N] [--dit-steps S] [--vae-only]
 * [--dit-act-bits 8|16] [--no-encoder] [--no-bias-correction] [--no-gptq] [--no-text]`
 * (doc/fixed-point.md "Calibration"): calibrate the float model on the motions of a
 * HumanML3D-format folder (the denoiser: guided DDIM runs of S steps on the
 * latents and captions of the first N clips) and write the integer model
 * (doc/fixed-point.md "The .q8 file"); --emit-c also writes DIR/mola_q8.{h,c},
 * the same bytes as a const array for flash.  --no-encoder leaves the VAE
 * encoder's records out (the deployable generation + editing image, parts
 * MOLA_Q8_PART_VAE_DECODER): the same calibration, the other records byte for
 * byte the same.  The built-in text encoder of the float model, when it has one,
 * becomes the part MOLA_Q8_PART_TEXT (doc/fixed-point.md "The integer text
 * encoder"); --no-text leaves it out. */
#include <stdlib.h>

#include "infer/model.h"
#include "../quant/quantize.h"
#include "io/util.h"
#include "cli.h"

int cmd_quantize(int argc, char **argv)
{
    const char *model = NULL, *calib = NULL, *out = NULL, *emit = NULL;
    long max_clips = 200, dit_clips = 16, dit_steps = 50, act_bits = 16;
    int vae_only = 0, no_encoder = 0, no_bc = 0, no_gptq = 0, no_text = 0;
    cli_opt opts[] = {
        { "--model", OPT_STR, &model, 0, 0, 0, NULL },
        { "--calib", OPT_STR, &calib, 0, 0, 1, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--emit-c", OPT_STR, &emit, 0, 0, 0, NULL },
        { "--max-clips", OPT_INT, &max_clips, 1, 100000, 0, NULL },
        { "--dit-clips", OPT_INT, &dit_clips, 1, 100000, 0, NULL },
        { "--dit-steps", OPT_INT, &dit_steps, 1, MOLA_T_TRAIN, 0, NULL },
        { "--vae-only", OPT_FLAG, &vae_only, 0, 0, 0, NULL },
        { "--dit-act-bits", OPT_INT, &act_bits, 8, 16, 0, NULL },
        { "--no-encoder", OPT_FLAG, &no_encoder, 0, 0, 0, NULL },
        { "--no-bias-correction", OPT_FLAG, &no_bc, 0, 0, 0, NULL },
        { "--no-gptq", OPT_FLAG, &no_gptq, 0, 0, 0, NULL },
        { "--no-text", OPT_FLAG, &no_text, 0, 0, 0, "leave the built-in text encoder out of the .q8" },
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0]))) return 2;
    if (act_bits != 8 && act_bits != 16) {
        mola_error("--dit-act-bits: %ld, expected 8 or 16", act_bits);
        return 2;
    }
    if (vae_only && no_encoder) { /* before loading the model: a usage error */
        mola_error("--no-encoder and --vae-only: a --vae-only file (the VAE alone) always holds the encoder");
        return 2;
    }
    if (!model) model = cli_default_model();
    mola_model m;
    if (mola_model_load(&m, model, 0)) return 2;
    uint8_t *img = NULL;
    size_t n = 0;
    int rc = 2;
    mola_quantize_opts qo = { calib, max_clips, 0, (int)dit_clips, (int)dit_steps, vae_only, (int)act_bits,
                              no_encoder, no_bc, no_gptq, no_text };
    if (mola_quantize(&m, &qo, &img, &n)) goto done;
    /* the image must parse before it is written */
    fxq_model q;
    const char *err = fxq_model_parse(&q, img, n);
    if (err) {
        mola_error("%s: internal error, the image does not parse: %s", out, err);
        goto done;
    }
    if (mola_write_file(out, img, n)) goto done;
    if (emit && mola_q8_emit_c(img, n, emit)) goto done;
    rc = 0;
done:
    free(img);
    mola_model_free(&m);
    return rc;
}
