/* motion.h — the HumanML3D / KIT-ML motion representation (doc/model.md "The motion representation").
 *
 * One frame of a motion is a feature row of n_feats numbers:
 *   [0]            root yaw velocity (half-angle convention, rad/frame)
 *   [1:3]          root linear velocity x, z in the facing frame (m/frame)
 *   [3]            root height y (m)
 *   ric  (J-1)*3   joints 1..J-1 relative to the root in x, z, rotated to face +z
 *   rot  (J-1)*6   rot6d of joints 1..J-1 (first two columns of the local rotation)
 *   vel  J*3       local velocity of all joints in the facing frame (m/frame)
 *   feet 4         foot contacts, left pair then right pair (0 or 1)
 * so n_feats = 12*J - 1: 263 for the 22-joint T2M (HumanML3D) skeleton and
 * 251 for the 21-joint KIT skeleton.  Joint arrays are (T, J, 3) in metres
 * (KIT: the dataset's own units), y up.
 *
 * Everything here is plain loops over small arrays; internal arithmetic is
 * double, I/O float (the _f64 variants exist for finite-difference checks).
 */
#ifndef MOLA_MOTION_H
#define MOLA_MOTION_H

#define MOTION_MAX_JOINTS 32
#define MOTION_T2M_JOINTS 22
#define MOTION_KIT_JOINTS 21
#define MOTION_T2M_FEATS 263
#define MOTION_KIT_FEATS 251

/* Offsets of the feature groups of one row (doc/model.md "The 263 features"). */
typedef struct {
    int n_joints; /* J */
    int n_feats;  /* 12 J - 1 */
    int ric;      /* 4 */
    int rot;      /* 4 + 3 (J-1) */
    int vel;      /* rot + 6 (J-1) */
    int feet;     /* vel + 3 J */
} motion_layout;

/* Fill *l for J joints (2 <= J <= MOTION_MAX_JOINTS).  Returns n_feats, or -1
 * (with mola_error) for an unsupported J. */
int motion_layout_of(motion_layout *l, int n_joints);
/* 263 for 22 joints, 251 for 21, 12 J - 1 in general; -1 if J is out of range. */
int motion_n_feats(int n_joints);

/* ---- normalisation (doc/model.md "Files of the dataset") -------- */

/* out (T, n_feats) = feats_norm[:, :n_feats] * std + mean, where feats_norm is
 * (T, C_in) with C_in >= n_feats (263, or 264 when the model carries the
 * extra flag channel); mean, std (n_feats,). */
void motion_denormalize(float *out, const float *feats_norm, const float *mean, const float *std,
                        int T, int C_in, int n_feats);
/* out (T, C) = (feats (T, C) - mean) / std; mean, std (C,), std > 0. */
void motion_normalize(float *out, const float *feats, const float *mean, const float *std, int T,
                      int C);
/* Backward of motion_denormalize: dnorm (T, C_in) = dfeats (T, n_feats) * std,
 * columns n_feats..C_in-1 of dnorm set to 0. */
void motion_denormalize_backward(float *dnorm, const float *dfeats, const float *std, int T,
                                 int C_in, int n_feats);

/* ---- features -> joints (doc/model.md "recover_from_ric") ------- */

/* joints (T, J, 3) metres from de-normalised feats (T, n_feats).  Only columns
 * 0..3 and the ric group are read; the yaw angle and the root xz are
 * accumulated over time exactly as HumanML3D's recover_root_rot_pos.
 * Requires 2 <= J <= MOTION_MAX_JOINTS and n_feats >= 4 + 3 (J-1); other
 * shapes zero the output. */
void recover_from_ric(float *joints, const float *feats, int T, int n_joints, int n_feats);
void recover_from_ric_f64(double *joints, const double *feats, int T, int n_joints, int n_feats);

/* Vector-Jacobian product of recover_from_ric: dfeats (T, n_feats) =
 * (d joints / d feats)^T djoints, djoints (T, J, 3), at the point feats
 * (T, n_feats).  dfeats is fully written (zero outside columns 0..3 and ric;
 * row T-1 has zero in columns 0..2, which recover_from_ric never reads). */
void recover_from_ric_backward(float *dfeats, const float *djoints, const float *feats, int T,
                               int n_joints, int n_feats);
void recover_from_ric_backward_f64(double *dfeats, const double *djoints, const double *feats,
                                   int T, int n_joints, int n_feats);

/* ---- quaternions (w, x, y, z), HumanML3D's common/quaternion.py ------- */

void quat_mul(double out[4], const double q[4], const double r[4]);   /* Hamilton product q r */
void quat_inv(double out[4], const double q[4]);                      /* conjugate */
void quat_rot(double out[3], const double q[4], const double v[3]);   /* v + 2(w u×v + u×(u×v)) */
/* The unit quaternion rotating direction v0 onto v1 (qbetween: w = |v0||v1| + v0·v1). */
void quat_between(double out[4], const double v0[3], const double v1[3]);
/* 3x3 rotation matrix (row major) of a (not necessarily unit) quaternion. */
void quat_to_matrix(double m[9], const double q[4]);
/* rot6d: the first two columns of the matrix, (m00, m10, m20, m01, m11, m21). */
void quat_to_cont6d(double out[6], const double q[4]);

/* ---- skeletons (doc/model.md "Skeleton", "KIT-ML") -------------- */

typedef struct {
    int n_joints;
    int n_chains;
    int chain_len[5];
    int chain[5][7];
    double raw_offset[MOTION_MAX_JOINTS][3]; /* unit parent -> joint directions */
    int parent[MOTION_MAX_JOINTS];           /* -1 for the root */
    int face[4];      /* r_hip, l_hip, r_shoulder, l_shoulder */
    int foot_l[2];    /* left foot joints (contact features 0, 1) */
    int foot_r[2];    /* right foot joints (contact features 2, 3) */
    int leg[2];       /* l_idx1, l_idx2: the two shin joints used for the retarget scale */
    double feet_thre; /* contact threshold on the squared per-frame displacement */
} motion_skeleton;

/* The T2M (22-joint) or KIT (21-joint) skeleton; NULL for other counts. */
const motion_skeleton *motion_skeleton_for(int n_joints);

/* ---- joints -> features (HumanML3D's motion_representation process_file) */

/* feats (T-1, n_feats) from joints (T, J, 3), T >= 2, J = 22 (T2M, foot
 * threshold 0.002) or 21 (KIT, 0.05).  Follows process_file after the
 * skeleton retarget: floor (lowest y over the clip -> 0), origin at the first
 * root x/z, turn so the first frame faces +z (face joints), inverse
 * kinematics on the chain (HumanML3D's order of the face joints, see
 * motion.c) with the facing direction smoothed by a Gaussian
 * of sigma 20 frames, root yaw velocity arcsin(y of q_{t+1} q_t^-1),
 * facing-frame root velocity, ric positions, rot6d, local velocities, foot
 * contacts, all in double precision.  This is the procedural corpus's
 * convention (mola synth; ref/data/features.h motion_features with
 * corpus_f64); the dataset's own output, float32 steps and sign included, is
 * motion_features' default (doc/data.md "mola features"), which also takes
 * frame 0's root rotation as the identity as the dataset does.  One deliberate difference: the root rotations are made
 * sign-continuous before the yaw velocity is taken, which fixes
 * HumanML3D's wrong-signed yaw step when a clip turns past 180 degrees (and
 * changes nothing for clips that do not).
 * If processed is not NULL it receives the (T, J, 3) positions after
 * floor/origin/facing.  recover_from_ric(feats) reproduces frames 0..T-2 of
 * them turned rigidly about the vertical axis through the origin by the
 * frame-0 root rotation (the smoothed facing of frame 0 is not exactly +z,
 * and recover_from_ric starts at yaw 0); HumanML3D's new_joints are those
 * recovered positions.  Returns 0, or -1 with mola_error for T < 2, an unsupported J,
 * non-finite input or out of memory. */
int features_from_joints(float *feats, float *processed, const float *joints, int T, int n_joints);

/* Retarget joints (T, J, 3) in place onto a skeleton with the bone offsets
 * tgt_offsets (J, 3) (HumanML3D uniform_skeleton: IK of the source, root
 * trajectory scaled by the ratio of leg lengths, FK with the target bones).
 * Returns 0 or -1 (mola_error). */
int motion_retarget(float *joints, const float *tgt_offsets, int T, int n_joints);

/* Bone offsets (J, 3) of one pose (J, 3): raw_offset[j] * |p_j - p_parent(j)|. */
void motion_skeleton_offsets(float *offsets, const float *pose, int n_joints);

#endif
