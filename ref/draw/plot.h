/* plot.h — line plots as SVG, drawn by the project itself (no dependencies).
 *
 * Used for the documentation's figures (noise schedule, step sizes, the
 * guidance sweep, loss curves).  Axes are linear (or log10 in y), ticks at
 * "nice" 1/2/5 steps, one colour per series, a legend in the top right.
 */
#ifndef MOLA_PLOT_H
#define MOLA_PLOT_H

typedef struct {
    const char *label;   /* legend text */
    const float *x, *y;  /* (n) each; non-finite points are skipped */
    int n;
    const char *color;   /* CSS colour; NULL picks from a palette */
    int markers;         /* 1: draw a dot at every point, 2: dots only (no line) */
} plot_series;

typedef struct {
    const char *title, *xlabel, *ylabel;
    int logy;                    /* 1: log10 y axis (points <= 0 skipped) */
    double xmin, xmax, ymin, ymax; /* equal pairs: fit to the data */
    int width, height;           /* pixels; <= 0: 640 x 400 */
} plot_opts;

/* Write the plot atomically to path; -1 with mola_error on a bad path or no
 * finite point at all. */
int plot_svg(const char *path, const plot_series *s, int n_series, const plot_opts *o);

#endif
