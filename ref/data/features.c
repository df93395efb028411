/* features.c — joints -> HumanML3D features as the dataset makes them (see
 * features.h, doc/data.md "mola features").
 *
 * HumanML3D's motion_representation process_file mixes two precisions: its
 * positions and facing directions are numpy float64 until the first quaternion
 * step, and every quaternion helper of common/quaternion.py (qbetween_np,
 * qmul_np, qinv_np, qrot_np, quaternion_to_cont6d_np) casts to torch float32.
 * The differences matter where process_file is ill-conditioned: qbetween of
 * nearly opposite vectors (a facing near -z, an arm raised against its raw
 * offset) amplifies the rounding of its inputs a thousandfold.  So this file
 * rounds where the dataset rounds: float variables for the float32 steps,
 * double for the float64 ones.  Quaternions are (w, x, y, z). */
#include "features.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "infer/motion.h"
#include "io/util.h"

/* ---- float32 quaternion helpers (common/quaternion.py, torch float) ---- */

static void cross_f(float o[3], const float a[3], const float b[3])
{
    float x = a[1] * b[2] - a[2] * b[1];
    float y = a[2] * b[0] - a[0] * b[2];
    float z = a[0] * b[1] - a[1] * b[0];
    o[0] = x, o[1] = y, o[2] = z;
}

/* q r, with the terms in qmul's order (the outer product r q^T). */
static void qmul_f(float o[4], const float q[4], const float r[4])
{
    float w = r[0] * q[0] - r[1] * q[1] - r[2] * q[2] - r[3] * q[3];
    float x = r[0] * q[1] + r[1] * q[0] - r[2] * q[3] + r[3] * q[2];
    float y = r[0] * q[2] + r[1] * q[3] + r[2] * q[0] - r[3] * q[1];
    float z = r[0] * q[3] - r[1] * q[2] + r[2] * q[1] + r[3] * q[0];
    o[0] = w, o[1] = x, o[2] = y, o[3] = z;
}

static void qinv_f(float o[4], const float q[4])
{
    o[0] = q[0], o[1] = -q[1], o[2] = -q[2], o[3] = -q[3];
}

/* qrot: v + 2 (w u×v + u×(u×v)). */
static void qrot_f(float o[3], const float q[4], const float v[3])
{
    float uv[3], uuv[3];
    cross_f(uv, q + 1, v);
    cross_f(uuv, q + 1, uv);
    for (int i = 0; i < 3; i++) o[i] = v[i] + 2.0f * (q[0] * uv[i] + uuv[i]);
}

static float sumsq3_f(const float v[3])
{
    return v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
}

/* qbetween: w = sqrt(|v0|^2 |v1|^2) + v0·v1, then normalised (0/0 for
 * exactly opposite vectors, as in the dataset; caught as non-finite). */
static void qbetween_f(float o[4], const float v0[3], const float v1[3])
{
    float c[3];
    cross_f(c, v0, v1);
    float w = sqrtf(sumsq3_f(v0) * sumsq3_f(v1)) + (v0[0] * v1[0] + v0[1] * v1[1] + v0[2] * v1[2]);
    float n = sqrtf(w * w + c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    o[0] = w / n, o[1] = c[0] / n, o[2] = c[1] / n, o[3] = c[2] / n;
}

/* quaternion_to_cont6d: columns 0 and 1 of quaternion_to_matrix. */
static void cont6d_f(float o[6], const float q[4])
{
    float r = q[0], i = q[1], j = q[2], k = q[3];
    float two_s = 2.0f / (r * r + i * i + j * j + k * k);
    o[0] = 1.0f - two_s * (j * j + k * k);
    o[1] = two_s * (i * j + k * r);
    o[2] = two_s * (i * k - j * r);
    o[3] = two_s * (i * j - k * r);
    o[4] = 1.0f - two_s * (i * i + k * k);
    o[5] = two_s * (j * k + i * r);
}

/* ---- inverse / forward kinematics (common/skeleton.py) ------------------ */

/* unit(cross(y, unit(across))) = (a_z, 0, -a_x) / |.| in float64, where the
 * across vector and its normalisation are float32 when the positions are
 * (f32), float64 otherwise.  ik_order: inverse_kinematics_np reads the face
 * joints as (l_hip, r_hip, sdr_r, sdr_l); process_file's initial facing as
 * (r_hip, l_hip, sdr_r, sdr_l) (see ref/infer/motion.c facing_dir). */
static void facing64(double fwd[3], const double *p, const int face[4], int ik_order, int f32)
{
    int a = ik_order ? face[1] : face[0], b = ik_order ? face[0] : face[1];
    double ac[3];
    if (f32) {
        float af[3];
        for (int k = 0; k < 3; k++) {
            float hips = (float)p[3 * a + k] - (float)p[3 * b + k];
            float sdr = (float)p[3 * face[2] + k] - (float)p[3 * face[3] + k];
            af[k] = hips + sdr;
        }
        float n = sqrtf(sumsq3_f(af));
        for (int k = 0; k < 3; k++) ac[k] = af[k] / n;
    } else {
        for (int k = 0; k < 3; k++)
            ac[k] = (p[3 * a + k] - p[3 * b + k]) + (p[3 * face[2] + k] - p[3 * face[3] + k]);
        double n = sqrt(ac[0] * ac[0] + ac[1] * ac[1] + ac[2] * ac[2]);
        for (int k = 0; k < 3; k++) ac[k] /= n;
    }
    fwd[0] = ac[2], fwd[1] = 0.0, fwd[2] = -ac[0];
}

static void unit64(double v[3])
{
    double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    v[0] /= n, v[1] /= n, v[2] /= n;
}

/* The float32 rotation taking the float64 direction f onto +z. */
static void root_quat(float q[4], const double f[3])
{
    static const float zplus[3] = {0, 0, 1};
    float ff[3] = {(float)f[0], (float)f[1], (float)f[2]};
    qbetween_f(q, ff, zplus);
}

/* scipy.ndimage.gaussian_filter1d(x, 20, axis=0, mode='nearest') of (T, 3),
 * truncate 4 (radius 80), in place; tmp (T, 3). */
static void smooth_nearest(double *x, double *tmp, int T)
{
    enum { RADIUS = 80 };
    const double sigma = 20.0;
    double w[2 * RADIUS + 1], sum = 0;
    for (int i = -RADIUS; i <= RADIUS; i++) sum += w[i + RADIUS] = exp(-0.5 / (sigma * sigma) * i * i);
    for (int i = 0; i <= 2 * RADIUS; i++) w[i] /= sum;
    for (int t = 0; t < T; t++)
        for (int k = 0; k < 3; k++) {
            double acc = 0;
            for (int i = -RADIUS; i <= RADIUS; i++) {
                int s = t + i < 0 ? 0 : t + i >= T ? T - 1 : t + i;
                acc += w[i + RADIUS] * x[3 * s + k];
            }
            tmp[3 * t + k] = acc;
        }
    memcpy(x, tmp, sizeof(double) * 3 * (size_t)T);
}

/* inverse_kinematics_np: quat (T, J, 4) float32 local rotations (root
 * first) of P (T, J, 3), whose values are float32 when f32.  Each chain
 * restarts from the root rotation.  The root rotation of frame 0 is the
 * identity: inverse_kinematics_np sets root_quat[0] = (1, 0, 0, 0) before the
 * chains (HumanML3D's common/skeleton.py as the dataset was made, see
 * legacy/common/skeleton.py there), so frame 0's ric, local velocities, the
 * rotations of the joints whose chain starts at the root's rotation (1, 2,
 * 3, 13, 14) and the first yaw step are taken in the world frame left by the
 * +z facing step.  Returns -1 on out of memory. */
static int ik_f32(float *quat, const double *P, int T, const motion_skeleton *sk, int smooth, int f32)
{
    int J = sk->n_joints;
    double *fwd = malloc(sizeof(double) * 6 * (size_t)T);
    if (!fwd) {
        mola_error("inverse kinematics: out of memory (%d frames)", T);
        return -1;
    }
    for (int t = 0; t < T; t++) facing64(fwd + 3 * t, P + (size_t)t * J * 3, sk->face, 1, f32);
    if (smooth) smooth_nearest(fwd, fwd + 3 * (size_t)T, T);
    for (int t = 0; t < T; t++) {
        const double *p = P + (size_t)t * J * 3;
        float *q = quat + (size_t)t * J * 4;
        unit64(fwd + 3 * t);
        root_quat(q, fwd + 3 * t);
        if (t == 0) q[0] = 1.0f, q[1] = q[2] = q[3] = 0.0f;
        for (int c = 0; c < sk->n_chains; c++) {
            float R[4];
            memcpy(R, q, sizeof R);
            for (int i = 0; i + 1 < sk->chain_len[c]; i++) {
                int a = sk->chain[c][i], b = sk->chain[c][i + 1];
                float v[3], u[3], ruv[4], Ri[4];
                if (f32) {
                    for (int k = 0; k < 3; k++) v[k] = (float)p[3 * b + k] - (float)p[3 * a + k];
                    float n = sqrtf(sumsq3_f(v));
                    for (int k = 0; k < 3; k++) v[k] /= n;
                } else {
                    double d[3] = {p[3 * b] - p[3 * a], p[3 * b + 1] - p[3 * a + 1], p[3 * b + 2] - p[3 * a + 2]};
                    unit64(d);
                    for (int k = 0; k < 3; k++) v[k] = (float)d[k];
                }
                for (int k = 0; k < 3; k++) u[k] = (float)sk->raw_offset[b][k];
                qbetween_f(ruv, u, v);
                qinv_f(Ri, R);
                qmul_f(q + 4 * b, Ri, ruv);
                qmul_f(R, R, q + 4 * b);
            }
        }
    }
    free(fwd);
    return 0;
}

void motion_target_offsets(float *offsets, const float *pose, int n_joints)
{
    // offsets (J, 3), pose (J, 3)
    const motion_skeleton *sk = motion_skeleton_for(n_joints);
    memset(offsets, 0, sizeof(float) * 3 * (size_t)n_joints);
    for (int j = 1; j < n_joints; j++) {
        int p = sk->parent[j];
        double d = 0;
        for (int k = 0; k < 3; k++) {
            double e = (double)pose[3 * j + k] - pose[3 * p + k];
            d += e * e;
        }
        float len = (float)sqrt(d);
        for (int k = 0; k < 3; k++) offsets[3 * j + k] = len * (float)sk->raw_offset[j][k];
    }
}

/* uniform_skeleton in place on P (T, J, 3) float64: IK of the source
 * (unsmoothed), root trajectory scaled by the ratio of the leg lengths
 * (float32), FK with the target bones tgt (J, 3). */
static int retarget_f32(double *P, const float *tgt, int T, const motion_skeleton *sk)
{
    int J = sk->n_joints;
    float src[3 * MOTION_MAX_JOINTS], pose0[3 * MOTION_MAX_JOINTS];
    for (int i = 0; i < 3 * J; i++) pose0[i] = (float)P[i];
    motion_target_offsets(src, pose0, J);
    float sl = 0, tl = 0;
    for (int i = 0; i < 2; i++) {
        float ms = 0, mt = 0;
        for (int k = 0; k < 3; k++) {
            ms = fmaxf(ms, fabsf(src[3 * sk->leg[i] + k]));
            mt = fmaxf(mt, fabsf(tgt[3 * sk->leg[i] + k]));
        }
        sl += ms, tl += mt;
    }
    if (!(sl > 0) || !(tl > 0)) {
        mola_error("retarget: zero leg length");
        return -1;
    }
    float scale = tl / sl;
    float *quat = malloc(sizeof(float) * 4 * (size_t)T * J);
    if (!quat || ik_f32(quat, P, T, sk, 0, 0)) {
        if (!quat) mola_error("retarget: out of memory (%d frames)", T);
        free(quat);
        return -1;
    }
    for (int t = 0; t < T; t++) {
        double *p = P + (size_t)t * J * 3;
        const float *q = quat + (size_t)t * J * 4;
        for (int k = 0; k < 3; k++) p[k] *= (double)scale;
        for (int c = 0; c < sk->n_chains; c++) {
            float R[4], o[3];
            memcpy(R, q, sizeof R);
            for (int i = 1; i < sk->chain_len[c]; i++) {
                int b = sk->chain[c][i], a = sk->chain[c][i - 1];
                qmul_f(R, R, q + 4 * b);
                qrot_f(o, R, tgt + 3 * b);
                for (int k = 0; k < 3; k++) p[3 * b + k] = (double)o[k] + p[3 * a + k];
            }
        }
    }
    free(quat);
    return 0;
}

/* ---- process_file ------------------------------------------------------ */

/* Floor, origin and +z facing of P (T, J, 3) in place: float64 until the
 * facing rotation, whose float32 result (qrot_np) is stored back. */
static void floor_origin_face(double *P, int T, const motion_skeleton *sk)
{
    size_t n = (size_t)T * sk->n_joints;
    double floor_y = P[1];
    for (size_t i = 0; i < n; i++) floor_y = P[3 * i + 1] < floor_y ? P[3 * i + 1] : floor_y;
    for (size_t i = 0; i < n; i++) P[3 * i + 1] -= floor_y;
    double f0[3], ox = P[0], oz = P[2];
    facing64(f0, P, sk->face, 0, 0); /* from frame 0 before the origin shift: a difference */
    unit64(f0);
    float q0[4];
    root_quat(q0, f0);
    for (size_t i = 0; i < n; i++) {
        float v[3] = {(float)(P[3 * i] - ox), (float)P[3 * i + 1], (float)(P[3 * i + 2] - oz)}, o[3];
        qrot_f(o, q0, v);
        for (int k = 0; k < 3; k++) P[3 * i + k] = o[k];
    }
}

/* One feature row f (12 J - 1) from frames p, pn (J, 3, float32 values),
 * local rotations q (J, 4) of frame t, root rotations r, rn of t, t+1. */
static void feature_row(float *f, const double *p, const double *pn, const float *q, const float *r,
                        const float *rn, const motion_skeleton *sk, const motion_layout *L)
{
    int J = sk->n_joints;
    float ri[4], rv[4], d[3], o[3];
    qinv_f(ri, r);
    qmul_f(rv, rn, ri);
    f[0] = asinf(rv[2] > 1.0f ? 1.0f : rv[2] < -1.0f ? -1.0f : rv[2]);
    for (int k = 0; k < 3; k++) d[k] = (float)pn[k] - (float)p[k];
    qrot_f(o, rn, d);
    f[1] = o[0], f[2] = o[2], f[3] = (float)p[1];
    for (int j = 1; j < J; j++) {
        float rel[3] = {(float)p[3 * j] - (float)p[0], (float)p[3 * j + 1], (float)p[3 * j + 2] - (float)p[2]};
        qrot_f(f + L->ric + 3 * (j - 1), r, rel);
        cont6d_f(f + L->rot + 6 * (j - 1), q + 4 * j);
    }
    for (int j = 0; j < J; j++) {
        for (int k = 0; k < 3; k++) d[k] = (float)pn[3 * j + k] - (float)p[3 * j + k];
        qrot_f(f + L->vel + 3 * j, r, d);
    }
    const int *feet[2] = {sk->foot_l, sk->foot_r};
    for (int s = 0; s < 2; s++)
        for (int i = 0; i < 2; i++) {
            int j = feet[s][i];
            for (int k = 0; k < 3; k++) d[k] = (float)pn[3 * j + k] - (float)p[3 * j + k];
            f[L->feet + 2 * s + i] = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < (float)sk->feet_thre ? 1.0f : 0.0f;
        }
}

/* The double-precision corpus convention: ref/infer/motion.c. */
static int features_corpus(float *feats, float *processed, const float *joints, int T, int J,
                           const float *tgt)
{
    if (!tgt) return features_from_joints(feats, processed, joints, T, J);
    float *tmp = malloc(sizeof(float) * 3 * (size_t)T * J);
    if (!tmp) {
        mola_error("features: out of memory (%d frames)", T);
        return -1;
    }
    memcpy(tmp, joints, sizeof(float) * 3 * (size_t)T * J);
    int rc = motion_retarget(tmp, tgt, T, J) ? -1 : features_from_joints(feats, processed, tmp, T, J);
    free(tmp);
    return rc;
}

static int check_input(const float *joints, int T, int J, const motion_skeleton *sk)
{
    if (!sk) {
        mola_error("features: %d joints (need 22 for T2M or 21 for KIT)", J);
        return -1;
    }
    if (T < 2) {
        mola_error("features: %d frames (need at least 2)", T);
        return -1;
    }
    for (size_t i = 0; i < (size_t)T * J * 3; i++)
        if (!isfinite(joints[i])) {
            mola_error("features: NaN or Inf in the joints (frame %zu)", i / (3 * (size_t)J));
            return -1;
        }
    return 0;
}

static int rows_finite(const float *feats, int rows, int n_feats)
{
    for (int t = 0; t < rows; t++)
        for (int i = 0; i < n_feats; i++)
            if (!isfinite(feats[(size_t)t * n_feats + i])) {
                mola_error("features: degenerate pose at frame %d (a zero-length bone, a bone "
                           "opposite its rest direction, or an undefined facing direction)", t);
                return -1;
            }
    return 0;
}

int motion_features(float *feats, float *processed, const float *joints, int T, int J,
                    const motion_features_opts *o)
{
    // feats (T-1, 12 J - 1), processed (T, J, 3) or NULL, joints (T, J, 3)
    static const motion_features_opts dflt = {0, 0, NULL};
    const motion_skeleton *sk = motion_skeleton_for(J);
    if (!o) o = &dflt;
    if (check_input(joints, T, J, sk)) return -1;
    if (o->corpus_f64) return features_corpus(feats, processed, joints, T, J, o->tgt_offsets);
    motion_layout L;
    motion_layout_of(&L, J);
    size_t n = (size_t)T * J;
    double *P = malloc(sizeof(double) * 3 * n);     /* (T, J, 3) */
    float *quat = malloc(sizeof(float) * 4 * n);    /* (T, J, 4) local rotations */
    float *root = malloc(sizeof(float) * 4 * (size_t)T); /* (T, 4) r_rot */
    int rc = -1;
    if (!P || !quat || !root) {
        mola_error("features: out of memory (%d frames)", T);
        goto done;
    }
    for (size_t i = 0; i < 3 * n; i++) P[i] = joints[i];
    if (o->tgt_offsets && retarget_f32(P, o->tgt_offsets, T, sk)) goto done;
    floor_origin_face(P, T, sk);
    if (processed)
        for (size_t i = 0; i < 3 * n; i++) processed[i] = (float)P[i];
    if (ik_f32(quat, P, T, sk, 1, 1)) goto done;
    for (int t = 0; t < T; t++) memcpy(root + 4 * t, quat + (size_t)t * J * 4, sizeof(float) * 4);
    /* doc/differences.md "The yaw step past 180 degrees": qfix on the root */
    for (int t = 1; t < T && o->fix_yaw_wrap; t++) {
        float *q = root + 4 * t, *qp = q - 4;
        if (q[0] * qp[0] + q[1] * qp[1] + q[2] * qp[2] + q[3] * qp[3] < 0)
            for (int k = 0; k < 4; k++) q[k] = -q[k];
    }
    for (int t = 0; t + 1 < T; t++)
        feature_row(feats + (size_t)t * L.n_feats, P + (size_t)t * J * 3, P + (size_t)(t + 1) * J * 3,
                    quat + (size_t)t * J * 4, root + 4 * t, root + 4 * (t + 1), sk, &L);
    rc = rows_finite(feats, T - 1, L.n_feats);
done:
    free(P), free(quat), free(root);
    return rc;
}
