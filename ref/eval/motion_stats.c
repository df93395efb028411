/* motion_stats.c — the numbers of motion_stats.h, plain loops over the joints. */
#include "motion_stats.h"

#include <math.h>
#include <stdio.h>

#include "io/util.h"

enum { PELVIS = 0, L_HIP = 1, R_HIP = 2, L_FOOT = 10, R_FOOT = 11, HEAD = 15, L_SHOULDER = 16, R_SHOULDER = 17,
       L_WRIST = 20, R_WRIST = 21 };

static const float *joint(const float *joints, int t, int j, int J) { return joints + ((size_t)t * J + j) * 3; }

/* Yaw of the facing direction at frame t: atan2(f_x, f_z), f = up x across. */
static double yaw_at(const float *joints, int t, int J)
{
    const float *lh = joint(joints, t, L_HIP, J), *rh = joint(joints, t, R_HIP, J);
    const float *ls = joint(joints, t, L_SHOULDER, J), *rs = joint(joints, t, R_SHOULDER, J);
    double ax = (double)(rh[0] - lh[0]) + (rs[0] - ls[0]), az = (double)(rh[2] - lh[2]) + (rs[2] - ls[2]);
    /* (0, 1, 0) x (ax, 0, az) = (az, 0, -ax) */
    return atan2(az, -ax);
}

int motion_describe(motion_stats *s, const float *joints, int T, int J, double fps)
{
    if (J != 22 || T < 1 || !(fps > 0)) {
        mola_error("motion_describe: expected (T >= 1, 22, 3) joints at fps > 0, got (%d, %d, 3)", T, J);
        return -1;
    }
    *s = (motion_stats){ 0 };
    s->frames = T;
    s->seconds = T / fps;
    const float *p0 = joint(joints, 0, PELVIS, J), *pT = joint(joints, T - 1, PELVIS, J);
    double dx = (double)pT[0] - p0[0], dz = (double)pT[2] - p0[2];
    s->travel_m = sqrt(dx * dx + dz * dz);
    double y0 = yaw_at(joints, 0, J);
    /* forward (sin y0, cos y0); the body's left is forward rotated by +90° about y: (cos y0, -sin y0) */
    s->forward_m = dx * sin(y0) + dz * cos(y0);
    s->sideways_m = dx * cos(y0) - dz * sin(y0);
    double prev = y0, turn = 0, floor_y = INFINITY;
    double h0 = p0[1], head0 = joint(joints, 0, HEAD, J)[1];
    double pmax = h0, pmin = h0, hmin = head0, wmax = -INFINITY;
    for (int k = 0; k < 2; k++) s->wrist_side_max_m[k] = s->reach_side_m[k] = -INFINITY;
    int above = 0;
    for (int t = 0; t < T; t++) {
        const float *p = joint(joints, t, PELVIS, J);
        if (t > 0) {
            const float *q = joint(joints, t - 1, PELVIS, J);
            s->path_m += hypot((double)p[0] - q[0], (double)p[2] - q[2]);
            double y = yaw_at(joints, t, J), d = y - prev;
            while (d > M_PI) d -= 2 * M_PI;
            while (d < -M_PI) d += 2 * M_PI;
            turn += d;
            prev = y;
        }
        if (p[1] > pmax) pmax = p[1];
        if (p[1] < pmin) pmin = p[1];
        double head = joint(joints, t, HEAD, J)[1];
        if (head < hmin) hmin = head;
        double lw = joint(joints, t, L_WRIST, J)[1], rw = joint(joints, t, R_WRIST, J)[1], yt = yaw_at(joints, t, J);
        for (int k = 0; k < 2; k++) {
            const float *w = joint(joints, t, k ? R_WRIST : L_WRIST, J);
            double r = ((double)w[0] - p[0]) * sin(yt) + ((double)w[2] - p[2]) * cos(yt);
            if (w[1] - head0 > s->wrist_side_max_m[k]) s->wrist_side_max_m[k] = w[1] - head0;
            if (r > s->reach_side_m[k]) s->reach_side_m[k] = r;
        }
        double w = lw > rw ? lw : rw;
        if (w > wmax) wmax = w;
        if (w > head) above++;
        for (int f = L_FOOT; f <= R_FOOT; f++) {
            double fy = joint(joints, t, f, J)[1];
            if (fy < floor_y) floor_y = fy;
        }
    }
    double fmax = -INFINITY;
    for (int t = 0; t < T; t++)
        for (int f = L_FOOT; f <= R_FOOT; f++) {
            double fy = joint(joints, t, f, J)[1];
            if (fy > fmax) fmax = fy;
            if (t == 0 || fy - floor_y > s->foot_side_max_m[f - L_FOOT]) s->foot_side_max_m[f - L_FOOT] = fy - floor_y;
        }
    s->end_drop_m = h0 - pT[1];
    s->speed_mps = s->path_m / s->seconds;
    s->turn_deg = turn * 180 / M_PI;
    s->rise_m = pmax - h0;
    s->drop_m = h0 - pmin;
    s->hands_above_head_s = above / fps;
    s->wrist_max_m = wmax - head0;
    s->foot_max_m = fmax - floor_y;
    s->head_drop_m = head0 - hmin;
    return 0;
}

void motion_stats_summary(char *out, int n, const motion_stats *s)
{
    int k = 0;
#define ADD(...) do { if (k < n) k += snprintf(out + k, (size_t)(n - k), __VA_ARGS__); } while (0)
    out[0] = 0;
    if (s->travel_m > 0.5) {
        double f = s->forward_m, l = s->sideways_m;
        const char *dir = fabs(f) >= fabs(l) ? (f > 0 ? "forward" : "backwards") : (l > 0 ? "to the left" : "to the right");
        ADD("%s %.1f m %s (%.1f m/s)", s->speed_mps > 2.0 ? "runs" : "walks", s->travel_m, dir, s->speed_mps);
    } else {
        ADD("stays in place (%.1f m)", s->travel_m);
    }
    if (fabs(s->turn_deg) > 45) ADD(", turns %s %.0f deg", s->turn_deg > 0 ? "left" : "right", fabs(s->turn_deg));
    if (s->rise_m > 0.15) ADD(", rises %.2f m", s->rise_m);
    if (s->drop_m > 0.25) ADD(", crouches %.2f m", s->drop_m);
    if (s->hands_above_head_s > 0.3) ADD(", hands above the head %.1f s", s->hands_above_head_s);
    if (s->foot_max_m > 0.5) ADD(", a foot %.2f m up", s->foot_max_m);
    if (s->head_drop_m > 0.3 && s->drop_m <= 0.25) ADD(", head drops %.2f m", s->head_drop_m);
#undef ADD
}
