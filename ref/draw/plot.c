/* plot.c — SVG line plots (see plot.h). */
#include "plot.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "io/util.h"

static const char *palette[] = { "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#17becf" };

/* A "nice" tick step for a span: 1, 2 or 5 times a power of ten. */
static double nice_step(double span, int target)
{
    double raw = span / (target > 0 ? target : 5);
    double p = pow(10.0, floor(log10(raw)));
    double f = raw / p;
    return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
}

static void xml_text(FILE *f, const char *s)
{
    for (; s && *s; s++) {
        if (*s == '<') fputs("&lt;", f);
        else if (*s == '>') fputs("&gt;", f);
        else if (*s == '&') fputs("&amp;", f);
        else fputc(*s, f);
    }
}

int plot_svg(const char *path, const plot_series *s, int n_series, const plot_opts *o)
{
    int W = o->width > 0 ? o->width : 640, H = o->height > 0 ? o->height : 400;
    double x0 = o->xmin, x1 = o->xmax, y0 = o->ymin, y1 = o->ymax;
    int fit_x = !(x1 > x0), fit_y = !(y1 > y0), any = 0;
    if (fit_x) x0 = INFINITY, x1 = -INFINITY;
    if (fit_y) y0 = INFINITY, y1 = -INFINITY;
    for (int k = 0; k < n_series; k++)
        for (int i = 0; i < s[k].n; i++) {
            double x = s[k].x[i], y = s[k].y[i];
            if (!isfinite(x) || !isfinite(y) || (o->logy && y <= 0)) continue;
            if (o->logy) y = log10(y);
            any = 1;
            if (fit_x) x0 = fmin(x0, x), x1 = fmax(x1, x);
            if (fit_y) y0 = fmin(y0, y), y1 = fmax(y1, y);
        }
    if (!any) {
        mola_error("%s: nothing to plot (no finite point)", path);
        return -1;
    }
    if (!(x1 > x0)) x0 -= 0.5, x1 += 0.5;
    if (!(y1 > y0)) y0 -= 0.5, y1 += 0.5;
    if (fit_y && !o->logy) { /* a little air above and below */
        double pad = 0.05 * (y1 - y0);
        y0 -= pad;
        y1 += pad;
    }
    const double L = 70, R = 20, T = o->title ? 40 : 15, B = 50;
    double pw = W - L - R, ph = H - T - B;
#define PX(x) (L + ((x) - x0) / (x1 - x0) * pw)
#define PY(y) (T + ph - ((y) - y0) / (y1 - y0) * ph)
    mola_out out;
    if (mola_out_open(&out, path)) return -1;
    FILE *f = out.fp;
    fprintf(f, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\" "
               "font-family=\"sans-serif\" font-size=\"12\">\n", W, H, W, H);
    fprintf(f, "<rect width=\"%d\" height=\"%d\" fill=\"white\"/>\n", W, H);
    if (o->title) {
        fprintf(f, "<text x=\"%g\" y=\"24\" font-size=\"15\">", L);
        xml_text(f, o->title);
        fputs("</text>\n", f);
    }
    /* grid and ticks */
    double sx = nice_step(x1 - x0, 6), sy = nice_step(y1 - y0, 5);
    for (double v = ceil(x0 / sx) * sx; v <= x1 + 1e-9 * sx; v += sx) {
        fprintf(f, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e5e5e5\"/>\n", PX(v), T, PX(v), T + ph);
        fprintf(f, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">%g</text>\n", PX(v), T + ph + 16,
                fabs(v) < 1e-12 * sx ? 0.0 : v);
    }
    for (double v = ceil(y0 / sy) * sy; v <= y1 + 1e-9 * sy; v += sy) {
        fprintf(f, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e5e5e5\"/>\n", L, PY(v), L + pw, PY(v));
        double lab = fabs(v) < 1e-12 * sy ? 0.0 : v;
        if (o->logy)
            fprintf(f, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"end\">%.3g</text>\n", L - 6, PY(v) + 4, pow(10.0, lab));
        else
            fprintf(f, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"end\">%g</text>\n", L - 6, PY(v) + 4, lab);
    }
    fprintf(f, "<rect x=\"%g\" y=\"%g\" width=\"%g\" height=\"%g\" fill=\"none\" stroke=\"#444\"/>\n", L, T, pw, ph);
    if (o->xlabel) {
        fprintf(f, "<text x=\"%.1f\" y=\"%d\" text-anchor=\"middle\">", L + pw / 2, H - 12);
        xml_text(f, o->xlabel);
        fputs("</text>\n", f);
    }
    if (o->ylabel) {
        fprintf(f, "<text transform=\"translate(16 %.1f) rotate(-90)\" text-anchor=\"middle\">", T + ph / 2);
        xml_text(f, o->ylabel);
        fputs("</text>\n", f);
    }
    /* legend box: wide enough for the longest label (about 7 px a character) */
    size_t longest = 0;
    for (int k = 0; k < n_series; k++)
        if (s[k].label && strlen(s[k].label) > longest) longest = strlen(s[k].label);
    double lw = 40 + 7.0 * (double)longest, lx = L + pw - lw - 6;
    /* series, clipped to the plot area */
    fprintf(f, "<clipPath id=\"area\"><rect x=\"%g\" y=\"%g\" width=\"%g\" height=\"%g\"/></clipPath>\n", L, T, pw, ph);
    for (int k = 0; k < n_series; k++) {
        const char *col = s[k].color ? s[k].color : palette[k % 7];
        if (s[k].markers != 2) {
            fprintf(f, "<polyline clip-path=\"url(#area)\" fill=\"none\" stroke=\"%s\" stroke-width=\"1.8\" points=\"", col);
            for (int i = 0; i < s[k].n; i++) {
                double x = s[k].x[i], y = s[k].y[i];
                if (!isfinite(x) || !isfinite(y) || (o->logy && y <= 0)) continue;
                if (o->logy) y = log10(y);
                fprintf(f, "%.1f,%.1f ", PX(x), PY(y));
            }
            fputs("\"/>\n", f);
        }
        if (s[k].markers) {
            for (int i = 0; i < s[k].n; i++) {
                double x = s[k].x[i], y = s[k].y[i];
                if (!isfinite(x) || !isfinite(y) || (o->logy && y <= 0)) continue;
                if (o->logy) y = log10(y);
                fprintf(f, "<circle clip-path=\"url(#area)\" cx=\"%.1f\" cy=\"%.1f\" r=\"2.6\" fill=\"%s\"/>\n", PX(x),
                        PY(y), col);
            }
        }
    }
    fprintf(f, "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%d\" fill=\"white\" fill-opacity=\"0.85\" "
               "stroke=\"#ccc\"/>\n", lx, T + 4, lw, 16 * n_series + 8);
    for (int k = 0; k < n_series; k++) {
        const char *col = s[k].color ? s[k].color : palette[k % 7];
        double ly = T + 20 + 16 * k;
        if (s[k].markers == 2)
            fprintf(f, "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"3\" fill=\"%s\"/>\n", lx + 18, ly - 4, col);
        else
            fprintf(f, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" stroke-width=\"2.5\"/>\n",
                    lx + 8, ly - 4, lx + 28, ly - 4, col);
        fprintf(f, "<text x=\"%.1f\" y=\"%.1f\">", lx + 34, ly);
        xml_text(f, s[k].label ? s[k].label : "");
        fputs("</text>\n", f);
    }
    fputs("</svg>\n", f);
#undef PX
#undef PY
    return mola_out_commit(&out);
}
