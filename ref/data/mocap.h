/* mocap.h — real motion capture in: CMU ASF/AMC and BVH, retargeted to the
 * 22 SMPL joints of HumanML3D (doc/model.md "CMU ASF/AMC").
 *
 * Everything parses from memory buffers and validates as it goes: unknown
 * keywords or bones, wrong value counts, truncated files, non-finite or huge
 * numbers, too deep or too large hierarchies are one-line errors naming the
 * file and line ("02_01.amc: line 812: bone 'lfemur' has 4 values, expected
 * 3").  Positions come out in metres, y up, at the file's frame rate.
 */
#ifndef MOLA_MOCAP_H
#define MOLA_MOCAP_H

#include <stddef.h>

#define MOCAP_J 22
#define MOCAP_MAX_BONES 64
#define MOCAP_MAX_FRAMES 2000000

/* ---- ASF / AMC (CMU) -------------------------------------------------- */

typedef struct {
    char name[32];
    double dir[3];     /* unit direction in the rest pose (global frame) */
    double length;     /* metres */
    double C[9], Cinv[9]; /* axis rotation and its inverse (row major) */
    int ndof;
    int dof[3];        /* 0 rx, 1 ry, 2 rz in AMC value order */
    int parent;        /* index into bones; -1 for children of the root */
} asf_bone;

typedef struct {
    int n_bones;                 /* without the root */
    asf_bone bones[MOCAP_MAX_BONES];
    int order[MOCAP_MAX_BONES];  /* bones in parent-before-child order */
    int n_order;
    int root_order[6];           /* the root's AMC values: 0..2 TX TY TZ, 3..5 RX RY RZ */
    double root_C[9], root_Cinv[9];
    double root_pos[3];          /* metres */
    double scale;                /* metres per file length unit: 0.0254 / length */
    int degrees;                 /* angle deg (1) or rad (0) */
} asf_skeleton;

/* Parse an ASF text (n bytes; need not be NUL-terminated). */
int asf_parse(asf_skeleton *s, const char *text, size_t n, const char *name);

/* Parse an AMC text against s and run forward kinematics (doc/model.md
 * "Forward kinematics": L_b = C_b M_b C_b^-1, R_b = R_parent L_b, end_b =
 * start_b + R_b dir_b length_b).
 * *joints (T, 22, 3) metres (malloc'd, the caller frees) with the mapping
 * below; if bone_ends is not NULL it receives (T, n_bones + 1, 3): the root
 * position, then the end of every bone in s->bones order.
 * 22-joint mapping (doc/model.md "Joints that correspond to the 22 SMPL joints"): pelvis = root; hips =
 * start of l/rfemur; knees = start of l/rtibia; ankles = start of l/rfoot;
 * feet = start of l/rtoes; spine1, spine2, spine3 = start of upperback,
 * thorax, lowerneck (the ends of lowerback, upperback, thorax: the starts of
 * lowerback would coincide with the root); neck = start of upperneck; head =
 * start of head; collars = the middle of l/rclavicle (its start is spine3's
 * point and its end the shoulder's); shoulders = start of l/rhumerus;
 * elbows = start of l/rradius; wrists = start of l/rwrist. */
int amc_parse(float **joints, float **bone_ends, int *T, const asf_skeleton *s, const char *text, size_t n,
              const char *name);

/* Read both files from disk. */
int mocap_read_asf_amc(const char *asf_path, const char *amc_path, float **joints, float **bone_ends, int *T,
                       asf_skeleton *skel_out);

/* ---- BVH ------------------------------------------------------------- */

/* Parse a BVH text: HIERARCHY (ROOT / JOINT / End Site, OFFSET, CHANNELS
 * with X/Y/Z position and rotation channels in any order; a joint's rotation
 * is the product of its rotation channels in the listed order) and MOTION
 * (Frames, Frame Time, Frames x channels numbers).  Maps joint names to the
 * 22 joints: the root is the pelvis; per side the hip is the joint named
 * UpLeg / UpperLeg / Thigh / Femur / Hip (with a Left / L / L_ prefix, any
 * case), then knee, ankle and foot are its first descendants; the wrist is
 * Wrist (else Hand), elbow / shoulder / collar its parents; head is Head,
 * neck its parent; spine1..3 are picked evenly from the joints between the
 * pelvis and the neck (at least 3 needed).  scale: metres per file unit;
 * <= 0 guesses from the rest pose's height (metres, centimetres or inches).
 * *joints (T, 22, 3) metres, *fps = 1 / Frame Time. */
int bvh_parse(float **joints, int *T, double *fps, const char *text, size_t n, const char *name, double scale);
int mocap_read_bvh(const char *path, float **joints, int *T, double *fps, double scale);

/* ---- frame rate -------------------------------------------------------- */

/* Resample (T_in, J, 3) from fps_in to fps_out: every k-th frame when
 * fps_in / fps_out is an integer k (what HumanML3D does with AMASS), linear
 * interpolation otherwise.  *out malloc'd (T_out, J, 3). */
int mocap_resample(float **out, int *T_out, const float *in, int T_in, int J, double fps_in, double fps_out);

#endif
