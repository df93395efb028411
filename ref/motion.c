/* motion.c — HumanML3D / KIT-ML motion representation (see motion.h and
 * spec humanml3d.md).  Quaternions are (w, x, y, z) as in HumanML3D's
 * common/quaternion.py; all internal arithmetic is double. */
#include "motion.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "util.h"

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

void recover_from_ric_f64(double *joints, const double *feats, int T, int J, int n_feats)
{
    // joints (T, J, 3), feats (T, n_feats)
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
 * 0..2 are left alone), adds d r_t.x/z into *grx/*grz and returns d a_t from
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
