/* cmd_metrics.c — `mola metrics`: the five metrics of appendix D from
 * evaluator feature files (ref/eval/metrics.h).
 *
 *   mola metrics --real R.npy --gen G.npy --text T.npy [--mm M.npy] [--seed S] --out METRICS.json
 *
 * R, G, T: (N, D) float32, row i of each belonging to the same test sample
 * (real motion, generated motion, text).  R-Precision and MMDist use
 * consecutive batches of 32 rows in file order (a last partial batch is
 * dropped); FID compares all rows of G with all rows of R; Diversity draws
 * S_d pairs (metrics_diversity_pairs).  M: (K, R, D) float32, R motions
 * generated for each of K texts (R = 30 in the protocol, any R > 10 works),
 * for MModality with S_l = 10.  One generator seeded with S (default 0)
 * draws, in this order, the Diversity pairs of G, those of R, then the
 * MModality pairs; tools/metrics_oracle.py --json replays it.
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "io/io.h"
#include "eval/metrics.h"
#include "io/util.h"
#include "cli.h"

static const char usage[] =
    "  R, G, T  (N, D) float32 evaluator features of real motions, generated motions and texts,\n"
    "           rows in matching order, N >= 32 (R-Precision batches of 32 in file order)\n"
    "  M        (K, 30, D) float32 features of 30 motions generated per text (MModality)\n"
    "  S        seed of the Diversity / MModality pair draws (default 0)\n"
    "writes JSON: fid, r_precision [top1, top2, top3], mm_dist, diversity, mmodality,\n"
    "and real: {r_precision, mm_dist, diversity} of the real rows.\n";

static void put_rp(strbuf *b, const char *indent, const double top[3], double mm_dist)
{
    sb_printf(b, "%s\"r_precision\": [%.17g, %.17g, %.17g],\n", indent, top[0], top[1], top[2]);
    sb_printf(b, "%s\"mm_dist\": %.17g,\n", indent, mm_dist);
}

int cmd_metrics(int argc, char **argv)
{
    cli_set_notes(usage);
    const char *real_path = NULL, *gen_path = NULL, *text_path = NULL, *mm_path = NULL, *out_path = NULL;
    long seed = 0;
    const cli_opt opts[] = {
        { "--real", OPT_STR, &real_path, 0, 0, 1, NULL },
        { "--gen", OPT_STR, &gen_path, 0, 0, 1, NULL },
        { "--text", OPT_STR, &text_path, 0, 0, 1, NULL },
        { "--mm", OPT_STR, &mm_path, 0, 0, 0, NULL },
        { "--seed", OPT_INT, &seed, 0, 9223372036854775807.0, 0, NULL }, /* any long >= 0 */
        { "--out", OPT_STR, &out_path, 0, 0, 1, NULL },
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0])) != 0) return 2;

    tensor real = { 0 }, gen = { 0 }, text = { 0 }, mm = { 0 };
    strbuf b = { 0 };
    int rc = 2;
    if (npy_read_f32(real_path, &real, 2, 2) || npy_read_f32(gen_path, &gen, 2, 2) ||
        npy_read_f32(text_path, &text, 2, 2))
        goto done;
    if (mm_path && npy_read_f32(mm_path, &mm, 3, 3)) goto done;

    /* shapes: (N, D) three times, N >= one batch, then (K, R, D) */
    int64_t N = real.shape[0], D = real.shape[1];
    if (gen.shape[0] != N || text.shape[0] != N) {
        mola_error("row counts differ: %s has %lld, %s %lld, %s %lld (rows must match one to one)", real_path,
                   (long long)N, gen_path, (long long)gen.shape[0], text_path, (long long)text.shape[0]);
        goto done;
    }
    if (gen.shape[1] != D || text.shape[1] != D) {
        mola_error("feature widths differ: %s has %lld, %s %lld, %s %lld", real_path, (long long)D, gen_path,
                   (long long)gen.shape[1], text_path, (long long)text.shape[1]);
        goto done;
    }
    if (N < METRICS_BATCH) {
        mola_error("%s: %lld rows, need at least %d (one R-Precision batch)", real_path, (long long)N,
                   METRICS_BATCH);
        goto done;
    }
    if (D < 1 || N > INT32_MAX / D) {
        mola_error("%s: shape (%lld, %lld) not supported", real_path, (long long)N, (long long)D);
        goto done;
    }
    if (mm_path) {
        if (mm.shape[2] != D) {
            mola_error("%s: feature width %lld, the other files have %lld", mm_path, (long long)mm.shape[2],
                       (long long)D);
            goto done;
        }
        if (mm.shape[1] <= METRICS_MM_PAIRS) {
            mola_error("%s: %lld motions per text, need more than %d (the protocol uses %d)", mm_path,
                       (long long)mm.shape[1], METRICS_MM_PAIRS, METRICS_MM_REPEATS);
            goto done;
        }
        if (mm.shape[0] < 1 || mm.size > INT32_MAX) {
            mola_error("%s: shape (%lld, %lld, %lld) not supported", mm_path, (long long)mm.shape[0],
                       (long long)mm.shape[1], (long long)mm.shape[2]);
            goto done;
        }
    }

    int n = (int)N, d = (int)D, used;
    metrics_set g, r;
    mola_rng rng;
    mola_rng_seed(&rng, (uint64_t)seed);
    if (metrics_compute(&g, &r, &used, real.data, gen.data, text.data, n, d, mm_path ? mm.data : NULL,
                        mm_path ? (int)mm.shape[0] : 0, mm_path ? (int)mm.shape[1] : 0, &rng))
        goto done;
    int S = metrics_diversity_pairs(n);

    sb_printf(&b, "{\n  \"n\": %d,\n  \"n_used\": %d,\n  \"dim\": %d,\n  \"seed\": %ld,\n", n, used, d, seed);
    sb_printf(&b, "  \"fid\": %.17g,\n", g.fid);
    put_rp(&b, "  ", g.r_precision, g.mm_dist);
    sb_printf(&b, "  \"diversity\": %.17g,\n  \"diversity_pairs\": %d,\n", g.diversity, S);
    if (mm_path)
        sb_printf(&b, "  \"mmodality\": %.17g,\n  \"mmodality_texts\": %lld,\n", g.mmodality,
                  (long long)mm.shape[0]);
    else
        sb_printf(&b, "  \"mmodality\": null,\n  \"mmodality_texts\": 0,\n");
    sb_printf(&b, "  \"real\": {\n");
    put_rp(&b, "    ", r.r_precision, r.mm_dist);
    sb_printf(&b, "    \"diversity\": %.17g\n  }\n}\n", r.diversity);
    if (b.failed) {
        mola_error("out of memory");
        goto done;
    }
    if (mola_write_file(out_path, b.buf, b.len)) goto done;
    rc = 0;
done:
    sb_free(&b);
    tensor_free(&real);
    tensor_free(&gen);
    tensor_free(&text);
    tensor_free(&mm);
    return rc;
}
