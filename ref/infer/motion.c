/* motion.c — HumanML3D / KIT-ML motion representation (see motion.h and
 * doc/model.md "The motion representation").  Quaternions are (w, x, y, z) as in HumanML3D's
 * common/quaternion.py; all internal arithmetic is double. */
#include "motion.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "io/util.h"

/* ---- layout ---------------------------------------------------------- */

int motion_n_feats(int n_joints)
{
    if (n_joints < 2 || n_joints > MOTION_MAX_JOINTS) return -1;
    return 12 * n_joints - 1; /* 4 + 3(J-1) + 6(J-1) + 3J + 4 */
}

int motion_layout_of(motion_layout *l, int n_joints)
{
    int n = motion_n_feats(n_joints);
    if (n < 0) {
        mola_error("motion: unsupported joint count %d (2..%d)", n_joints, MOTION_MAX_JOINTS);
        return -1;
    }
    l->n_joints = n_joints;
    l->n_feats = n;
    l->ric = 4;
    l->rot = 4 + 3 * (n_joints - 1);
    l->vel = l->rot + 6 * (n_joints - 1);
    l->feet = l->vel + 3 * n_joints;
    return n;
}

/* ---- normalisation --------------------------------------------------- */

void motion_denormalize(float *out, const float *feats_norm, const float *mean, const float *std,
                        int T, int C_in, int n_feats)
{
    // out (T, n_feats), feats_norm (T, C_in), mean/std (n_feats)
    for (int t = 0; t < T; t++) {
        const float *x = feats_norm + (size_t)t * C_in;
        float *o = out + (size_t)t * n_feats;
        for (int i = 0; i < n_feats; i++) o[i] = x[i] * std[i] + mean[i];
    }
}

void motion_normalize(float *out, const float *feats, const float *mean, const float *std, int T,
                      int C)
{
    // out (T, C), feats (T, C), mean/std (C)
    for (int t = 0; t < T; t++)
        for (int i = 0; i < C; i++)
            out[(size_t)t * C + i] = (feats[(size_t)t * C + i] - mean[i]) / std[i];
}

void motion_denormalize_backward(float *dnorm, const float *dfeats, const float *std, int T,
                                 int C_in, int n_feats)
{
    // dnorm (T, C_in), dfeats (T, n_feats)
    for (int t = 0; t < T; t++) {
        float *d = dnorm + (size_t)t * C_in;
        for (int i = 0; i < n_feats; i++) d[i] = dfeats[(size_t)t * n_feats + i] * std[i];
        for (int i = n_feats; i < C_in; i++) d[i] = 0.0f;
    }
}

/* ---- recover_from_ric ------------------------------------------------ */
/* Frame t uses the yaw a_t = sum_{s<t} f_s[0] and the quaternion
 * q_t = (cos a_t, 0, sin a_t, 0); its inverse (c, 0, -s, 0) rotates a vector
 * v by v + 2(w u×v + u×(u×v)) with u = (0, -s, 0), which is
 *   x' = vx - 2cs vz - 2s² vx,   z' = vz + 2cs vx - 2s² vz,   y' = vy.
 * Root: r_t.xz = sum_{1<=k<=t} rot(q_k^-1, (f_{k-1}[1], 0, f_{k-1}[2])),
 * r_t.y = f_t[3]; joint j >= 1: rot(q_t^-1, ric_j) + (r_t.x, 0, r_t.z). */

/* Rotate (vx, vz) by q^-1 for q = (c, 0, s, 0), the exact expression torch evaluates. */
static void yaw_inv_rot(double *ox, double *oz, double c, double s, double vx, double vz)
{
    double cs2 = 2.0 * c * s, ss2 = 2.0 * s * s;
    *ox = vx - cs2 * vz - ss2 * vx;
    *oz = vz + cs2 * vx - ss2 * vz;
}

/* d/da of yaw_inv_rot at angle a: d(2cs)/da = 2(c² - s²), d(2s²)/da = 4cs. */
static void yaw_inv_rot_da(double *ox, double *oz, double c, double s, double vx, double vz)
{
    double dcs2 = 2.0 * (c * c - s * s), dss2 = 4.0 * c * s;
    *ox = -dcs2 * vz - dss2 * vx;
    *oz = dcs2 * vx - dss2 * vz;
}

/* One output frame: joints_row (J, 3) from feats_row at yaw a and root xz (rx, rz). */
static void ric_frame(double *joints_row, const double *feats_row, double a, double rx, double rz,
                      int J)
{
    double c = cos(a), s = sin(a);
    joints_row[0] = rx;
    joints_row[1] = feats_row[3];
    joints_row[2] = rz;
    for (int j = 1; j < J; j++) {
        const double *p = feats_row + 4 + 3 * (j - 1);
        double x, z;
        yaw_inv_rot(&x, &z, c, s, p[0], p[2]);
        joints_row[3 * j + 0] = x + rx;
        joints_row[3 * j + 1] = p[1];
        joints_row[3 * j + 2] = z + rz;
    }
}

/* 1 when J and n_feats describe a layout the stack buffers hold */
static int ric_shape_ok(int J, int n_feats)
{
    return J >= 2 && J <= MOTION_MAX_JOINTS && n_feats >= 4 + 3 * (J - 1);
}

void recover_from_ric_f64(double *joints, const double *feats, int T, int J, int n_feats)
{
    // joints (T, J, 3), feats (T, n_feats)
    if (!ric_shape_ok(J, n_feats)) {
        if (J > 0) memset(joints, 0, sizeof(double) * (size_t)(T > 0 ? T : 0) * J * 3);
        return;
    }
    double a = 0.0, rx = 0.0, rz = 0.0;
    for (int t = 0; t < T; t++) {
        const double *f = feats + (size_t)t * n_feats;
        if (t > 0) {
            const double *fp = f - n_feats; /* f_{t-1} */
            a += fp[0];
            double dx, dz;
            yaw_inv_rot(&dx, &dz, cos(a), sin(a), fp[1], fp[2]);
            rx += dx;
            rz += dz;
        }
        ric_frame(joints + (size_t)t * J * 3, f, a, rx, rz, J);
    }
}

void recover_from_ric(float *joints, const float *feats, int T, int J, int n_feats)
{
    // joints (T, J, 3), feats (T, n_feats); rows converted to double on the fly
    if (!ric_shape_ok(J, n_feats)) {
        if (J > 0) memset(joints, 0, sizeof(float) * (size_t)(T > 0 ? T : 0) * J * 3);
        return;
    }
    double row[4 + 3 * MOTION_MAX_JOINTS], prev[3] = {0, 0, 0}, out[3 * MOTION_MAX_JOINTS];
    double a = 0.0, rx = 0.0, rz = 0.0;
    int nr = 4 + 3 * (J - 1);
    for (int t = 0; t < T; t++) {
        const float *f = feats + (size_t)t * n_feats;
        for (int i = 0; i < nr; i++) row[i] = f[i];
        if (t > 0) {
            a += prev[0];
            double dx, dz;
            yaw_inv_rot(&dx, &dz, cos(a), sin(a), prev[1], prev[2]);
            rx += dx;
            rz += dz;
        }
        ric_frame(out, row, a, rx, rz, J);
        for (int i = 0; i < 3 * J; i++) joints[(size_t)t * J * 3 + i] = (float)out[i];
        prev[0] = row[0];
        prev[1] = row[1];
        prev[2] = row[2];
    }
}

/* Backward of one frame.  Given the upstream gradient g (J, 3) of frame t,
 * writes d ric and d f_t[3] into drow (the first 4 + 3(J-1) entries; entries
 * 0..2 are left alone), adds d r_t.x, d r_t.z into grx, grz and returns d a_t from
 * the joints of this frame (the root-increment part is added by the caller). */
static double ric_frame_backward(double *drow, double *grx, double *grz, const double *g,
                                 const double *feats_row, double a, int J)
{
    double c = cos(a), s = sin(a), da = 0.0;
    double cs2 = 2.0 * c * s, ss2 = 2.0 * s * s;
    drow[3] = g[1];
    *grx += g[0];
    *grz += g[2];
    for (int j = 1; j < J; j++) {
        const double *p = feats_row + 4 + 3 * (j - 1);
        const double *gj = g + 3 * j;
        double *dp = drow + 4 + 3 * (j - 1);
        /* transpose of x' = (1-ss2) vx - cs2 vz, z' = cs2 vx + (1-ss2) vz */
        dp[0] = (1.0 - ss2) * gj[0] + cs2 * gj[2];
        dp[1] = gj[1];
        dp[2] = -cs2 * gj[0] + (1.0 - ss2) * gj[2];
        double ex, ez;
        yaw_inv_rot_da(&ex, &ez, c, s, p[0], p[2]);
        da += gj[0] * ex + gj[2] * ez;
        *grx += gj[0];
        *grz += gj[2];
    }
    return da;
}

/* Reverse sweep shared by the float and double entry points.  Running sums:
 * grx/grz = sum_{t' >= t} d r_{t'} (the cumulative sum's transpose) and
 * gsum = sum_{t' > t} d a_{t'} (the angle's cumulative sum).  a_t is
 * recovered backwards from the total by subtraction, exact to ~1e-16 in
 * double.  get_row/put_row convert between the caller's type and double. */
typedef struct {
    const float *ff, *gf;
    float *df;
    const double *fd, *gd;
    double *dd;
} ric_io;

static void io_feats(const ric_io *io, double *row, int t, int n, int n_feats)
{
    if (io->fd)
        memcpy(row, io->fd + (size_t)t * n_feats, sizeof(double) * n);
    else
        for (int i = 0; i < n; i++) row[i] = io->ff[(size_t)t * n_feats + i];
}

static void ric_backward(const ric_io *io, int T, int J, int n_feats)
{
    if (!ric_shape_ok(J, n_feats) || T <= 0) {
        size_t n = (size_t)(T > 0 ? T : 0) * (size_t)(n_feats > 0 ? n_feats : 0);
        if (io->dd) memset(io->dd, 0, sizeof(double) * n);
        else memset(io->df, 0, sizeof(float) * n);
        return;
    }
    int nr = 4 + 3 * (J - 1);
    double row[4 + 3 * MOTION_MAX_JOINTS], drow[4 + 3 * MOTION_MAX_JOINTS];
    double g[3 * MOTION_MAX_JOINTS];
    double a_total = 0.0;
    for (int t = 0; t + 1 < T; t++) {
        io_feats(io, row, t, 1, n_feats);
        a_total += row[0];
    }
    double a = a_total; /* a_{T-1} */
    double grx = 0.0, grz = 0.0, gsum = 0.0;
    for (int t = T - 1; t >= 0; t--) {
        io_feats(io, row, t, nr, n_feats);
        if (io->gd)
            memcpy(g, io->gd + (size_t)t * J * 3, sizeof(double) * 3 * J);
        else
            for (int i = 0; i < 3 * J; i++) g[i] = io->gf[(size_t)t * J * 3 + i];
        drow[0] = drow[1] = drow[2] = 0.0;
        /* d f_t[0] = sum of d a_{t'} over t' > t (a_{t'} includes f_t for t' > t) */
        drow[0] = gsum;
        double da = ric_frame_backward(drow, &grx, &grz, g, row, a, J);
        /* the root increment of frame t (t >= 1) is rot(q_t^-1, f_{t-1}[1:3]):
         * its gradient grx/grz (now summed over t' >= t) goes to f_{t-1} and to a_t */
        double fprev[3] = {0, 0, 0};
        double a_prev = a;
        if (t > 0) {
            io_feats(io, fprev, t - 1, 3, n_feats);
            double c = cos(a), s = sin(a), ex, ez;
            yaw_inv_rot_da(&ex, &ez, c, s, fprev[1], fprev[2]);
            da += grx * ex + grz * ez;
            a_prev = a - fprev[0];
        }
        /* write row t: col 0 from gsum, cols 1..2 from frame t+1's increment (set below) */
        if (io->dd) {
            double *d = io->dd + (size_t)t * n_feats;
            d[0] = drow[0];
            for (int i = 3; i < nr; i++) d[i] = drow[i];
            for (int i = nr; i < n_feats; i++) d[i] = 0.0;
            if (t == T - 1) d[1] = d[2] = 0.0;
        } else {
            float *d = io->df + (size_t)t * n_feats;
            d[0] = (float)drow[0];
            for (int i = 3; i < nr; i++) d[i] = (float)drow[i];
            for (int i = nr; i < n_feats; i++) d[i] = 0.0f;
            if (t == T - 1) d[1] = d[2] = 0.0f;
        }
        if (t > 0) {
            /* transpose of the increment's rotation, into f_{t-1}[1:3] */
            double c = cos(a), s = sin(a), cs2 = 2.0 * c * s, ss2 = 2.0 * s * s;
            double d1 = (1.0 - ss2) * grx + cs2 * grz;
            double d2 = -cs2 * grx + (1.0 - ss2) * grz;
            if (io->dd) {
                io->dd[(size_t)(t - 1) * n_feats + 1] = d1;
                io->dd[(size_t)(t - 1) * n_feats + 2] = d2;
            } else {
                io->df[(size_t)(t - 1) * n_feats + 1] = (float)d1;
                io->df[(size_t)(t - 1) * n_feats + 2] = (float)d2;
            }
        }
        gsum += da;
        a = a_prev;
    }
}

void recover_from_ric_backward_f64(double *dfeats, const double *djoints, const double *feats,
                                   int T, int J, int n_feats)
{
    // dfeats (T, n_feats), djoints (T, J, 3), feats (T, n_feats)
    ric_io io = {0};
    io.fd = feats;
    io.gd = djoints;
    io.dd = dfeats;
    ric_backward(&io, T, J, n_feats);
}

void recover_from_ric_backward(float *dfeats, const float *djoints, const float *feats, int T,
                               int J, int n_feats)
{
    // dfeats (T, n_feats), djoints (T, J, 3), feats (T, n_feats)
    ric_io io = {0};
    io.ff = feats;
    io.gf = djoints;
    io.df = dfeats;
    ric_backward(&io, T, J, n_feats);
}

/* ---- quaternions ----------------------------------------------------- */

void quat_mul(double o[4], const double q[4], const double r[4])
{
    double w = q[0] * r[0] - q[1] * r[1] - q[2] * r[2] - q[3] * r[3];
    double x = q[0] * r[1] + q[1] * r[0] + q[2] * r[3] - q[3] * r[2];
    double y = q[0] * r[2] - q[1] * r[3] + q[2] * r[0] + q[3] * r[1];
    double z = q[0] * r[3] + q[1] * r[2] - q[2] * r[1] + q[3] * r[0];
    o[0] = w, o[1] = x, o[2] = y, o[3] = z;
}

void quat_inv(double o[4], const double q[4])
{
    o[0] = q[0], o[1] = -q[1], o[2] = -q[2], o[3] = -q[3];
}

static void cross3(double o[3], const double a[3], const double b[3])
{
    double x = a[1] * b[2] - a[2] * b[1];
    double y = a[2] * b[0] - a[0] * b[2];
    double z = a[0] * b[1] - a[1] * b[0];
    o[0] = x, o[1] = y, o[2] = z;
}

void quat_rot(double o[3], const double q[4], const double v[3])
{
    double uv[3], uuv[3];
    cross3(uv, q + 1, v);
    cross3(uuv, q + 1, uv);
    for (int i = 0; i < 3; i++) o[i] = v[i] + 2.0 * (q[0] * uv[i] + uuv[i]);
}

void quat_between(double o[4], const double v0[3], const double v1[3])
{
    double c[3];
    cross3(c, v0, v1);
    double n0 = v0[0] * v0[0] + v0[1] * v0[1] + v0[2] * v0[2];
    double n1 = v1[0] * v1[0] + v1[1] * v1[1] + v1[2] * v1[2];
    double w = sqrt(n0 * n1) + v0[0] * v1[0] + v0[1] * v1[1] + v0[2] * v1[2];
    double n = sqrt(w * w + c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    if (!(n > 1e-12 * (n0 * n1 > 0 ? sqrt(n0 * n1) : 1.0))) {
        /* opposite (or zero) vectors: HumanML3D's qbetween gives 0/0 here;
         * take the half turn about an axis perpendicular to v0 instead
         * (about y when v0 is horizontal, the case of the facing direction). */
        double ax[3] = {0, 1, 0};
        if (fabs(v0[1]) > 0.9 * sqrt(n0)) ax[0] = 1, ax[1] = 0;
        double p[3];
        cross3(p, v0, ax);
        double np = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        if (np == 0) { o[0] = 1, o[1] = o[2] = o[3] = 0; return; }
        double a2[3];
        cross3(a2, p, v0); /* perpendicular to v0, in the plane of v0 and ax */
        double na = sqrt(a2[0] * a2[0] + a2[1] * a2[1] + a2[2] * a2[2]);
        o[0] = 0, o[1] = a2[0] / na, o[2] = a2[1] / na, o[3] = a2[2] / na;
        return;
    }
    o[0] = w / n, o[1] = c[0] / n, o[2] = c[1] / n, o[3] = c[2] / n;
}

void quat_to_matrix(double m[9], const double q[4])
{
    double r = q[0], i = q[1], j = q[2], k = q[3];
    double two_s = 2.0 / (r * r + i * i + j * j + k * k);
    m[0] = 1 - two_s * (j * j + k * k);
    m[1] = two_s * (i * j - k * r);
    m[2] = two_s * (i * k + j * r);
    m[3] = two_s * (i * j + k * r);
    m[4] = 1 - two_s * (i * i + k * k);
    m[5] = two_s * (j * k - i * r);
    m[6] = two_s * (i * k - j * r);
    m[7] = two_s * (j * k + i * r);
    m[8] = 1 - two_s * (i * i + j * j);
}

void quat_to_cont6d(double o[6], const double q[4])
{
    double m[9];
    quat_to_matrix(m, q);
    o[0] = m[0], o[1] = m[3], o[2] = m[6]; /* column 0 */
    o[3] = m[1], o[4] = m[4], o[5] = m[7]; /* column 1 */
}

/* ---- skeletons ------------------------------------------------------- */

static motion_skeleton skel_t2m, skel_kit;
static int skel_ready = 0;

static void skel_fill(motion_skeleton *s, int J, int nc, const int *lens, const int chains[][7],
                      const int raw[][3], const int face[4], const int fl[2], const int fr[2],
                      const int leg[2], double thre)
{
    memset(s, 0, sizeof *s);
    s->n_joints = J;
    s->n_chains = nc;
    for (int c = 0; c < nc; c++) {
        s->chain_len[c] = lens[c];
        for (int i = 0; i < lens[c]; i++) s->chain[c][i] = chains[c][i];
    }
    for (int j = 0; j < J; j++) {
        for (int k = 0; k < 3; k++) s->raw_offset[j][k] = raw[j][k];
        s->parent[j] = -1;
    }
    for (int c = 0; c < nc; c++)
        for (int i = 1; i < lens[c]; i++) s->parent[s->chain[c][i]] = s->chain[c][i - 1];
    memcpy(s->face, face, sizeof s->face);
    memcpy(s->foot_l, fl, sizeof s->foot_l);
    memcpy(s->foot_r, fr, sizeof s->foot_r);
    memcpy(s->leg, leg, sizeof s->leg);
    s->feet_thre = thre;
}

static void skel_init(void)
{
    if (skel_ready) return;
    /* doc/model.md "Skeleton" */
    static const int t2m_lens[5] = {5, 5, 6, 5, 5};
    static const int t2m_chains[5][7] = {
        {0, 2, 5, 8, 11}, {0, 1, 4, 7, 10}, {0, 3, 6, 9, 12, 15}, {9, 14, 17, 19, 21}, {9, 13, 16, 18, 20}};
    static const int t2m_raw[22][3] = {
        {0, 0, 0}, {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, -1, 0}, {0, 1, 0}, {0, -1, 0},
        {0, -1, 0}, {0, 1, 0}, {0, 0, 1}, {0, 0, 1}, {0, 1, 0}, {1, 0, 0}, {-1, 0, 0}, {0, 0, 1},
        {0, -1, 0}, {0, -1, 0}, {0, -1, 0}, {0, -1, 0}, {0, -1, 0}, {0, -1, 0}};
    static const int t2m_face[4] = {2, 1, 17, 16}, t2m_fl[2] = {7, 10}, t2m_fr[2] = {8, 11};
    static const int t2m_leg[2] = {5, 8};
    skel_fill(&skel_t2m, 22, 5, t2m_lens, t2m_chains, t2m_raw, t2m_face, t2m_fl, t2m_fr, t2m_leg,
              0.002);
    /* doc/model.md "KIT-ML" (raw offsets: the text-to-motion paramUtil) */
    static const int kit_lens[5] = {6, 6, 5, 4, 4};
    static const int kit_chains[5][7] = {
        {0, 11, 12, 13, 14, 15}, {0, 16, 17, 18, 19, 20}, {0, 1, 2, 3, 4}, {3, 5, 6, 7}, {3, 8, 9, 10}};
    static const int kit_raw[21][3] = {
        {0, 0, 0}, {0, 1, 0}, {0, 1, 0}, {0, 1, 0}, {0, 1, 0}, {1, 0, 0}, {0, -1, 0},
        {0, -1, 0}, {-1, 0, 0}, {0, -1, 0}, {0, -1, 0}, {1, 0, 0}, {0, -1, 0}, {0, -1, 0},
        {0, 0, 1}, {0, 0, 1}, {-1, 0, 0}, {0, -1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, 1}};
    static const int kit_face[4] = {11, 16, 5, 8}, kit_fl[2] = {19, 20}, kit_fr[2] = {14, 15};
    static const int kit_leg[2] = {17, 18};
    skel_fill(&skel_kit, 21, 5, kit_lens, kit_chains, kit_raw, kit_face, kit_fl, kit_fr, kit_leg,
              0.05);
    skel_ready = 1;
}

const motion_skeleton *motion_skeleton_for(int n_joints)
{
    skel_init();
    if (n_joints == 22) return &skel_t2m;
    if (n_joints == 21) return &skel_kit;
    return NULL;
}

void motion_skeleton_offsets(float *offsets, const float *pose, int n_joints)
{
    // offsets (J, 3), pose (J, 3)
    const motion_skeleton *sk = motion_skeleton_for(n_joints);
    for (int k = 0; k < 3; k++) offsets[k] = 0.0f;
    for (int j = 1; j < n_joints; j++) {
        int p = sk->parent[j];
        double d = 0;
        for (int k = 0; k < 3; k++) {
            double e = (double)pose[3 * j + k] - pose[3 * p + k];
            d += e * e;
        }
        d = sqrt(d);
        for (int k = 0; k < 3; k++) offsets[3 * j + k] = (float)(sk->raw_offset[j][k] * d);
    }
}

/* ---- inverse kinematics (HumanML3D Skeleton.inverse_kinematics_np) ---- */

static void normalize3(double v[3])
{
    double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    v[0] /= n, v[1] /= n, v[2] /= n;
}

/* The facing direction of one pose P (J, 3), before normalisation:
 * cross(y, across / |across|).  Note the order: HumanML3D's IK unpacks the
 * face joints [r_hip, l_hip, r_sdr, l_sdr] as (l_hip, r_hip, sdr_r, sdr_l),
 * so it forms across = (P[face1] - P[face0]) + (P[face2] - P[face3]), while
 * process_file's initial facing uses (P[face0] - P[face1]) + (P[face2] -
 * P[face3]).  Both are reproduced as published (ik_order selects). */
static void facing_dir(double fwd[3], const double *P, const int face[4], int ik_order)
{
    double across[3];
    for (int k = 0; k < 3; k++) {
        double hips = ik_order ? P[3 * face[1] + k] - P[3 * face[0] + k]
                               : P[3 * face[0] + k] - P[3 * face[1] + k];
        across[k] = hips + P[3 * face[2] + k] - P[3 * face[3] + k];
    }
    normalize3(across);
    static const double up[3] = {0, 1, 0};
    cross3(fwd, up, across);
}

/* scipy.ndimage.gaussian_filter1d(x, sigma, axis=0, mode='nearest') of a
 * (T, 3) array, truncate 4: radius int(4 sigma + 0.5). */
static void gaussian_smooth3(double *out, const double *x, int T, double sigma)
{
    int radius = (int)(4.0 * sigma + 0.5);
    double w[2 * 128 + 1], sum = 0;
    if (radius > 128) radius = 128;
    for (int i = -radius; i <= radius; i++) sum += w[i + radius] = exp(-0.5 * i * i / (sigma * sigma));
    for (int i = 0; i <= 2 * radius; i++) w[i] /= sum;
    for (int t = 0; t < T; t++)
        for (int k = 0; k < 3; k++) {
            double acc = 0;
            for (int i = -radius; i <= radius; i++) {
                int s = t + i;
                s = s < 0 ? 0 : s >= T ? T - 1 : s;
                acc += w[i + radius] * x[3 * s + k];
            }
            out[3 * t + k] = acc;
        }
}

/* root (T, 4): per frame the rotation taking the (optionally smoothed)
 * facing direction of P (T, J, 3) onto +z.  Returns -1 on out of memory. */
static int root_rotations(double *root, const double *P, int T, const motion_skeleton *sk,
                          int smooth_forward)
{
    int J = sk->n_joints;
    double *fwd = malloc(sizeof(double) * 3 * (size_t)T * 2);
    if (!fwd) {
        mola_error("inverse kinematics: out of memory");
        return -1;
    }
    double *sm = fwd + 3 * (size_t)T;
    for (int t = 0; t < T; t++) facing_dir(fwd + 3 * t, P + (size_t)t * J * 3, sk->face, 1);
    if (smooth_forward) {
        gaussian_smooth3(sm, fwd, T, 20.0);
        memcpy(fwd, sm, sizeof(double) * 3 * T);
    }
    static const double zplus[3] = {0, 0, 1};
    for (int t = 0; t < T; t++) {
        double f[3] = {fwd[3 * t], fwd[3 * t + 1], fwd[3 * t + 2]};
        normalize3(f);
        quat_between(root + 4 * t, f, zplus);
    }
    free(fwd);
    return 0;
}

/* q (J, 4): local rotations of one pose p (J, 3) given its root rotation;
 * q[0] = root.  Each chain restarts from the root rotation (HumanML3D's
 * inverse_kinematics_np), and the local rotation of joint b takes its raw
 * offset direction onto the bone a -> b. */
static void chain_rotations(double *q, const double *p, const double root[4],
                            const motion_skeleton *sk)
{
    memcpy(q, root, sizeof(double) * 4);
    for (int c = 0; c < sk->n_chains; c++) {
        double R[4];
        memcpy(R, root, sizeof R);
        for (int i = 0; i + 1 < sk->chain_len[c]; i++) {
            int a = sk->chain[c][i], b = sk->chain[c][i + 1];
            double v[3] = {p[3 * b] - p[3 * a], p[3 * b + 1] - p[3 * a + 1], p[3 * b + 2] - p[3 * a + 2]};
            normalize3(v);
            double ruv[4], Ri[4], loc[4];
            quat_between(ruv, sk->raw_offset[b], v);
            quat_inv(Ri, R);
            quat_mul(loc, Ri, ruv);
            memcpy(q + 4 * b, loc, sizeof loc);
            quat_mul(R, R, loc);
        }
    }
}

/* ---- joints -> features ---------------------------------------------- */

int features_from_joints(float *feats, float *processed, const float *joints, int T, int J)
{
    // feats (T-1, n_feats), processed (T, J, 3) or NULL, joints (T, J, 3)
    const motion_skeleton *sk = motion_skeleton_for(J);
    motion_layout L;
    if (!sk) {
        mola_error("features_from_joints: %d joints (need 22 for T2M or 21 for KIT)", J);
        return -1;
    }
    motion_layout_of(&L, J);
    if (T < 2) {
        mola_error("features_from_joints: %d frames (need at least 2)", T);
        return -1;
    }
    size_t n = (size_t)T * J;
    for (size_t i = 0; i < n * 3; i++)
        if (!isfinite(joints[i])) {
            mola_error("features_from_joints: NaN or Inf in the joints (frame %zu)", i / (3 * J));
            return -1;
        }
    double *P = calloc(n * 3, sizeof(double));          /* (T, J, 3) global positions */
    double *quat = malloc(sizeof(double) * (size_t)T * 4); /* (T, 4) root rotations */
    if (!P || !quat) {
        free(P), free(quat);
        mola_error("features_from_joints: out of memory (%d frames)", T);
        return -1;
    }
    for (size_t i = 0; i < n * 3; i++) P[i] = joints[i];

    /* floor: the lowest y over the clip goes to 0 */
    double floor_y = P[1];
    for (size_t i = 0; i < n; i++) floor_y = P[3 * i + 1] < floor_y ? P[3 * i + 1] : floor_y;
    /* origin: the first root x, z */
    double ox = P[0], oz = P[2];
    for (size_t i = 0; i < n; i++) P[3 * i] -= ox, P[3 * i + 1] -= floor_y, P[3 * i + 2] -= oz;
    /* face +z: rotate the whole clip by the rotation taking frame 0's facing onto +z */
    double f0[3], q0[4];
    static const double zplus[3] = {0, 0, 1};
    facing_dir(f0, P, sk->face, 0);
    normalize3(f0);
    quat_between(q0, f0, zplus);
    for (size_t i = 0; i < n; i++) quat_rot(P + 3 * i, q0, P + 3 * i);
    if (processed)
        for (size_t i = 0; i < n * 3; i++) processed[i] = (float)P[i];

    if (root_rotations(quat, P, T, sk, 1)) {
        free(P), free(quat);
        return -1;
    }
    /* Sign continuity of the root rotations (a qfix on joint 0).  qbetween
     * always returns w >= 0, so when the facing passes through -z (a turn of
     * more than 180 degrees from the first frame) r_t jumps to -r_t, the
     * product r_{t+1} r_t^-1 gets w < 0 and arcsin of its y reads the yaw
     * increment with the wrong sign: HumanML3D's process_file has that
     * glitch and its clips then do not round-trip through recover_from_ric.
     * Flipping the sign changes no other feature (rotations, ric and
     * velocities are even in q) and nothing at all for clips that never
     * turn that far. */
    for (int t = 1; t < T; t++) {
        double *q = quat + (size_t)t * 4, *qp = q - 4;
        if (q[0] * qp[0] + q[1] * qp[1] + q[2] * qp[2] + q[3] * qp[3] < 0)
            for (int k = 0; k < 4; k++) q[k] = -q[k];
    }
    int bad = -1;
    for (int t = 0; t + 1 < T; t++) {
        float *f = feats + (size_t)t * L.n_feats;
        const double *p = P + (size_t)t * J * 3, *pn = p + J * 3;
        const double *r = quat + (size_t)t * 4, *rn = r + 4; /* root rotations r_t, r_{t+1} */
        /* root yaw velocity: arcsin of the y part of r_{t+1} r_t^-1 */
        double ri[4], rv[4];
        quat_inv(ri, r);
        quat_mul(rv, rn, ri);
        double sy = rv[2] > 1 ? 1 : rv[2] < -1 ? -1 : rv[2];
        f[0] = (float)asin(sy);
        /* root velocity in the facing frame of t+1 */
        double d[3] = {pn[0] - p[0], pn[1] - p[1], pn[2] - p[2]}, v[3];
        quat_rot(v, rn, d);
        f[1] = (float)v[0];
        f[2] = (float)v[2];
        f[3] = (float)p[1];
        /* ric: joints relative to the root's x, z, rotated by r_t */
        for (int j = 1; j < J; j++) {
            double rel[3] = {p[3 * j] - p[0], p[3 * j + 1], p[3 * j + 2] - p[2]}, o[3];
            quat_rot(o, r, rel);
            for (int k = 0; k < 3; k++) f[L.ric + 3 * (j - 1) + k] = (float)o[k];
        }
        /* rot6d of the local rotations (inverse kinematics of this frame) */
        double loc[4 * MOTION_MAX_JOINTS];
        chain_rotations(loc, p, r, sk);
        for (int j = 1; j < J; j++) {
            double c6[6];
            quat_to_cont6d(c6, loc + 4 * j);
            for (int k = 0; k < 6; k++) f[L.rot + 6 * (j - 1) + k] = (float)c6[k];
        }
        /* local velocities: rotated by r_t */
        for (int j = 0; j < J; j++) {
            double dj[3] = {pn[3 * j] - p[3 * j], pn[3 * j + 1] - p[3 * j + 1], pn[3 * j + 2] - p[3 * j + 2]}, o[3];
            quat_rot(o, r, dj);
            for (int k = 0; k < 3; k++) f[L.vel + 3 * j + k] = (float)o[k];
        }
        /* foot contacts: squared displacement below the threshold */
        const int *feet[2] = {sk->foot_l, sk->foot_r};
        for (int s = 0; s < 2; s++)
            for (int i = 0; i < 2; i++) {
                int j = feet[s][i];
                double d2 = 0;
                for (int k = 0; k < 3; k++) {
                    double e = pn[3 * j + k] - p[3 * j + k];
                    d2 += e * e;
                }
                f[L.feet + 2 * s + i] = d2 < sk->feet_thre ? 1.0f : 0.0f;
            }
        for (int i = 0; i < L.n_feats && bad < 0; i++)
            if (!isfinite(f[i])) bad = t;
    }
    free(P), free(quat);
    if (bad >= 0) {
        mola_error("features_from_joints: degenerate pose at frame %d (a zero-length bone or "
                   "an undefined facing direction)", bad);
        return -1;
    }
    return 0;
}

/* ---- retarget (HumanML3D uniform_skeleton) ---------------------------- */

int motion_retarget(float *joints, const float *tgt_offsets, int T, int J)
{
    // joints (T, J, 3) in place, tgt_offsets (J, 3)
    const motion_skeleton *sk = motion_skeleton_for(J);
    if (!sk) {
        mola_error("motion_retarget: %d joints (need 22 or 21)", J);
        return -1;
    }
    if (T < 1) {
        mola_error("motion_retarget: no frames");
        return -1;
    }
    float src[3 * MOTION_MAX_JOINTS];
    motion_skeleton_offsets(src, joints, J);
    /* scale: ratio of the two shin lengths (max |component| of axis-aligned offsets) */
    double sl = 0, tl = 0;
    for (int i = 0; i < 2; i++) {
        double ms = 0, mt = 0;
        for (int k = 0; k < 3; k++) {
            ms = fmax(ms, fabs(src[3 * sk->leg[i] + k]));
            mt = fmax(mt, fabs(tgt_offsets[3 * sk->leg[i] + k]));
        }
        sl += ms, tl += mt;
    }
    if (!(sl > 0) || !(tl > 0)) {
        mola_error("motion_retarget: zero leg length");
        return -1;
    }
    double scale = tl / sl;
    size_t n = (size_t)T * J;
    double *P = malloc(sizeof(double) * n * 3), *quat = malloc(sizeof(double) * (size_t)T * 4);
    if (!P || !quat) {
        free(P), free(quat);
        mola_error("motion_retarget: out of memory");
        return -1;
    }
    for (size_t i = 0; i < n * 3; i++) P[i] = joints[i];
    if (root_rotations(quat, P, T, sk, 0)) {
        free(P), free(quat);
        return -1;
    }
    /* forward kinematics with the target bones; each chain starts from the root rotation */
    for (int t = 0; t < T; t++) {
        double *p = P + (size_t)t * J * 3;
        double q[4 * MOTION_MAX_JOINTS];
        chain_rotations(q, p, quat + 4 * (size_t)t, sk);
        double out[3 * MOTION_MAX_JOINTS];
        for (int k = 0; k < 3; k++) out[k] = p[k] * scale;
        for (int c = 0; c < sk->n_chains; c++) {
            double R[4];
            memcpy(R, q, sizeof R);
            for (int i = 1; i < sk->chain_len[c]; i++) {
                int b = sk->chain[c][i], a = sk->chain[c][i - 1];
                quat_mul(R, R, q + 4 * b);
                double off[3] = {tgt_offsets[3 * b], tgt_offsets[3 * b + 1], tgt_offsets[3 * b + 2]}, o[3];
                quat_rot(o, R, off);
                for (int k = 0; k < 3; k++) out[3 * b + k] = o[k] + out[3 * a + k];
            }
        }
        for (int i = 0; i < 3 * J; i++) joints[(size_t)t * J * 3 + i] = (float)out[i];
    }
    free(P), free(quat);
    for (size_t i = 0; i < n * 3; i++)
        if (!isfinite(joints[i])) {
            mola_error("motion_retarget: degenerate pose (zero-length bone) in the source");
            return -1;
        }
    return 0;
}
