/* cmd_eval.c — `mola eval`: the paper's evaluation protocol (issue 5 item 3;
 * ref/eval.h describes the protocol).
 *
 *   mola eval --model M --evaluator E --data DIR [--split test] [--reps 20]
 *       [--seed S] [--cfg S] [--steps 50] [--mm-texts K] [--out-json F]
 *       [--out-md F] [--recon] [--sweep 1,3,5,7,9,11,13] [--sweep-svg F.svg]
 *       [--sweep-reps N] [--max-samples N]
 *
 * Prints the Markdown table on stdout (or writes it to --out-md) and the
 * JSON to --out-json.  M is a float model (.safetensors) or a fixed-point
 * model (.q8, detected by its magic).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../fixed/model.h"
#include "../ref/eval.h"
#include "../ref/io.h"
#include "../ref/plot.h"
#include "../ref/util.h"
#include "cli.h"

#define MAX_SWEEP 32

static const char usage[] =
    "usage: mola eval --model M --evaluator E --data DIR [--split test] [--reps 20] [--seed S]\n"
    "                 [--cfg S] [--steps 50] [--mm-texts K] [--out-json F] [--out-md F] [--recon]\n"
    "                 [--sweep 1,3,5,7,9,11,13] [--sweep-svg F.svg] [--sweep-reps N] [--max-samples N]\n"
    "  generation quality (R-Precision top 1/2/3, FID, MMDist, Diversity, MModality over K texts x 30)\n"
    "  on the split, mean +- 1.96 sigma / sqrt(reps); the real data's own row; time per sample;\n"
    "  --recon: stage-1 MPJPE (mm) and FID of reconstructions; --sweep: FID and R-Precision\n"
    "  against the guidance scale (--sweep-reps repetitions each, default 1), plotted to --sweep-svg.\n";

static void put_pair(strbuf *b, const char *key, double mean, double conf, int last)
{
    if (isfinite(mean))
        sb_printf(b, "    \"%s\": {\"mean\": %.9g, \"conf\": %.9g}%s\n", key, mean, conf, last ? "" : ",");
    else
        sb_printf(b, "    \"%s\": null%s\n", key, last ? "" : ",");
}

static void put_set(strbuf *b, const char *name, const metrics_set *m, const metrics_set *c, int last)
{
    sb_printf(b, "  \"%s\": {\n", name);
    sb_printf(b, "    \"r_precision\": {\"mean\": [%.9g, %.9g, %.9g], \"conf\": [%.9g, %.9g, %.9g]},\n",
              m->r_precision[0], m->r_precision[1], m->r_precision[2], c->r_precision[0], c->r_precision[1],
              c->r_precision[2]);
    put_pair(b, "fid", m->fid, c->fid, 0);
    put_pair(b, "mm_dist", m->mm_dist, c->mm_dist, 0);
    put_pair(b, "diversity", m->diversity, c->diversity, 0);
    put_pair(b, "mmodality", m->mmodality, c->mmodality, 1);
    sb_printf(b, "  }%s\n", last ? "" : ",");
}

static void md_cell(strbuf *b, double mean, double conf)
{
    if (isfinite(mean))
        sb_printf(b, " %.3f ± %.3f |", mean, conf);
    else
        sb_printf(b, " – |");
}

static void md_row(strbuf *b, const char *name, const metrics_set *m, const metrics_set *c)
{
    sb_printf(b, "| %s |", name);
    for (int k = 0; k < 3; k++) md_cell(b, m->r_precision[k], c->r_precision[k]);
    md_cell(b, m->fid, c->fid);
    md_cell(b, m->mm_dist, c->mm_dist);
    md_cell(b, m->diversity, c->diversity);
    md_cell(b, m->mmodality, c->mmodality);
    sb_printf(b, "\n");
}

/* "1,3,5" -> values; -1 on a malformed list. */
static int parse_list(double *v, int max, const char *s)
{
    int n = 0;
    const char *p = s;
    while (*p) {
        char *end;
        double x = strtod(p, &end);
        if (end == p || !isfinite(x) || x < 0 || x > 100 || n == max) return -1;
        v[n++] = x;
        p = end;
        if (*p == ',') {
            p++;
            if (!*p) return -1;
        } else if (*p) {
            return -1;
        }
    }
    return n;
}

static int is_q8(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return 0;
    char magic[8] = { 0 };
    size_t n = fread(magic, 1, 8, f);
    fclose(f);
    return n == 8 && !memcmp(magic, MOLA_Q8_MAGIC, 8);
}

int cmd_eval(int argc, char **argv)
{
    for (int i = 1; i < argc; i++)
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            fputs(usage, stdout);
            return 0;
        }
    const char *model_path = NULL, *ev_path = NULL, *data = NULL, *split = "test", *out_json = NULL,
               *out_md = NULL, *sweep_s = NULL, *sweep_svg = NULL;
    long reps = METRICS_REPETITIONS, seed = 0, steps = 50, mm_texts = 0, max_samples = 0, sweep_reps = 1;
    double cfg = -1;
    int recon = 0;
    const cli_opt opts[] = {
        { "--model", OPT_STR, &model_path, 0, 0, 0 },
        { "--evaluator", OPT_STR, &ev_path, 0, 0, 1 },
        { "--data", OPT_STR, &data, 0, 0, 1 },
        { "--split", OPT_STR, &split, 0, 0, 0 },
        { "--reps", OPT_INT, &reps, 1, 1000, 0 },
        { "--seed", OPT_INT, &seed, 0, 9007199254740991.0, 0 },
        { "--cfg", OPT_FLOAT, &cfg, 0, 100, 0 },
        { "--steps", OPT_INT, &steps, 1, 1000, 0 },
        { "--mm-texts", OPT_INT, &mm_texts, 0, 100000, 0 },
        { "--out-json", OPT_STR, &out_json, 0, 0, 0 },
        { "--out-md", OPT_STR, &out_md, 0, 0, 0 },
        { "--recon", OPT_FLAG, &recon, 0, 0, 0 },
        { "--sweep", OPT_STR, &sweep_s, 0, 0, 0 },
        { "--sweep-svg", OPT_STR, &sweep_svg, 0, 0, 0 },
        { "--sweep-reps", OPT_INT, &sweep_reps, 1, 1000, 0 },
        { "--max-samples", OPT_INT, &max_samples, 0, 100000000, 0 },
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0])) != 0) return 2;
    double sweep[MAX_SWEEP];
    int n_sweep = 0;
    if (sweep_s && (n_sweep = parse_list(sweep, MAX_SWEEP, sweep_s)) < 1) {
        mola_error("--sweep: \"%s\" is not a comma-separated list of guidance scales in [0, 100] (at most %d)",
                   sweep_s, MAX_SWEEP);
        return 2;
    }
    if (sweep_svg && !sweep_s) {
        mola_error("--sweep-svg needs --sweep");
        return 2;
    }
    if (!model_path) model_path = cli_default_model();
    if (is_q8(model_path)) {
        /* fixed/model.h has the integer VAE but no integer text encoder / DiT sampler yet */
        mola_error("%s: fixed-point (.q8) models cannot be evaluated yet: the integer engine has no "
                   "generation API (fixed/model.h offers the VAE only)",
                   model_path);
        return 2;
    }

    int rc = 2, have_model = 0, have_ev = 0, have_ds = 0;
    mola_model m;
    evaluator ev;
    dataset ds;
    strbuf js = { 0 }, md = { 0 };
    float *sx = NULL, *sfid = NULL, *srp = NULL;
    if (mola_model_load(&m, model_path, 0)) goto done;
    have_model = 1;
    if (!(m.parts & MOLA_PART_DENOISER)) {
        mola_error("%s: the model has no denoiser (a stage-1 file); mola eval needs a full model", model_path);
        goto done;
    }
    if (!m.textenc) {
        mola_error("%s: the model has no built-in text encoder (add one with mola train-text)", model_path);
        goto done;
    }
    if (evaluator_load(&ev, ev_path)) goto done;
    have_ev = 1;
    if (!ev.w.word_vectors || !ev.vocab_words) {
        mola_error("%s: the evaluator has no word vectors / vocabulary", ev_path);
        goto done;
    }
    ds_options dopt;
    memset(&dopt, 0, sizeof dopt);
    dopt.root = data;
    dopt.split = split;
    dopt.normalize = 1;
    dopt.quiet = 1;
    if (ds_load(&ds, &dopt)) goto done;
    have_ds = 1;
    if (ds.C != m.cfg.n_feats) {
        mola_error("%s: %d features, the model %s has %d", data, ds.C, model_path, m.cfg.n_feats);
        goto done;
    }
    if (cfg < 0) cfg = m.cfg.guidance_x10 / 10.0; /* the config keeps the scale in tenths */

    eval_float_ctx fc = { &m, &ds, (int)steps, (float)cfg };
    eval_options eo = { (int)reps, (uint64_t)seed, (int)mm_texts, (int)max_samples, !mola_quiet };
    eval_result res;
    if (eval_generation(&res, NULL, NULL, &ds, &ev, eval_float_generator, &fc, &eo)) goto done;
    double sps = res.generated ? res.gen_seconds / (double)res.generated : 0;

    eval_recon_result rr = { 0 };
    if (recon && eval_recon(&rr, &ds, &ev, &m, (int)max_samples)) goto done;

    eval_result *sw = NULL;
    if (n_sweep) {
        sw = mola_calloc((size_t)n_sweep, sizeof *sw);
        sx = mola_malloc((size_t)n_sweep * sizeof(float));
        sfid = mola_malloc((size_t)n_sweep * sizeof(float));
        srp = mola_malloc((size_t)n_sweep * sizeof(float));
        if (!sw || !sx || !sfid || !srp) {
            free(sw);
            goto done;
        }
        eval_options so = eo;
        so.reps = (int)sweep_reps;
        so.mm_texts = 0;
        for (int i = 0; i < n_sweep; i++) {
            eval_float_ctx sc = fc;
            sc.guidance = (float)sweep[i];
            if (eval_generation(&sw[i], NULL, NULL, &ds, &ev, eval_float_generator, &sc, &so)) {
                free(sw);
                goto done;
            }
            sx[i] = (float)sweep[i];
            sfid[i] = (float)sw[i].gen_mean.fid;
            srp[i] = (float)sw[i].gen_mean.r_precision[2];
        }
    }

    /* ---- JSON */
    sb_printf(&js, "{\n  \"model\": ");
    sb_json_string(&js, model_path);
    sb_printf(&js, ",\n  \"engine\": \"float\",\n  \"evaluator\": ");
    sb_json_string(&js, ev_path);
    sb_printf(&js, ",\n  \"data\": ");
    sb_json_string(&js, data);
    sb_printf(&js, ",\n  \"split\": ");
    sb_json_string(&js, split);
    sb_printf(&js, ",\n  \"n_samples\": %d,\n  \"n_used\": %d,\n", res.n_samples, res.n_used);
    sb_printf(&js, "  \"reps\": %d,\n  \"seed\": %ld,\n  \"guidance\": %.9g,\n  \"steps\": %ld,\n  \"mm_texts\": %ld,\n",
              res.reps, seed, cfg, steps, mm_texts);
    sb_printf(&js, "  \"real_fid\": \"real windows vs a second independent draw of windows of the same clips\",\n");
    sb_printf(&js, "  \"generated_motions\": %ld,\n  \"seconds_per_sample\": %.6g,\n  \"seconds\": %.6g,\n",
              res.generated, sps, res.seconds);
    put_set(&js, "real", &res.real_mean, &res.real_conf, 0);
    put_set(&js, "generated", &res.gen_mean, &res.gen_conf, 0);
    if (recon)
        sb_printf(&js, "  \"recon\": {\"mpjpe_mm\": %.9g, \"fid\": %.9g, \"n\": %d, \"seconds\": %.6g},\n", rr.mpjpe_mm,
                  rr.fid, rr.n, rr.seconds);
    else
        sb_printf(&js, "  \"recon\": null,\n");
    if (n_sweep) {
        sb_printf(&js, "  \"sweep_reps\": %ld,\n  \"sweep\": [\n", sweep_reps);
        for (int i = 0; i < n_sweep; i++) {
            const metrics_set *a = &sw[i].gen_mean, *c = &sw[i].gen_conf;
            sb_printf(&js,
                      "    {\"guidance\": %.9g, \"fid\": {\"mean\": %.9g, \"conf\": %.9g}, \"r_precision\": "
                      "{\"mean\": [%.9g, %.9g, %.9g], \"conf\": [%.9g, %.9g, %.9g]}, \"mm_dist\": {\"mean\": %.9g, "
                      "\"conf\": %.9g}, \"diversity\": {\"mean\": %.9g, \"conf\": %.9g}}%s\n",
                      sweep[i], a->fid, c->fid, a->r_precision[0], a->r_precision[1], a->r_precision[2],
                      c->r_precision[0], c->r_precision[1], c->r_precision[2], a->mm_dist, c->mm_dist, a->diversity,
                      c->diversity, i + 1 < n_sweep ? "," : "");
        }
        sb_printf(&js, "  ]\n}\n");
    } else {
        sb_printf(&js, "  \"sweep\": null\n}\n");
    }

    /* ---- Markdown */
    sb_printf(&md, "Evaluation of `%s` on `%s` (%s split): %d samples (%d in complete batches of 32), %d repetitions, "
                   "guidance %.3g, %ld DDIM steps, seed %ld; mean ± 1.96σ/√%d.\n\n",
              model_path, data, split, res.n_samples, res.n_used, res.reps, cfg, steps, seed, res.reps);
    sb_printf(&md, "| | R-Precision top 1 | top 2 | top 3 | FID | MMDist | Diversity | MModality |\n");
    sb_printf(&md, "|---|---|---|---|---|---|---|---|\n");
    md_row(&md, "Real data", &res.real_mean, &res.real_conf);
    md_row(&md, "Model", &res.gen_mean, &res.gen_conf);
    sb_printf(&md, "\nReal-data FID: real windows against a second independent draw of windows. "
                   "Generation: %.4f s per sample (%ld motions).\n",
              sps, res.generated);
    if (recon)
        sb_printf(&md, "\nReconstruction (stage 1, %d clips): MPJPE %.2f mm, FID %.4f.\n", rr.n, rr.mpjpe_mm, rr.fid);
    if (n_sweep) {
        sb_printf(&md, "\nGuidance sweep (%ld repetition%s each):\n\n| s | FID | R-Precision top 1 | top 3 |\n"
                       "|---|---|---|---|\n",
                  sweep_reps, sweep_reps > 1 ? "s" : "");
        for (int i = 0; i < n_sweep; i++) {
            sb_printf(&md, "| %g |", sweep[i]);
            md_cell(&md, sw[i].gen_mean.fid, sw[i].gen_conf.fid);
            md_cell(&md, sw[i].gen_mean.r_precision[0], sw[i].gen_conf.r_precision[0]);
            md_cell(&md, sw[i].gen_mean.r_precision[2], sw[i].gen_conf.r_precision[2]);
            sb_printf(&md, "\n");
        }
    }
    free(sw);
    if (js.failed || md.failed) {
        mola_error("out of memory");
        goto done;
    }
    if (n_sweep && sweep_svg) {
        plot_series s[2] = { { "FID", sx, sfid, n_sweep, NULL, 1 }, { "R-Precision top 3 x 10", sx, srp, n_sweep, NULL, 1 } };
        for (int i = 0; i < n_sweep; i++) srp[i] *= 10.0f;
        plot_opts po = { "Guidance sweep (appendix E.2)", "guidance scale s", "FID / 10 x R-Precision top 3",
                         0, 0, 0, 0, 0, 0, 0 };
        if (plot_svg(sweep_svg, s, 2, &po)) goto done;
    }
    if (out_json && mola_write_file(out_json, js.buf, js.len)) goto done;
    if (out_md) {
        if (mola_write_file(out_md, md.buf, md.len)) goto done;
    } else {
        fwrite(md.buf, 1, md.len, stdout);
    }
    rc = 0;
done:
    sb_free(&js);
    sb_free(&md);
    free(sx);
    free(sfid);
    free(srp);
    if (have_ds) ds_free(&ds);
    if (have_ev) evaluator_free(&ev);
    if (have_model) mola_model_free(&m);
    return rc;
}
