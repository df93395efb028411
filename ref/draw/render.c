/* render.c — SVG filmstrips and animations of joint arrays (see render.h). */
#include "render.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "infer/motion.h"
#include "io/util.h"

/* Camera: looking at the figure from its right side, 45 degrees toward its
 * front.  Screen x = p · H with H = (0.707, 0, 0.707); depth toward the camera
 * = p · C with C = (-0.707, 0, 0.707). */
static const double HX = 0.7071068, HZ = 0.7071068, CX = -0.7071068, CZ = 0.7071068;

static double scr_h(const float *p) { return p[0] * HX + p[2] * HZ; }
static double depth(const float *p) { return p[0] * CX + p[2] * CZ; }

/* chain colours, in the order of motion_skeleton chains: T2M right leg, left
 * leg, spine, right arm, left arm (KIT: spine, right arm, left arm, right
 * leg, left leg — chosen per chain from whether it holds a left joint). */
static const char *chain_colour(const motion_skeleton *sk, int c, int *side)
{
    /* left / right: compare the chain's end joint x with the root in the rest
     * convention (left = +x); decided from the raw offsets of its joints */
    int last = sk->chain[c][sk->chain_len[c] - 1];
    double x = 0;
    for (int j = last; j > 0; j = sk->parent[j]) x += sk->raw_offset[j][0];
    int leg = sk->raw_offset[last][1] < 0 || sk->raw_offset[last][2] > 0;
    int is_spine = fabs(x) < 1e-9;
    /* an arm's chain starts at a spine joint, not the root */
    int arm = sk->chain[c][0] != 0 && !is_spine;
    if (is_spine) { *side = 0; return "#444444"; }
    (void)leg;
    if (x > 0) { *side = -1; return arm ? "#17becf" : "#1f5fb4"; }
    *side = 1;
    return arm ? "#ff8c1a" : "#d62728";
}

static int check(const float *joints, int T, int J, const render_opts *o, const motion_skeleton **sk)
{
    *sk = motion_skeleton_for(J);
    if (!*sk) {
        mola_error("joints: %d joints per frame, expected 22 (HumanML3D) or 21 (KIT-ML)", J);
        return -1;
    }
    if (T < 1 || T > 100000) {
        mola_error("joints: %d frames, expected 1 .. 100000", T);
        return -1;
    }
    for (long i = 0; i < (long)T * J * 3; i++)
        if (!isfinite(joints[i]) || fabs(joints[i]) > 1e4) {
            mola_error(isfinite(joints[i]) ? "joints: value %g at element %ld is not a plausible position (|x| > 1e4 m)"
                                           : "joints: value %g at element %ld is not a finite position",
                       joints[i], i);
            return -1;
        }
    if (o->control)
        for (long i = 0; i < (long)o->n_control * J * 3; i++)
            if (!isfinite(o->control[i])) {
                mola_error("control: NaN or Inf at element %ld", i);
                return -1;
            }
    return 0;
}

static void esc(strbuf *b, const char *s)
{
    for (; *s; s++) {
        if (*s == '<') sb_printf(b, "&lt;");
        else if (*s == '>') sb_printf(b, "&gt;");
        else if (*s == '&') sb_printf(b, "&amp;");
        else if (*s == '"') sb_printf(b, "&quot;");
        else if ((unsigned char)*s >= 32) sb_printf(b, "%c", *s);
    }
}

static int control_on(const render_opts *o, int J, int t, int j)
{
    if (!o->control || t >= o->n_control) return 0;
    const float *c = o->control + ((size_t)t * J + j) * 3;
    return c[0] != 0 || c[1] != 0 || c[2] != 0;
}

/* A target with only a height (x = z = 0: the release's zeros are "free"):
 * it has no place on the ground, so it is drawn above the joint it constrains
 * (doc/data.md "Pictures"), and not at all in the top view. */
static int height_only(const float *c) { return c[0] == 0 && c[2] == 0 && c[1] != 0; }

/* The screen position along the ground of target c of joint j in pose. */
static double target_h(const float *c, const float *pose, int j) { return scr_h(height_only(c) ? pose + 3 * j : c); }

static void cross(strbuf *b, double x, double y, double r)
{
    sb_printf(b, "<path d=\"M%.1f %.1fL%.1f %.1fM%.1f %.1fL%.1f %.1f\" stroke=\"#9b00c8\" stroke-width=\"2\"/>\n",
              x - r, y - r, x + r, y + r, x - r, y + r, x + r, y - r);
}

/* The head circle: HEAD_UP metres above the last joint of the spine chain, radius HEAD_R. */
#define HEAD_UP 0.06
#define HEAD_R 0.09
static int head_joint(const motion_skeleton *sk)
{
    int sp = -1;
    for (int c = 0; c < sk->n_chains; c++) {
        int side;
        chain_colour(sk, c, &side);
        if (side == 0) sp = c;
    }
    return sp >= 0 ? sk->chain[sp][sk->chain_len[sp] - 1] : -1;
}

/* One stick figure: chains sorted far to near, joints as dots, head circle. */
static void figure(strbuf *b, const motion_skeleton *sk, const float *pose, int J, double ox, double oy, double s,
                   double h0)
{
    int order[5] = { 0, 1, 2, 3, 4 };
    double dep[5];
    for (int c = 0; c < sk->n_chains; c++) {
        double d = 0;
        for (int i = 0; i < sk->chain_len[c]; i++) d += depth(pose + 3 * sk->chain[c][i]);
        dep[c] = d / sk->chain_len[c];
    }
    for (int i = 0; i < sk->n_chains; i++)
        for (int k = i + 1; k < sk->n_chains; k++)
            if (dep[order[k]] < dep[order[i]]) {
                int t = order[i];
                order[i] = order[k], order[k] = t;
            }
    for (int i = 0; i < sk->n_chains; i++) {
        int c = order[i], side;
        const char *col = chain_colour(sk, c, &side);
        sb_printf(b, "<polyline fill=\"none\" stroke=\"%s\" stroke-width=\"3\" stroke-linecap=\"round\" "
                     "stroke-linejoin=\"round\" points=\"", col);
        for (int k = 0; k < sk->chain_len[c]; k++) {
            const float *p = pose + 3 * sk->chain[c][k];
            sb_printf(b, "%.1f,%.1f ", ox + s * (scr_h(p) - h0), oy - s * p[1]);
        }
        sb_printf(b, "\"/>\n");
    }
    /* head: a circle above the last spine joint */
    const int hj = head_joint(sk);
    if (hj >= 0) {
        const float *p = pose + 3 * hj;
        sb_printf(b, "<circle class=\"head\" cx=\"%.1f\" cy=\"%.1f\" r=\"%.1f\" fill=\"#ffffff\" stroke=\"#444444\" "
                     "stroke-width=\"2\"/>\n",
                  ox + s * (scr_h(p) - h0), oy - s * (p[1] + HEAD_UP), s * HEAD_R);
    }
    (void)J;
}

/* The legend: five entries LEGEND_STEP px apart, LEGEND_W px in all (the last label included). */
#define LEGEND_STEP 82
#define LEGEND_W (4 * LEGEND_STEP + 80)
static void legend(strbuf *b, double x, double y)
{
    static const char *names[5] = { "left leg", "right leg", "spine", "left arm", "right arm" };
    static const char *cols[5] = { "#1f5fb4", "#d62728", "#444444", "#17becf", "#ff8c1a" };
    for (int i = 0; i < 5; i++) {
        sb_printf(b, "<line x1=\"%.0f\" y1=\"%.0f\" x2=\"%.0f\" y2=\"%.0f\" stroke=\"%s\" stroke-width=\"3\"/>",
                  x + i * LEGEND_STEP, y, x + i * LEGEND_STEP + 16, y, cols[i]);
        sb_printf(b, "<text class=\"legend\" x=\"%.0f\" y=\"%.0f\" font-size=\"11\">%s</text>\n", x + i * LEGEND_STEP + 20,
                  y + 4, names[i]);
    }
}

/* Top view of the pelvis path in a box at (x, y) of size w. */
static void trajectory(strbuf *b, const float *joints, int T, int J, int every, const render_opts *o, double x,
                       double y, double w)
{
    double minx = 1e9, maxx = -1e9, minz = 1e9, maxz = -1e9;
    for (int t = 0; t < T; t++) {
        const float *p = joints + (size_t)t * J * 3;
        if (-p[0] < minx) minx = -p[0];
        if (-p[0] > maxx) maxx = -p[0];
        if (p[2] < minz) minz = p[2];
        if (p[2] > maxz) maxz = p[2];
    }
    /* the ground targets too, so that a path control (path:circle) fits the panel */
    for (int t = 0; o->control && t < T && t < o->n_control; t++)
        for (int j = 0; j < J; j++) {
            const float *c = o->control + ((size_t)t * J + j) * 3;
            if (!control_on(o, J, t, j) || height_only(c)) continue;
            minx = fmin(minx, -c[0]), maxx = fmax(maxx, -c[0]);
            minz = fmin(minz, c[2]), maxz = fmax(maxz, c[2]);
        }
    double span = fmax(fmax(maxx - minx, maxz - minz), 1.0) * 1.15;
    double cx = (minx + maxx) / 2, cz = (minz + maxz) / 2, s = w / span;
#define TX(px) (x + w / 2 + s * (-(px) - cx))
#define TY(pz) (y + w / 2 - s * ((pz) - cz))
    sb_printf(b, "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" fill=\"#f7f7f2\" stroke=\"#999999\"/>\n", x, y,
              w, w);
    /* 1 m grid */
    for (double g = floor(cx - span / 2); g <= cx + span / 2; g += 1) {
        double gx = x + w / 2 + s * (g - cx);
        if (gx > x && gx < x + w)
            sb_printf(b, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e0e0e0\"/>\n", gx, y, gx, y + w);
    }
    for (double g = floor(cz - span / 2); g <= cz + span / 2; g += 1) {
        double gy = y + w / 2 - s * (g - cz);
        if (gy > y && gy < y + w)
            sb_printf(b, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#e0e0e0\"/>\n", x, gy, x + w, gy);
    }
    sb_printf(b, "<polyline fill=\"none\" stroke=\"#333333\" stroke-width=\"2\" points=\"");
    for (int t = 0; t < T; t++) {
        const float *p = joints + (size_t)t * J * 3;
        sb_printf(b, "%.1f,%.1f ", TX(p[0]), TY(p[2]));
    }
    sb_printf(b, "\"/>\n");
    /* heading ticks: from the pelvis toward the facing direction (hips across x up) */
    const motion_skeleton *sk = motion_skeleton_for(J);
    for (int t = 0; t < T; t += every) {
        const float *p = joints + (size_t)t * J * 3;
        const float *rh = p + 3 * sk->face[0], *lh = p + 3 * sk->face[1];
        double ax = lh[0] - rh[0], az = lh[2] - rh[2]; /* across, toward the left */
        /* facing = across × up = (-az, 0, ax) (HumanML3D: cross(y, r_hip - l_hip)) */
        double fx = -az, fz = ax, n = sqrt(fx * fx + fz * fz);
        if (n > 1e-9) fx /= n, fz /= n;
        sb_printf(b, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#d62728\" stroke-width=\"1.5\"/>\n",
                  TX(p[0]), TY(p[2]), TX(p[0] + 0.25 * fx * span / 3), TY(p[2] + 0.25 * fz * span / 3));
        sb_printf(b, "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"2\" fill=\"#333333\"/>\n", TX(p[0]), TY(p[2]));
    }
    sb_printf(b, "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"5\" fill=\"#2ca02c\"/>\n", TX(joints[0]), TY(joints[2]));
    const float *e = joints + (size_t)(T - 1) * J * 3;
    sb_printf(b, "<rect x=\"%.1f\" y=\"%.1f\" width=\"8\" height=\"8\" fill=\"#d62728\"/>\n", TX(e[0]) - 4, TY(e[2]) - 4);
    if (o->control)
        for (int t = 0; t < T && t < o->n_control; t++)
            for (int j = 0; j < J; j++)
                if (control_on(o, J, t, j) && !height_only(o->control + ((size_t)t * J + j) * 3)) {
                    const float *c = o->control + ((size_t)t * J + j) * 3;
                    cross(b, TX(c[0]), TY(c[2]), 3);
                }
    sb_printf(b, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\">top view (start: green, end: red; grid 1 m)</text>\n", x,
              y + w + 14);
#undef TX
#undef TY
}

static int filmstrip(strbuf *b, const float *joints, int T, int J, const render_opts *o, const motion_skeleton *sk)
{
    int every = o->every > 0 ? o->every : (T + 11) / 12;
    if (every < 1) every = 1;
    int cells = (T - 1) / every + 1;
    double s = 100;             /* px per metre */
    double cw = 105, top = o->title ? 40 : 14, ch = 230, base = top + 205;
    double panel = 230, W = fmax(cells * cw + panel + 40, 520), Hh = top + ch + 50;
    sb_printf(b, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.0f %.0f\">\n", W, Hh,
              W, Hh);
    sb_printf(b, "<rect width=\"100%%\" height=\"100%%\" fill=\"#ffffff\"/>\n");
    if (o->title) {
        sb_printf(b, "<text x=\"10\" y=\"24\" font-family=\"sans-serif\" font-size=\"16\">");
        esc(b, o->title);
        sb_printf(b, "</text>\n");
    }
    sb_printf(b, "<line x1=\"5\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#888888\" stroke-width=\"1.5\"/>\n", base,
              cells * cw + 5, base);
    double fps = o->fps > 0 ? o->fps : 20;
    for (int i = 0; i < cells; i++) {
        int t = i * every;
        const float *pose = joints + (size_t)t * J * 3;
        double ox = 5 + cw * (i + 0.5), h0 = scr_h(pose);
        sb_printf(b, "<g>\n");
        /* the ground under the figure is y = 0 */
        figure(b, sk, pose, J, ox, base, s, h0);
        for (int j = 0; j < J; j++)
            if (control_on(o, J, t, j)) {
                const float *c = o->control + ((size_t)t * J + j) * 3;
                cross(b, ox + s * (target_h(c, pose, j) - h0), base - s * c[1], 5);
            }
        sb_printf(b, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\" text-anchor=\"middle\">%.2f s</text>\n</g>\n", ox,
                  base + 16, t / fps);
    }
    legend(b, 10, base + 36);
    trajectory(b, joints, T, J, every, o, cells * cw + 25, top, panel - 20);
    sb_printf(b, "</svg>\n");
    return 0;
}

static int animation(strbuf *b, const float *joints, int T, int J, const render_opts *o, const motion_skeleton *sk)
{
    double minh = 1e9, maxh = -1e9, maxy = 0;
    for (long i = 0; i < (long)T * J; i++) {
        double h = scr_h(joints + 3 * i);
        if (h < minh) minh = h;
        if (h > maxh) maxh = h;
        if (joints[3 * i + 1] > maxy) maxy = joints[3 * i + 1];
    }
    /* at least LEGEND_W wide; the footer has its own line under the legend */
    double s = 100, W = fmax((maxh - minh) * s + 160, LEGEND_W + 20), top = o->title ? 40 : 10;
    double base = top + fmax(maxy + 0.3, 2.0) * s, Hh = base + 70;
    double fps = o->fps > 0 ? o->fps : 20, dur = T / fps;
    double ox = 80 - minh * s;
    sb_printf(b, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.0f %.0f\">\n", W, Hh,
              W, Hh);
    sb_printf(b, "<rect width=\"100%%\" height=\"100%%\" fill=\"#ffffff\"/>\n");
    if (o->title) {
        sb_printf(b, "<text x=\"10\" y=\"24\" font-family=\"sans-serif\" font-size=\"16\">");
        esc(b, o->title);
        sb_printf(b, "</text>\n");
    }
    sb_printf(b, "<line x1=\"0\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#888888\" stroke-width=\"1.5\"/>\n", base, W,
              base);
    /* control targets of every frame, faint */
    if (o->control)
        for (int t = 0; t < T && t < o->n_control; t++)
            for (int j = 0; j < J; j++)
                if (control_on(o, J, t, j)) {
                    const float *c = o->control + ((size_t)t * J + j) * 3;
                    cross(b, ox + s * target_h(c, joints + (size_t)t * J * 3, j), base - s * c[1], 3);
                }
    /* one polyline per chain; its points are animated frame by frame (SMIL,
     * linear in between, looping) — drawn in the first frame's depth order */
    for (int c = 0; c < sk->n_chains; c++) {
        int side;
        const char *col = chain_colour(sk, c, &side);
        sb_printf(b, "<polyline fill=\"none\" stroke=\"%s\" stroke-width=\"3\" stroke-linecap=\"round\" "
                     "stroke-linejoin=\"round\" points=\"", col);
        for (int k = 0; k < sk->chain_len[c]; k++) {
            const float *p = joints + 3 * sk->chain[c][k];
            sb_printf(b, "%.1f,%.1f ", ox + s * scr_h(p), base - s * p[1]);
        }
        sb_printf(b, "\">\n<animate attributeName=\"points\" dur=\"%.3fs\" repeatCount=\"indefinite\" values=\"", dur);
        for (int t = 0; t < T; t++) {
            for (int k = 0; k < sk->chain_len[c]; k++) {
                const float *p = joints + ((size_t)t * J + sk->chain[c][k]) * 3;
                sb_printf(b, "%.1f,%.1f%s", ox + s * scr_h(p), base - s * p[1], k + 1 < sk->chain_len[c] ? " " : "");
            }
            sb_printf(b, "%s", t + 1 < T ? ";" : "");
        }
        sb_printf(b, "\"/>\n</polyline>\n");
    }
    const int hj = head_joint(sk);
    if (hj >= 0) { /* the head circle, its centre animated with the chains */
        const float *p = joints + 3 * hj;
        sb_printf(b, "<circle class=\"head\" cx=\"%.1f\" cy=\"%.1f\" r=\"%.1f\" fill=\"#ffffff\" stroke=\"#444444\" "
                     "stroke-width=\"2\">\n", ox + s * scr_h(p), base - s * (p[1] + HEAD_UP), s * HEAD_R);
        for (int axis = 0; axis < 2; axis++) {
            sb_printf(b, "<animate attributeName=\"%s\" dur=\"%.3fs\" repeatCount=\"indefinite\" values=\"",
                      axis ? "cy" : "cx", dur);
            for (int t = 0; t < T; t++) {
                const float *q = joints + ((size_t)t * J + hj) * 3;
                sb_printf(b, "%.1f%s", axis ? base - s * (q[1] + HEAD_UP) : ox + s * scr_h(q), t + 1 < T ? ";" : "");
            }
            sb_printf(b, "\"/>\n");
        }
        sb_printf(b, "</circle>\n");
    }
    legend(b, 10, base + 30);
    sb_printf(b, "<text class=\"footer\" x=\"10\" y=\"%.0f\" font-size=\"11\">%d frames, %.2f s, loops</text>\n",
              base + 52, T, dur);
    sb_printf(b, "</svg>\n");
    return 0;
}

int render_svg(const char *path, const float *joints, int T, int J, const render_opts *o)
{
    const motion_skeleton *sk;
    render_opts def = { 0 };
    if (!o) o = &def;
    if (check(joints, T, J, o, &sk)) return -1;
    strbuf b = { 0 };
    sb_printf(&b, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    if (o->animate) animation(&b, joints, T, J, o, sk);
    else filmstrip(&b, joints, T, J, o, sk);
    if (b.failed) {
        sb_free(&b);
        mola_error("%s: out of memory while drawing", path);
        return -1;
    }
    int rc = mola_write_file(path, b.buf, b.len);
    sb_free(&b);
    return rc;
}
