/* main.c — `mola`, the command-line tool of both engines. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../fixed/fixed_kernels.h"
#include "io/util.h"
#include "cli.h"

static const cli_command commands[] = {
    { "info", cmd_info, "MODEL: config, parameter counts, memory needed" },
    { "encode", cmd_encode, "motion features (T, 264) -> latent mu (16, T/4)" },
    { "decode", cmd_decode, "latent (16, L) -> motion features (4L, 264)" },
    { "denoise", cmd_denoise, "one denoiser call, optionally classifier-free guided" },
    { "joints", cmd_joints, "normalised features -> joint positions (T, 22, 3) in metres" },
    { "generate", cmd_generate, "text -> motion: DDIM sampling, decoding, joints" },
    { "edit", cmd_edit, "guided generation towards a control signal (Algorithm 1)" },
    { "synth", cmd_synth, "write a procedural HumanML3D-format corpus" },
    { "import", cmd_import, "CMU ASF/AMC or BVH mocap -> HumanML3D features" },
    { "features", cmd_features_joints, "raw joints (T, 22|21, 3) -> HumanML3D features as process_file makes them" },
    { "render", cmd_render, "joints -> SVG filmstrip or animation" },
    { "describe", cmd_describe, "joints -> what the motion does, in numbers (travel, turn, jump, hands)" },
    { "train-vae", cmd_train_vae, "stage 1: VAE with the SAN discriminator" },
    { "train-diffusion", cmd_train_diffusion, "stage 2: latent diffusion transformer" },
    { "train-text", cmd_train_text, "the built-in text encoder (contrastive)" },
    { "train-evaluator", cmd_train_evaluator, "the T2M-style evaluator (contrastive)" },
    { "embed-captions", cmd_embed_captions, "a corpus's captions -> built-in text-encoder embeddings (--text-emb-dir)" },
    { "metrics", cmd_metrics, "R-Precision, FID, MMDist, Diversity, MModality of feature files" },
    { "eval", cmd_eval, "the paper's evaluation protocol on a dataset's test split" },
    { "quantize", cmd_quantize, "float model -> int8 .q8 model (and C arrays)" },
    { "conform", cmd_conform, "run the golden test-vector suite" },
    { "text-embed", cmd_text_embed, "caption -> CLIP ViT-B/32 text features (512), the official --text-emb" },
    { "figures", cmd_figures, "draw the documentation's pictures (schedule, step size, denoising)" },
};

static void usage(FILE *f)
{
    fprintf(f, "usage: mola COMMAND [options]   (mola COMMAND --help for its options)\n\ncommands:\n");
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        fprintf(f, "  %-16s %s\n", commands[i].name, commands[i].summary);
    fprintf(f, "\nglobal options: --quiet (no progress on stderr)\n");
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    if (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h") || !strcmp(argv[1], "help")) {
        usage(stdout);
        return 0;
    }
    /* strip --quiet wherever it stands */
    int n = 0;
    for (int i = 0; i < argc; i++) {
        if (i > 0 && !strcmp(argv[i], "--quiet")) {
            mola_quiet = 1;
            continue;
        }
        argv[n++] = argv[i];
    }
    argc = n;
    argv[argc] = NULL;
    /* MOLA_X86_LEVEL: the SIMD level of the integer kernels on x86-64 (0 C, 1 AVX2,
     * 2 AVX-512 VNNI; lowered to what the CPU has), so that tests can prove every level
     * gives the same integers (doc/fixed-point.md "Host SIMD"). */
    const char *lv = getenv("MOLA_X86_LEVEL");
    if (lv && *lv) {
        if (lv[0] < '0' || lv[0] > '2' || lv[1] != 0) {
            fprintf(stderr, "mola: MOLA_X86_LEVEL=%s: expected 0, 1 or 2\n", lv);
            return 2;
        }
        fx_x86_set_level(lv[0] - '0');
    }
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++) {
        if (strcmp(argv[1], commands[i].name) != 0) continue;
        mola_clear_error();
        int rc = commands[i].run(argc - 1, argv + 1);
        if (rc != 0) {
            fprintf(stderr, "mola %s: %s\n", commands[i].name, mola_last_error());
            return 2;
        }
        return 0;
    }
    fprintf(stderr, "mola: unknown command '%s' (mola --help lists them)\n", argv[1]);
    return 2;
}
