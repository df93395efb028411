/* text_q8.c — the integer text encoder against the float one (bench/text_q8.sh,
 * doc/fixed-point.md "The integer text encoder"):
 *   build/bench_text_q8 FLOAT.safetensors M.q8 CAPTIONS.txt OUTDIR
 * embeds every line of CAPTIONS.txt with the float model's built-in text encoder
 * (mola_text_encode) and with the .q8's integer one (mola_q8_text_embed: the same
 * tokens), prints the SQNR over all captions (10 log10 sum x^2 / sum (x - y)^2),
 * the worst caption's and the largest |x - y|, and writes OUTDIR/float_emb.npy and
 * OUTDIR/int_emb.npy (N, D) for the end-to-end runs. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "infer/model.h"
#include "../quant/quantize.h"
#include "io/util.h"

int main(int argc, char **argv)
{
    if (argc != 5) {
        fprintf(stderr, "usage: bench_text_q8 FLOAT.safetensors M.q8 CAPTIONS.txt OUTDIR\n");
        return 2;
    }
    mola_quiet = 1;
    mola_model m;
    fxq_model q;
    uint8_t *qb;
    if (mola_model_load(&m, argv[1], 0) || mola_q8_load(argv[2], &q, &qb)) {
        fprintf(stderr, "%s\n", mola_last_error());
        return 2;
    }
    FILE *f = fopen(argv[3], "r");
    if (!f) {
        fprintf(stderr, "%s: cannot read\n", argv[3]);
        return 2;
    }
    const int D = q.cfg.dit_dim, NMAX = 4096;
    float *fe = calloc((size_t)NMAX * D, sizeof(float)), *ie = calloc((size_t)NMAX * D, sizeof(float));
    int32_t *tq = calloc((size_t)D, sizeof(int32_t));
    char line[2048];
    int n = 0;
    double sx = 0, se = 0, worst = 1e9, maxd = 0;
    while (n < NMAX && fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = 0;
        if (!line[0]) continue;
        float *x = fe + (size_t)n * D, *y = ie + (size_t)n * D;
        if (mola_text_encode(&m, x, line) || mola_q8_text_embed(&q, argv[2], line, tq)) {
            fprintf(stderr, "%s\n", mola_last_error());
            return 2;
        }
        double cx = 0, ce = 0;
        for (int i = 0; i < D; i++) {
            y[i] = (float)tq[i] / 65536.0f;
            const double d = (double)x[i] - y[i];
            cx += (double)x[i] * x[i];
            ce += d * d;
            if (fabs(d) > maxd) maxd = fabs(d);
        }
        sx += cx;
        se += ce;
        const double s = 10 * log10(cx / (ce > 0 ? ce : 1e-30));
        if (s < worst) worst = s;
        n++;
    }
    fclose(f);
    printf("captions %d\nsqnr_db %.2f\nworst_caption_sqnr_db %.2f\nmax_abs_diff %.6f\n", n,
           10 * log10(sx / (se > 0 ? se : 1e-30)), worst, maxd);
    char p[4200];
    int64_t sh[2] = { n, D };
    snprintf(p, sizeof p, "%s/float_emb.npy", argv[4]);
    if (npy_write_f32(p, fe, 2, sh)) return 2;
    snprintf(p, sizeof p, "%s/int_emb.npy", argv[4]);
    if (npy_write_f32(p, ie, 2, sh)) return 2;
    return 0;
}
