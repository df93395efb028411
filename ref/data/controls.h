/* controls.h — control signals for editing (doc/model.md
 * "Editing", tasks of the release).
 *
 * A control is (N, J, 3) float32 in metres, y up, HumanML3D's world (the
 * motion starts at the origin facing +z, +x to its left); a zero entry is
 * free.  Builders write a whole control (unconstrained entries zero).
 */
#ifndef MOLA_CONTROLS_H
#define MOLA_CONTROLS_H

#include "io/io.h"

/* Path shapes for joint 0 (the pelvis). */
enum { CTRL_PATH_STRAIGHT = 0, CTRL_PATH_ZIGZAG, CTRL_PATH_CIRCLE };

/* Lower body of the T2M skeleton (pelvis, hips, knees, ankles, feet), the
 * joints upper-body editing keeps. */
#define CTRL_N_LOWER 9
extern const int ctrl_lower_body[CTRL_N_LOWER]; /* {0, 1, 2, 4, 5, 7, 8, 10, 11} */

/* Path following: control (N, J, 3) with the pelvis on every frame at
 * height `height` (m; the release's examples: about 0.95), `dist` metres:
 *   straight: x = 0, z = dist * n / (N - 1)
 *   zigzag:   z as straight (dist forward), x a triangle wave of amplitude
 *             0.4 m and 2.5 periods over the N frames (close to the
 *             release's zigzag)
 *   circle:   one full circle of circumference dist, starting at the origin
 *             heading +z and turning left (towards +x)
 * Frame 0 is at x = z = 0 (so only its height is constrained, as in the
 * release).  Returns 0, or -1 (mola_error) for an unknown shape, N < 2,
 * J < 1 or a non-positive distance / height. */
int ctrl_path(float *control, int N, int J, int shape, double dist, double height);

/* Path following from a trajectory file: path (N, 3) pelvis positions, or
 * (N, J', 3) joints whose joint 0 is taken.  out (N, J, 3). */
int ctrl_path_from(float *control, const float *path, int N, int J, int stride);

/* In-betweening: all J joints on frames 0..k-1 from start (k, J, 3) and on
 * frames N-k..N-1 from end (k, J, 3).  2 k <= N. */
int ctrl_inbetween(float *control, const float *start, const float *end, int k, int N, int J);

/* A standing rest pose (J = 22, T2M): the synth corpus' mean body of 1.75 m
 * with the lowest joint on the floor, pelvis at x = z = 0, facing +z,
 * shifted by (dx, 0, dz).  pose (22, 3). */
void ctrl_rest_pose(float *pose, double dx, double dz);

/* Upper-body editing: the lower-body joints (ctrl_lower_body) of ref
 * (N, J, 3) on every frame; the rest free.  J = 22. */
int ctrl_upper_body(float *control, const float *ref, int N, int J);

/* Count of constrained (non-zero) entries (frame, joint) of a control. */
long ctrl_count(const float *control, int N, int J);

/* Read a control file: float32 (N, J, 3) with min_frames <= N <= max_frames,
 * finite, at least one non-zero entry.  Errors name the file and the
 * expected shape. */
int ctrl_read(const char *path, tensor *t, int J, int min_frames, int max_frames);

/* Build a control from a spec string (the CLI's --control when it is not a
 * .npy file):
 *   path:straight | path:zigzag | path:circle   (N frames, dist m)
 *   path:FILE.npy                               ((M, 3) or (M, J', 3), first N frames)
 *   inbetween                                   (rest pose at the origin, the same 2 m ahead at the end)
 *   inbetween:FILE.npy                          (a joints file: its first 4 and last 4 frames)
 *   upper:FILE.npy                              (a joints file: its lower body, first N frames)
 * *out (N, J, 3) newly allocated; N: frames wanted (for FILE inputs at most
 * the file's length; 0: the file's length, or 100 without a file).
 * Returns 0, or -1 (mola_error naming the spec). */
int ctrl_build(float **out, int *N, int J, const char *spec, double dist);

#endif
