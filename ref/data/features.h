/* features.h — joints -> HumanML3D features exactly as the dataset makes them
 * (doc/data.md "mola features"; HumanML3D's motion_representation process_file).
 *
 * One entry point for `mola features`, `mola import`, `mola synth` and the
 * tests.  The default reproduces process_file's own output: the dataset's
 * quaternion helpers (common/quaternion.py qbetween_np, qmul_np, qrot_np,
 * quaternion_to_cont6d_np) run in float32 and the facing directions in
 * float64, and this code rounds at the same steps; the root yaw step keeps
 * process_file's sign, wrong where the facing passes through -z (a turn past
 * 180 degrees).  fix_yaw_wrap is the documented repair (doc/differences.md);
 * corpus_f64 is the double-precision implementation the procedural corpus
 * was made with (ref/infer/motion.h features_from_joints), kept so that
 * corpus keeps its bytes.
 */
#ifndef MOLA_FEATURES_H
#define MOLA_FEATURES_H

typedef struct {
    int fix_yaw_wrap;          /* make the root rotations sign-continuous before the yaw velocity */
    int corpus_f64;            /* double precision throughout, sign fix included (the corpus convention) */
    const float *tgt_offsets;  /* (J, 3) target bones: retarget first (uniform_skeleton); NULL: none */
} motion_features_opts;

/* feats (T-1, 12 J - 1) and, if processed is not NULL, the (T, J, 3)
 * positions after retarget / floor / origin / facing, from joints (T, J, 3),
 * T >= 2, J = 22 (T2M) or 21 (KIT).  o == NULL is the default (HumanML3D's
 * own output, no retarget).  Returns 0, or -1 with mola_error (bad shape,
 * non-finite input, degenerate pose, out of memory); feats is then undefined. */
int motion_features(float *feats, float *processed, const float *joints, int T, int n_joints,
                    const motion_features_opts *o);

/* Target bones (J, 3) from one pose (J, 3) as HumanML3D's
 * Skeleton.get_offsets_joints: raw direction times the float32 bone length
 * (the dataset takes frame 0 of its clip 000021 for T2M, 03950 for KIT). */
void motion_target_offsets(float *offsets, const float *pose, int n_joints);

#endif
