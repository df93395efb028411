/* render.h — pictures of a motion as SVG, pure C (doc/data.md).
 *
 * Filmstrip: every k-th frame drawn as a stick figure in its own cell
 * (centred on that frame's pelvis, seen from 45 degrees between the figure's right and
 * front), a ground line, the five kinematic chains in distinct colours
 * (left limbs blue / teal, right limbs red / orange, spine grey), and a
 * panel with the pelvis trajectory seen from above (start dot, heading
 * ticks every k frames; screen up = +z, screen right = -x, so a left turn
 * turns counter-clockwise).  Animated: one stage in world coordinates whose
 * chains are SMIL-animated polylines (20 frames/s, looping).  Control
 * targets (the non-zero joints of a (N, J, 3) control array, as `mola edit`
 * reads them) are drawn as crosses.
 */
#ifndef MOLA_RENDER_H
#define MOLA_RENDER_H

typedef struct {
    int every;            /* filmstrip stride in frames; <= 0: about 12 cells */
    int animate;          /* 1: animated SVG instead of the filmstrip */
    const char *title;    /* NULL: none */
    const float *control; /* (n_control, J, 3) or NULL; zero vectors are "no target" */
    int n_control;
    double fps;           /* <= 0: 20 */
} render_opts;

/* Write an SVG of joints (T, J, 3) (metres, y up; J = 22 T2M or 21 KIT) to
 * path (atomically).  Returns 0, or -1 with mola_error (bad sizes,
 * non-finite values, unwritable path). */
int render_svg(const char *path, const float *joints, int T, int J, const render_opts *o);

#endif
