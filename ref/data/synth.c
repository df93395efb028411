/* synth.c — the procedural corpus (see synth.h).
 *
 * Pipeline of one clip:
 *   1. a family controller fills a control track per frame (ctl: pelvis
 *      position / yaw / lean, spine bend, arm directions, and for each foot a
 *      toe target, yaw, pitch and whether it is planted);
 *   2. pose_solve() turns one control frame into global joint rotations:
 *      pelvis height clamped so the planted feet are reachable, two-bone
 *      analytic IK per leg (knee in the plane of hip, ankle and the foot's
 *      forward direction), minimal rotations for the arms;
 *   3. forward kinematics gives the 22 positions.
 * Footholds come from a stepping clock: each foot has plants (toe position,
 * yaw, time on, time off); between plants the foot swings, first lifting,
 * then moving, so a foot moves horizontally only well above the ground.
 */
#include "synth.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "io/io.h"
#include "features.h"
#include "mola_arch.h"
#include "infer/motion.h"
#include "text/text.h"
#include "io/util.h"

#define PI 3.14159265358979323846
#define DEG (PI / 180.0)
#define DT (1.0 / SYNTH_FPS)

const int synth_parent[SYNTH_J] = { -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19 };

static const char *family_names[SYN_N_FAMILIES] = {
    "walk", "run", "jog", "walk_backwards", "side_step", "turn", "circle", "jump", "jump_forward",
    "squat", "wave", "raise_arms", "kick", "bow", "walk_turn", "walk_turn_back", "walk_stop_wave",
    "sit_down", "stand_up", "punch", "throw", "walk_stop_start", "crouch", "crawl", "dance_step", "spin",
};

int synth_n_families(int version)
{
    return version == SYNTH_V1 ? SYN_N_FAMILIES_V1 : version == SYNTH_V2 ? SYN_N_FAMILIES : 0;
}

int synth_version_parse(const char *name)
{
    if (!strcmp(name, "v1")) return SYNTH_V1;
    if (!strcmp(name, "v2")) return SYNTH_V2;
    return 0;
}

const char *synth_family_name(int family)
{
    return family >= 0 && family < SYN_N_FAMILIES ? family_names[family] : "?";
}

/* ---- small linear algebra (row-major 3x3, double) ---------------------- */

typedef struct { double m[9]; } mat3;

static mat3 m_id(void) { return (mat3){ { 1, 0, 0, 0, 1, 0, 0, 0, 1 } }; }
static mat3 m_rx(double a)
{
    double c = cos(a), s = sin(a);
    return (mat3){ { 1, 0, 0, 0, c, -s, 0, s, c } };
}
static mat3 m_ry(double a)
{
    double c = cos(a), s = sin(a);
    return (mat3){ { c, 0, s, 0, 1, 0, -s, 0, c } };
}
static mat3 m_rz(double a)
{
    double c = cos(a), s = sin(a);
    return (mat3){ { c, -s, 0, s, c, 0, 0, 0, 1 } };
}
static mat3 m_mul(mat3 a, mat3 b)
{
    mat3 r;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            r.m[3 * i + j] = a.m[3 * i] * b.m[j] + a.m[3 * i + 1] * b.m[3 + j] + a.m[3 * i + 2] * b.m[6 + j];
    return r;
}
static mat3 m_t(mat3 a)
{
    mat3 r;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) r.m[3 * i + j] = a.m[3 * j + i];
    return r;
}
static void m_apply(double out[3], mat3 a, const double v[3])
{
    double r[3];
    for (int i = 0; i < 3; i++) r[i] = a.m[3 * i] * v[0] + a.m[3 * i + 1] * v[1] + a.m[3 * i + 2] * v[2];
    memcpy(out, r, sizeof r);
}
static double v_dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void v_cross(double o[3], const double a[3], const double b[3])
{
    double r[3] = { a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0] };
    memcpy(o, r, sizeof r);
}
static double v_norm(const double a[3]) { return sqrt(v_dot(a, a)); }
static void v_unit(double a[3])
{
    double n = v_norm(a);
    if (n > 1e-12)
        for (int i = 0; i < 3; i++) a[i] /= n;
}

/* The rotation whose columns are the orthonormal frame (a, b, a×b) built from
 * direction a and a second direction b (orthogonalised against a). */
static mat3 frame_of(const double a_in[3], const double b_in[3])
{
    double a[3] = { a_in[0], a_in[1], a_in[2] }, b[3], c[3];
    v_unit(a);
    double d = v_dot(b_in, a);
    for (int i = 0; i < 3; i++) b[i] = b_in[i] - d * a[i];
    if (v_norm(b) < 1e-9) { /* b parallel to a: any perpendicular */
        double t[3] = { fabs(a[0]) < 0.9 ? 1 : 0, fabs(a[0]) < 0.9 ? 0 : 1, 0 };
        d = v_dot(t, a);
        for (int i = 0; i < 3; i++) b[i] = t[i] - d * a[i];
    }
    v_unit(b);
    v_cross(c, a, b);
    return (mat3){ { a[0], b[0], c[0], a[1], b[1], c[1], a[2], b[2], c[2] } };
}

/* The rotation taking rest direction a0 (with companion b0) to a1 (with b1). */
static mat3 align2(const double a0[3], const double b0[3], const double a1[3], const double b1[3])
{
    return m_mul(frame_of(a1, b1), m_t(frame_of(a0, b0)));
}

/* The minimal rotation taking direction a onto direction b (Rodrigues). */
static mat3 align_min(const double a_in[3], const double b_in[3])
{
    double a[3] = { a_in[0], a_in[1], a_in[2] }, b[3] = { b_in[0], b_in[1], b_in[2] }, k[3];
    v_unit(a);
    v_unit(b);
    v_cross(k, a, b);
    double s = v_norm(k), c = v_dot(a, b);
    if (s < 1e-12) {
        if (c > 0) return m_id();
        double t[3] = { 1, 0, 0 };
        if (fabs(a[0]) > 0.9) t[0] = 0, t[1] = 1;
        v_cross(k, a, t);
        v_unit(k);
        s = 0, c = -1;
    } else {
        for (int i = 0; i < 3; i++) k[i] /= s;
    }
    double v = 1 - c;
    return (mat3){ { c + k[0] * k[0] * v, k[0] * k[1] * v - k[2] * s, k[0] * k[2] * v + k[1] * s,
                     k[1] * k[0] * v + k[2] * s, c + k[1] * k[1] * v, k[1] * k[2] * v - k[0] * s,
                     k[2] * k[0] * v - k[1] * s, k[2] * k[1] * v + k[0] * s, c + k[2] * k[2] * v } };
}

/* ---- random numbers (arch/mola_arch.h SplitMix64) ---------------------- */

static double rnd_u(mola_rng *r) { return (double)(mola_rng_next(r) >> 11) * (1.0 / 9007199254740992.0); }
static double rnd_range(mola_rng *r, double lo, double hi) { return lo + (hi - lo) * rnd_u(r); }
static int rnd_int(mola_rng *r, int n) { return (int)(rnd_u(r) * n) % n; }
static const char *rnd_pick(mola_rng *r, const char *const *v, int n) { return v[rnd_int(r, n)]; }

static uint64_t mix_seed(uint64_t seed, uint64_t index)
{
    mola_rng r;
    mola_rng_seed(&r, seed ^ (index * 0xD1B54A32D192ED03ull));
    mola_rng_next(&r);
    return mola_rng_next(&r);
}

/* ---- the body ----------------------------------------------------------- */

/* Proportions of the stature H (Drillis & Contini style anthropometry):
 * ankle joint 0.045 H above the floor, shin 0.24 H, thigh 0.245 H, hip joints
 * 0.045 H below and 0.052 H beside the pelvis joint, spine 0.06 + 0.065 +
 * 0.03 H, neck 0.105 H, head joint 0.075 H above the neck, top of the head
 * 0.09 H above the head joint; shoulders 0.105 H from the midline, upper arm
 * 0.186 H, forearm 0.146 H; the foot joint (toe base) 0.03 H below and
 * 0.075 H in front of the ankle. */
void synth_body_make(synth_body *b, double H, uint64_t seed)
{
    mola_rng r;
    mola_rng_seed(&r, seed);
    double jl = seed ? rnd_range(&r, -0.04, 0.04) : 0; /* leg / trunk balance */
    double jw = seed ? rnd_range(&r, -0.08, 0.08) : 0; /* breadth */
    double ja = seed ? rnd_range(&r, -0.04, 0.04) : 0; /* arm length */
    double leg = 1 + jl, trunk = 1 - jl * 0.9, w = 1 + jw, arm = 1 + ja;
    double o[SYNTH_J][3] = {
        { 0, 0, 0 },
        { 0.052 * w, -0.045, 0.0 },     /* 1 left hip */
        { -0.052 * w, -0.045, 0.0 },    /* 2 right hip */
        { 0, 0.060 * trunk, -0.010 },   /* 3 spine1 */
        { 0, -0.245 * leg, 0.004 },     /* 4 left knee */
        { 0, -0.245 * leg, 0.004 },     /* 5 right knee */
        { 0, 0.065 * trunk, 0.004 },    /* 6 spine2 */
        { 0, -0.240 * leg, -0.012 },    /* 7 left ankle */
        { 0, -0.240 * leg, -0.012 },    /* 8 right ankle */
        { 0, 0.030 * trunk, 0.008 },    /* 9 spine3 */
        { 0, -0.030, 0.075 },           /* 10 left foot */
        { 0, -0.030, 0.075 },           /* 11 right foot */
        { 0, 0.105 * trunk, -0.006 },   /* 12 neck */
        { 0.030 * w, 0.080 * trunk, -0.008 },  /* 13 left collar */
        { -0.030 * w, 0.080 * trunk, -0.008 }, /* 14 right collar */
        { 0, 0.075, 0.020 },            /* 15 head */
        { 0.075 * w, 0.010, -0.004 },   /* 16 left shoulder */
        { -0.075 * w, 0.010, -0.004 },  /* 17 right shoulder */
        { 0.012, -0.186 * arm, -0.004 }, /* 18 left elbow */
        { -0.012, -0.186 * arm, -0.004 },/* 19 right elbow */
        { 0.004, -0.146 * arm, 0.010 },  /* 20 left wrist */
        { -0.004, -0.146 * arm, 0.010 }, /* 21 right wrist */
    };
    /* scale so the stature is exactly H: top of head = ankle height + leg +
     * hip drop + spine + neck + head + 0.09 (all in units of H). */
    double top = 0.045 + (0.245 + 0.240) * leg + 0.045 + (0.060 + 0.065 + 0.030 + 0.105) * trunk + 0.075 + 0.09;
    double s = H / top;
    for (int j = 0; j < SYNTH_J; j++)
        for (int k = 0; k < 3; k++) b->offset[j][k] = o[j][k] * s;
    b->height = H;
    b->ankle_y = 0.045 * s;
    b->toe_y = b->ankle_y + b->offset[10][1];
    b->leg_thigh = v_norm(b->offset[4]);
    b->leg_shin = v_norm(b->offset[7]);
}


/* ---- control track --------------------------------------------------- */

/* One frame of control.  Directions of the arms are in the chest (spine3)
 * frame: x left, y up, z forward. */
typedef struct {
    double root[3];            /* pelvis joint; y is the desired height */
    double yaw, pitch, roll;   /* pelvis: heading (0 = +z, + turns left), forward lean, roll */
    double bend, side, twist;  /* spine: forward bend, side lean, twist (rad, over 3 joints) */
    double neck;               /* head nod (rad, + forward) */
    double arm_u[2][3];        /* upper-arm direction, [0] left [1] right */
    double arm_w[2][3];        /* forearm direction */
    double toe[2][3];          /* foot joint (10 / 11) target, world */
    double foot_yaw[2], foot_pitch[2]; /* foot heading, pitch (+ = heel up, about the toe) */
    int planted[2];
    /* hands placed by two-bone IK instead of arm_u / arm_w (crawling): the
     * wrist target (world) and the side the elbow bends to (chest frame) */
    int hand_ik[2];
    double wrist[2][3], elbow_pole[2][3];
} ctl;

static void arm_hang(ctl *c)
{
    for (int s = 0; s < 2; s++) {
        double sx = s == 0 ? 1 : -1;
        double u[3] = { 0.07 * sx, -1, 0 }, w[3] = { 0.03 * sx, -0.96, 0.26 };
        v_unit(u);
        v_unit(w);
        memcpy(c->arm_u[s], u, sizeof u);
        memcpy(c->arm_w[s], w, sizeof w);
    }
}

/* Arm s swung forward by angle a (rad, + forward, sagittal plane) with elbow flex e
 * and abduction ab. */
static void arm_set(ctl *c, int s, double a, double e, double ab)
{
    double sx = s == 0 ? 1 : -1;
    double u[3] = { sx * sin(ab), -cos(ab) * cos(a), cos(ab) * sin(a) };
    double w[3] = { sx * sin(ab) * 0.6, -cos(ab) * cos(a + e), cos(ab) * sin(a + e) };
    v_unit(u);
    v_unit(w);
    memcpy(c->arm_u[s], u, sizeof u);
    memcpy(c->arm_w[s], w, sizeof w);
}

static void ctl_stand(ctl *c, const synth_body *b)
{
    memset(c, 0, sizeof *c);
    c->root[1] = b->ankle_y - b->offset[7][1] - b->offset[4][1] - b->offset[1][1] - 0.004;
    arm_hang(c);
    for (int s = 0; s < 2; s++) {
        c->toe[s][0] = b->offset[1 + s][0] * 1.05;
        c->toe[s][1] = b->toe_y;
        c->toe[s][2] = b->offset[10 + s][2] + b->offset[7 + s][2] + b->offset[4 + s][2];
        c->foot_yaw[s] = (s == 0 ? 1 : -1) * 6 * DEG;
        c->planted[s] = 1;
    }
}

/* Two-bone IK of arm s (a hand placed on the floor): the shoulder from the
 * trunk's forward kinematics (G of joints 0..9 already set), the elbow in the
 * plane of the shoulder-wrist line and the pole c->elbow_pole (chest frame);
 * writes the chest-frame upper-arm and forearm directions u, w.  A target out
 * of reach gives the straight arm towards it. */
static void arm_ik(double u[3], double w[3], const synth_body *b, const ctl *c, const mat3 *G, const double p0[3], int s)
{
    static const int chain[4] = { 3, 6, 9, 13 };
    double sh[3] = { p0[0], p0[1], p0[2] }, d[3];
    for (int i = 0; i < 4; i++) { /* pelvis -> spine1 -> spine2 -> spine3 -> collar -> shoulder */
        int j = i == 3 ? 13 + s : chain[i], q = synth_parent[j];
        m_apply(d, G[q], b->offset[j]);
        for (int k = 0; k < 3; k++) sh[k] += d[k];
    }
    m_apply(d, G[9], b->offset[16 + s]); /* the collars carry the chest's rotation */
    for (int k = 0; k < 3; k++) sh[k] += d[k];
    double L1 = v_norm(b->offset[18 + s]), L2 = v_norm(b->offset[20 + s]), D[3], pole[3], v[3];
    for (int k = 0; k < 3; k++) D[k] = c->wrist[s][k] - sh[k];
    double dist = v_norm(D);
    double dmin = fabs(L1 - L2) + 1e-6, dmax = (L1 + L2) * (1 - 1e-9);
    if (dist < 1e-9) D[0] = 0, D[1] = -1, D[2] = 0, dist = dmax;
    v_unit(D);
    dist = fmin(dmax, fmax(dmin, dist));
    m_apply(pole, G[9], c->elbow_pole[s]);
    double pu = v_dot(pole, D);
    for (int k = 0; k < 3; k++) v[k] = pole[k] - pu * D[k];
    if (v_norm(v) < 1e-9) v[0] = 0, v[1] = 1, v[2] = 0;
    v_unit(v);
    double a = (L1 * L1 - L2 * L2 + dist * dist) / (2 * dist), h = sqrt(fmax(0, L1 * L1 - a * a));
    double up[3], fo[3];
    for (int k = 0; k < 3; k++) {
        up[k] = a * D[k] + h * v[k];           /* shoulder -> elbow */
        fo[k] = dist * D[k] - up[k];           /* elbow -> wrist */
    }
    mat3 Gt = m_t(G[9]);
    m_apply(u, Gt, up);
    m_apply(w, Gt, fo);
    v_unit(u);
    v_unit(w);
}

/* Solve one control frame: global rotations G (22) and positions p (22). */
static void pose_solve(const synth_body *b, const ctl *c, mat3 G[SYNTH_J], double p[SYNTH_J][3])
{
    const double Z[3] = { 0, 0, 1 };
    mat3 G0 = m_mul(m_ry(c->yaw), m_mul(m_rx(c->pitch), m_rz(c->roll)));
    double ankle[2][3], hipoff[2][3];
    mat3 Gf[2];
    for (int s = 0; s < 2; s++) {
        double d[3];
        Gf[s] = m_mul(m_ry(c->foot_yaw[s]), m_rx(c->foot_pitch[s]));
        m_apply(d, Gf[s], b->offset[10 + s]);
        for (int k = 0; k < 3; k++) ankle[s][k] = c->toe[s][k] - d[k];
        m_apply(hipoff[s], G0, b->offset[1 + s]);
    }
    /* pelvis height: as desired, but low enough that planted feet are reachable */
    double y = c->root[1];
    double reach = (b->leg_thigh + b->leg_shin) * 0.995;
    for (int s = 0; s < 2; s++) {
        if (!c->planted[s]) continue;
        double dx = ankle[s][0] - (c->root[0] + hipoff[s][0]);
        double dz = ankle[s][2] - (c->root[2] + hipoff[s][2]);
        double h2 = reach * reach - dx * dx - dz * dz;
        if (h2 > 0) {
            double ymax = ankle[s][1] + sqrt(h2) - hipoff[s][1];
            if (y > ymax) y = ymax;
        }
    }
    double p0[3] = { c->root[0], y, c->root[2] };
    for (int j = 0; j < SYNTH_J; j++) G[j] = m_id();
    G[0] = G0;
    memcpy(p[0], p0, sizeof p0);
    /* legs: two-bone analytic IK, knee in the plane spanned by the hip-ankle
     * line and the foot's forward direction (knees bend forward) */
    for (int s = 0; s < 2; s++) {
        int hip = 1 + s, knee = 4 + s, ank = 7 + s;
        double L1 = b->leg_thigh, L2 = b->leg_shin, hp[3], D[3], f[3];
        for (int k = 0; k < 3; k++) hp[k] = p0[k] + hipoff[s][k], D[k] = ankle[s][k] - hp[k];
        double d = v_norm(D);
        double dmin = fabs(L1 - L2) + 1e-6, dmax = (L1 + L2) * (1 - 1e-9);
        if (d < 1e-9) D[0] = 0, D[1] = -1, D[2] = 0, d = dmax;
        double u[3] = { D[0] / v_norm(D), D[1] / v_norm(D), D[2] / v_norm(D) };
        if (d > dmax) d = dmax;
        if (d < dmin) d = dmin;
        f[0] = sin(c->foot_yaw[s]), f[1] = 0, f[2] = cos(c->foot_yaw[s]);
        double a = (L1 * L1 - L2 * L2 + d * d) / (2 * d);
        double h = sqrt(fmax(0, L1 * L1 - a * a));
        double fu = v_dot(f, u), v[3];
        for (int k = 0; k < 3; k++) v[k] = f[k] - fu * u[k];
        if (v_norm(v) < 1e-9) v[0] = 0, v[1] = 0, v[2] = 1;
        v_unit(v);
        double kp[3], ap[3], thigh[3], shin[3];
        for (int k = 0; k < 3; k++) {
            kp[k] = hp[k] + a * u[k] + h * v[k];
            ap[k] = hp[k] + d * u[k];
            thigh[k] = kp[k] - hp[k];
            shin[k] = ap[k] - kp[k];
        }
        G[hip] = align2(b->offset[knee], Z, thigh, f);
        G[knee] = align2(b->offset[ank], Z, shin, f);
        G[ank] = Gf[s];
        G[10 + s] = Gf[s];
    }
    /* spine, neck, head */
    G[3] = m_mul(G0, m_mul(m_rx(c->bend * 0.3), m_mul(m_rz(c->side / 3), m_ry(c->twist / 3))));
    G[6] = m_mul(G[3], m_mul(m_rx(c->bend * 0.35), m_mul(m_rz(c->side / 3), m_ry(c->twist / 3))));
    G[9] = m_mul(G[6], m_mul(m_rx(c->bend * 0.35), m_mul(m_rz(c->side / 3), m_ry(c->twist / 3))));
    G[12] = m_mul(G[9], m_rx(c->neck * 0.5));
    G[15] = m_mul(G[12], m_rx(c->neck * 0.5));
    G[13] = G[9];
    G[14] = G[9];
    /* arms: chest-frame directions -> rotations relative to the chest */
    for (int s = 0; s < 2; s++) {
        double au[3], aw[3];
        memcpy(au, c->arm_u[s], sizeof au);
        memcpy(aw, c->arm_w[s], sizeof aw);
        if (c->hand_ik[s]) arm_ik(au, aw, b, c, G, p0, s);
        G[16 + s] = m_mul(G[9], align_min(b->offset[18 + s], au));
        G[18 + s] = m_mul(G[9], align_min(b->offset[20 + s], aw));
        G[20 + s] = G[18 + s];
    }
    /* forward kinematics: p_j = p_parent + G_parent offset_j */
    for (int j = 1; j < SYNTH_J; j++) {
        int q = synth_parent[j];
        double d[3];
        m_apply(d, G[q], b->offset[j]);
        for (int k = 0; k < 3; k++) p[j][k] = p[q][k] + d[k];
    }
}

/* ---- footholds and the stepping clock -------------------------------- */

typedef struct {
    double toe[3], yaw;
    double t_on, t_off;
    double lift;           /* swing height after this plant (m) */
    double kick_d, kick_h; /* a kick swing: forward reach and height of the toe (m) */
} plant;

#define MAX_PLANTS 64

static double smooth3(double x) { return x <= 0 ? 0 : x >= 1 ? 1 : x * x * (3 - 2 * x); }
static double smooth5(double x) { return x <= 0 ? 0 : x >= 1 ? 1 : x * x * x * (x * (6 * x - 15) + 10); }
static double bump(double x) { return x <= 0 || x >= 1 ? 0 : sin(PI * x); } /* 0 -> 1 -> 0 */
static double clamp01(double x) { return x < 0 ? 0 : x > 1 ? 1 : x; }

/* Fill the toe track of foot s for frames 0..T-1 from plants pl[0..n). */
static void foot_track(ctl *cs, int T, int s, const plant *pl, int n, double heel_pitch)
{
    for (int t = 0; t < T; t++) {
        ctl *c = &cs[t];
        double tm = t * DT;
        int i = 0;
        while (i + 1 < n && tm > pl[i].t_off && tm >= pl[i + 1].t_on) i++;
        const plant *a = &pl[i];
        if (tm <= a->t_off || i + 1 >= n) { /* stance: toe fixed, heel rises at the end */
            memcpy(c->toe[s], a->toe, sizeof a->toe);
            c->foot_yaw[s] = a->yaw;
            double hd = fmin(0.16, 0.35 * (a->t_off - a->t_on));
            c->foot_pitch[s] = i + 1 < n ? heel_pitch * smooth3((tm - (a->t_off - hd)) / hd) : 0;
            c->planted[s] = 1;
            continue;
        }
        const plant *b = &pl[i + 1];
        double u = (tm - a->t_off) / (b->t_on - a->t_off);
        double hf = smooth5((u - 0.14) / 0.72); /* lift first, then travel */
        for (int k = 0; k < 3; k++) c->toe[s][k] = a->toe[k] + (b->toe[k] - a->toe[k]) * hf;
        double dy = b->yaw - a->yaw;
        c->foot_yaw[s] = a->yaw + dy * hf;
        c->toe[s][1] += a->lift * pow(bump(u), 0.6);
        c->foot_pitch[s] = heel_pitch * (1 - smooth3(u / 0.45)) - 12 * DEG * bump((u - 0.5) * 2) * (a->lift > 0.03);
        if (a->kick_h > 0) {
            double k = bump(u);
            c->toe[s][0] += sin(a->yaw) * a->kick_d * k;
            c->toe[s][2] += cos(a->yaw) * a->kick_d * k;
            c->toe[s][1] += a->kick_h * pow(k, 1.5);
            c->foot_pitch[s] = -25 * DEG * k;
        }
        c->planted[s] = 0;
    }
}

/* A locomotion segment: body-frame velocity and yaw rate held for dur seconds. */
typedef struct {
    double dur, vf, vl, w;
} seg;

typedef struct {
    double freq, duty, lift, width, bias, heel;    /* stepping */
    double crouch, bob, sway, lean;               /* pelvis */
    double arm_amp, elbow, arm_ab;                /* arms */
    double smooth;                                /* command smoothing (s) */
    double t_stop;                                /* no new step after this time (s); <=0 never */
} gait;

#define PATH_EXTRA 60

/* Locomotion: integrate the smoothed commands into a pelvis path, place a
 * foothold per half cycle under the hip at mid-stance, fill ctl[0..T). */
static void locomotion(ctl *cs, int T, const synth_body *b, const gait *g, const seg *sg, int nseg)
{
    int TX = T + PATH_EXTRA;
    double cmd[SYNTH_MAX_FRAMES + PATH_EXTRA][3], sm[SYNTH_MAX_FRAMES + PATH_EXTRA][3];
    double px[SYNTH_MAX_FRAMES + PATH_EXTRA], pz[SYNTH_MAX_FRAMES + PATH_EXTRA], yw[SYNTH_MAX_FRAMES + PATH_EXTRA];
    for (int t = 0; t < TX; t++) {
        double tm = t * DT, acc = 0;
        int i = 0;
        while (i + 1 < nseg && tm >= acc + sg[i].dur) acc += sg[i].dur, i++;
        int after = (tm >= acc + sg[i].dur && i == nseg - 1);
        cmd[t][0] = after ? 0 : sg[i].vf;
        cmd[t][1] = after ? 0 : sg[i].vl;
        cmd[t][2] = after ? 0 : sg[i].w;
    }
    /* two passes of a causal box filter: velocities start at 0 and ramp */
    int wdt = (int)(g->smooth * SYNTH_FPS / 2) + 1;
    for (int pass = 0; pass < 2; pass++) {
        for (int t = 0; t < TX; t++)
            for (int k = 0; k < 3; k++) {
                double acc = 0;
                for (int q = t - wdt + 1; q <= t; q++) acc += q >= 0 ? cmd[q][k] : 0;
                sm[t][k] = acc / wdt;
            }
        memcpy(cmd, sm, sizeof(double) * 3 * TX);
    }
    px[0] = cs[0].root[0], pz[0] = cs[0].root[2], yw[0] = cs[0].yaw;
    for (int t = 1; t < TX; t++) {
        double y = yw[t - 1] + 0.5 * cmd[t][2] * DT;
        px[t] = px[t - 1] + (sin(y) * cmd[t][0] + cos(y) * cmd[t][1]) * DT;
        pz[t] = pz[t - 1] + (cos(y) * cmd[t][0] - sin(y) * cmd[t][1]) * DT;
        yw[t] = yw[t - 1] + cmd[t][2] * DT;
    }
    /* footholds */
    plant pl[2][MAX_PLANTS];
    int np[2] = { 0, 0 };
    for (int s = 0; s < 2; s++) {
        double sx = s == 0 ? 1 : -1;
        for (int k = 0; k < MAX_PLANTS; k++) {
            double tmid = (k + 0.5 * s) / g->freq;
            double ton = tmid - g->duty / (2 * g->freq), toff = tmid + g->duty / (2 * g->freq);
            if (k > 0 && (ton > (TX - 1) * DT || (g->t_stop > 0 && ton > g->t_stop))) break;
            double tq = fmax(0, fmin((TX - 1) * DT, tmid - g->bias / g->freq));
            int i0 = (int)(tq * SYNTH_FPS);
            if (i0 > TX - 2) i0 = TX - 2;
            double fr = tq * SYNTH_FPS - i0;
            double x = px[i0] + (px[i0 + 1] - px[i0]) * fr, z = pz[i0] + (pz[i0 + 1] - pz[i0]) * fr;
            int im = (int)fmin(TX - 1, fmax(0, tmid * SYNTH_FPS));
            double y = yw[im];
            plant *p = &pl[s][np[s]++];
            memset(p, 0, sizeof *p);
            double lx = sx * g->width, lz = b->offset[10][2] + b->offset[7][2];
            if (k == 0) y = yw[0], x = px[0], z = pz[0], ton = -1e9;
            p->toe[0] = x + cos(y) * lx + sin(y) * lz;
            p->toe[1] = b->toe_y;
            p->toe[2] = z - sin(y) * lx + cos(y) * lz;
            p->yaw = y + sx * 6 * DEG;
            p->t_on = ton;
            p->t_off = toff;
            p->lift = g->lift;
        }
        if (g->t_stop > 0 && np[s] < MAX_PLANTS) {
            /* stopping: one closing step brings the foot beside the other, under
             * where the pelvis comes to rest */
            plant *last = &pl[s][np[s] - 1], *p = &pl[s][np[s]++];
            int te = TX - 1;
            double y = yw[te], lx = sx * g->width, lz = b->offset[10][2] + b->offset[7][2];
            memset(p, 0, sizeof *p);
            p->toe[0] = px[te] + cos(y) * lx + sin(y) * lz;
            p->toe[1] = b->toe_y;
            p->toe[2] = pz[te] - sin(y) * lx + cos(y) * lz;
            p->yaw = y + sx * 6 * DEG;
            p->t_on = last->t_off + (1 - g->duty) / g->freq;
            p->lift = g->lift;
        }
        pl[s][np[s] - 1].t_off = 1e9;
        foot_track(cs, T, s, pl[s], np[s], g->heel);
    }
    /* pelvis, spine and arms */
    for (int t = 0; t < T; t++) {
        ctl *c = &cs[t];
        double tm = t * DT, ph = g->freq * tm;
        double speed = sqrt(cmd[t][0] * cmd[t][0] + cmd[t][1] * cmd[t][1]) + fabs(cmd[t][2]) * 0.3;
        double act = clamp01(speed / 0.3); /* stepping intensity: 0 standing .. 1 */
        if (g->t_stop > 0 && tm > g->t_stop + 0.3) act = 0;
        double sway = g->sway * cos(2 * PI * ph) * act;
        c->yaw = yw[t];
        c->root[0] = px[t] + cos(yw[t]) * sway;
        c->root[2] = pz[t] - sin(yw[t]) * sway;
        c->root[1] += -g->crouch * act + g->bob * act * cos(4 * PI * ph);
        c->pitch = g->lean * clamp01(cmd[t][0] / 1.0) * (cmd[t][0] >= 0 ? 1 : -0.5) + 0.02;
        c->twist = -0.12 * act * g->arm_amp * cos(2 * PI * (ph - 0.7));
        double sw = g->arm_amp * act * cos(2 * PI * (ph - 0.7));
        arm_set(c, 0, -sw, g->elbow * (0.3 + 0.7 * act) + 0.1, g->arm_ab);
        arm_set(c, 1, sw, g->elbow * (0.3 + 0.7 * act) + 0.1, g->arm_ab);
    }
}

/* ---- families --------------------------------------------------------- */

static const char *const subjects[] = { "a person", "someone", "a man", "a woman", "the person", "a human" };
#define NSUBJ 6
static const char *const counts[] = { "", " once", " twice", " three times", " four times" };

typedef struct {
    ctl c[SYNTH_MAX_FRAMES];
    int T;
    mola_rng *r;
    const synth_body *b;
    int v2; /* the v2 family set: more caption templates (synth.h) */
    char cap[SYNTH_CAPTIONS][SYNTH_CAPTION_LEN];
} build;

/* The templates of a family: v1's, and in v2 v1's followed by more. */
#define TPL(B, v1, v2x) ((B)->v2 ? (v2x) : (v1)), ((B)->v2 ? (int)(sizeof(v2x) / sizeof(v2x)[0]) : (int)(sizeof(v1) / sizeof(v1)[0]))

/* Write 3 captions, each from a different template (fmt has one %s for the
 * subject, then up to two more strings a1, a2). */
static void captions(build *B, const char *const *tpl, int ntpl, const char *a1, const char *a2)
{
    int used[SYNTH_CAPTIONS] = { -1, -1, -1 };
    for (int i = 0; i < SYNTH_CAPTIONS; i++) {
        int k;
        do {
            k = rnd_int(B->r, ntpl);
        } while (ntpl >= SYNTH_CAPTIONS && ((i > 0 && k == used[0]) || (i > 1 && k == used[1])));
        used[i] = k;
        char tmp[SYNTH_CAPTION_LEN];
        snprintf(tmp, sizeof tmp, tpl[k], rnd_pick(B->r, subjects, NSUBJ), a1 ? a1 : "", a2 ? a2 : "");
        /* collapse double spaces left by empty arguments, drop a trailing one */
        char *o = B->cap[i];
        size_t n = 0;
        for (const char *p = tmp; *p && n + 1 < SYNTH_CAPTION_LEN; p++) {
            if (*p == ' ' && (n == 0 || o[n - 1] == ' ')) continue;
            if (*p == ' ' && (p[1] == ',' || p[1] == '.' || p[1] == 0)) continue;
            o[n++] = *p;
        }
        o[n] = 0;
    }
}

static void stand_all(build *B)
{
    for (int t = 0; t < SYNTH_MAX_FRAMES; t++) ctl_stand(&B->c[t], B->b);
}

static gait gait_walk(mola_rng *r, double v)
{
    gait g = { 0 };
    g.freq = 0.75 + 0.25 * v + rnd_range(r, -0.04, 0.04);
    g.duty = 0.62, g.lift = rnd_range(r, 0.06, 0.09), g.width = rnd_range(r, 0.085, 0.105);
    g.bias = 0.05, g.heel = 35 * DEG;
    g.crouch = 0.02, g.bob = 0.012, g.sway = 0.02, g.lean = 0.05;
    g.arm_amp = rnd_range(r, 0.25, 0.4), g.elbow = 0.25, g.arm_ab = 0.05, g.smooth = 0.8;
    return g;
}

static int frames_for(double seconds)
{
    int T = (int)(seconds * SYNTH_FPS + 0.5) + 1;
    if (T < SYNTH_MIN_ROWS + 1) T = SYNTH_MIN_ROWS + 1;
    if (T > SYNTH_MAX_FRAMES) T = SYNTH_MAX_FRAMES;
    return T;
}

static void fam_walk(build *B, int family)
{
    mola_rng *r = B->r;
    static const char *const walk[] = { "%s walks forward%s", "%s is walking straight ahead%s",
                                        "%s walks in a straight line%s", "%s takes several steps forward%s",
                                        "%s walks forwards%s" };
    static const char *const run[] = { "%s runs forward%s", "%s is running straight ahead%s",
                                       "%s sprints forward%s", "%s runs in a straight line%s" };
    static const char *const jog[] = { "%s jogs forward%s", "%s is jogging straight ahead%s",
                                       "%s jogs in a straight line%s", "%s runs forward at a slow pace%s" };
    static const char *const back[] = { "%s walks backwards%s", "%s is walking backward%s",
                                        "%s steps backwards%s", "%s moves backward step by step%s" };
    static const char *const walk2[] = { "%s walks forward%s", "%s is walking straight ahead%s",
                                         "%s walks in a straight line%s", "%s takes several steps forward%s",
                                         "%s walks forwards%s", "%s strolls forward%s", "%s goes forward on foot%s",
                                         "%s walks ahead for a while%s", "step by step, %s moves forward%s" };
    static const char *const run2[] = { "%s runs forward%s", "%s is running straight ahead%s",
                                        "%s races forward%s", "%s runs in a straight line%s", "%s dashes ahead%s",
                                        "%s is running forwards%s", "%s runs ahead for a few seconds%s" };
    static const char *const jog2[] = { "%s jogs forward%s", "%s is jogging straight ahead%s",
                                        "%s jogs in a straight line%s", "%s runs forward at a slow pace%s",
                                        "%s goes for a short jog forward%s", "%s jogs ahead%s",
                                        "at an easy pace, %s jogs forward%s" };
    static const char *const back2[] = { "%s walks backwards%s", "%s is walking backward%s",
                                         "%s steps backwards%s", "%s moves backward step by step%s",
                                         "%s retreats backwards%s", "%s walks back without turning around%s",
                                         "%s takes steps backward%s", "facing forward, %s walks backwards%s" };
    gait g;
    seg s = { 0 };
    double v;
    const char *adv = "";
    if (family == SYN_RUN) {
        v = rnd_range(r, 2.5, 3.5);
        g = gait_walk(r, 1.2);
        g.freq = 1.4 + 0.05 * (v - 2.5) + rnd_range(r, -0.03, 0.03);
        g.duty = 0.36, g.lift = rnd_range(r, 0.18, 0.25), g.width = 0.07, g.bias = 0.0, g.heel = 30 * DEG;
        g.crouch = 0.06, g.bob = -0.025, g.sway = 0.01, g.lean = 0.2;
        g.arm_amp = 0.6, g.elbow = 1.4, g.smooth = 1.0;
        adv = v > 3.2 ? (rnd_u(r) < 0.5 ? " fast" : " quickly") : "";
        s.dur = rnd_range(r, 3.5, 8);
        captions(B, TPL(B, run, run2), adv, NULL);
    } else if (family == SYN_JOG) {
        v = rnd_range(r, 1.8, 2.4);
        g = gait_walk(r, 1.2);
        g.freq = 1.3 + rnd_range(r, -0.04, 0.06);
        g.duty = 0.42, g.lift = rnd_range(r, 0.12, 0.16), g.width = 0.08, g.bias = 0.02, g.heel = 30 * DEG;
        g.crouch = 0.04, g.bob = -0.018, g.sway = 0.012, g.lean = 0.12;
        g.arm_amp = 0.45, g.elbow = 1.25, g.smooth = 1.0;
        s.dur = rnd_range(r, 3.5, 9);
        captions(B, TPL(B, jog, jog2), "", NULL);
    } else if (family == SYN_WALK_BACK) {
        v = -rnd_range(r, 0.6, 1.0);
        g = gait_walk(r, 1.0);
        g.freq = 0.95 + rnd_range(r, -0.05, 0.05);
        g.duty = 0.65, g.lift = rnd_range(r, 0.055, 0.075), g.bias = -0.05, g.heel = 0;
        g.lean = 0, g.arm_amp *= 0.5;
        adv = v > -0.75 ? " slowly" : "";
        s.dur = rnd_range(r, 3, 9);
        captions(B, TPL(B, back, back2), adv, NULL);
    } else {
        v = rnd_range(r, 0.8, 1.7);
        g = gait_walk(r, v);
        static const char *const slow[] = { " slowly", " at a slow pace", " leisurely" };
        static const char *const fast[] = { " quickly", " briskly", " fast" };
        adv = v < 1.0 ? rnd_pick(r, slow, 3) : v > 1.45 ? rnd_pick(r, fast, 3) : "";
        s.dur = rnd_range(r, 3, 9.5);
        captions(B, TPL(B, walk, walk2), adv, NULL);
    }
    s.vf = v;
    B->T = frames_for(s.dur);
    locomotion(B->c, B->T, B->b, &g, &s, 1);
}

static void fam_side(build *B)
{
    static const char *const tpl[] = { "%s side steps to the %s", "%s steps sideways to the %s",
                                       "%s shuffles sideways to the %s", "%s moves sideways to the %s" };
    static const char *const tpl2[] = { "%s side steps to the %s", "%s steps sideways to the %s",
                                        "%s shuffles sideways to the %s", "%s moves sideways to the %s",
                                        "%s sidesteps to the %s", "%s moves to the %s with side steps",
                                        "%s steps to the %s side several times", "facing forward, %s steps sideways to the %s" };
    int left = rnd_u(B->r) < 0.5;
    gait g = gait_walk(B->r, 1.0);
    g.freq = 0.9 + rnd_range(B->r, -0.05, 0.05), g.duty = 0.66, g.lift = rnd_range(B->r, 0.055, 0.075);
    g.width = 0.15, g.heel = 0, g.bias = 0, g.arm_amp = 0.05, g.arm_ab = 0.12, g.sway = 0, g.lean = 0;
    seg s = { rnd_range(B->r, 3, 8), 0, (left ? 1 : -1) * rnd_range(B->r, 0.3, 0.45), 0 };
    B->T = frames_for(s.dur + 0.8);
    locomotion(B->c, B->T, B->b, &g, &s, 1);
    captions(B, TPL(B, tpl, tpl2), left ? "left" : "right", NULL);
}

static gait gait_turn(mola_rng *r)
{
    gait g = gait_walk(r, 1.0);
    g.freq = 1.0 + rnd_range(r, -0.05, 0.05), g.duty = 0.64, g.lift = rnd_range(r, 0.05, 0.07);
    g.heel = 0, g.bias = 0, g.arm_amp = 0.08, g.sway = 0.01;
    return g;
}

static void fam_turn(build *B)
{
    static const char *const t90[] = { "%s turns to the %s", "%s turns %s in place", "%s turns ninety degrees to the %s",
                                       "%s rotates the body to the %s" };
    static const char *const t180[] = { "%s turns around to the %s", "%s turns around over the %s shoulder",
                                        "%s does a half turn to the %s", "%s turns all the way around to the %s" };
    static const char *const t90b[] = { "%s turns to the %s", "%s turns %s in place", "%s turns ninety degrees to the %s",
                                        "%s rotates the body to the %s", "%s pivots to the %s",
                                        "%s makes a quarter turn to the %s", "standing in place, %s turns %s" };
    static const char *const t180b[] = { "%s turns around to the %s", "%s turns around over the %s shoulder",
                                         "%s does a half turn to the %s", "%s turns all the way around to the %s",
                                         "%s turns to face the other way, turning %s",
                                         "%s turns back over the %s shoulder" };
    static const char *const t90cw[] = { "%s turns %s", "%s turns %s in place", "%s rotates %s by ninety degrees",
                                         "%s makes a quarter turn %s" };
    static const char *const t180cw[] = { "%s turns around %s", "%s does a half turn %s",
                                          "%s turns %s to face the other way" };
    int left = rnd_u(B->r) < 0.5, half = rnd_u(B->r) < 0.35;
    double ang = (half ? PI : PI / 2) * (left ? 1 : -1), dur = rnd_range(B->r, 1.4, 2.2) * (half ? 1.5 : 1);
    gait g = gait_turn(B->r);
    seg s[3] = { { 0.3, 0, 0, 0 }, { dur, 0, 0, ang / dur }, { 1.0, 0, 0, 0 } };
    g.t_stop = 0.3 + dur + 0.5;
    B->T = frames_for(0.3 + dur + rnd_range(B->r, 1.2, 2.0));
    locomotion(B->c, B->T, B->b, &g, s, 3);
    if (B->v2 && rnd_u(B->r) < 0.3) {
        const char *cw = left ? "counterclockwise" : "clockwise";
        if (half) captions(B, t180cw, 3, cw, NULL);
        else captions(B, t90cw, 4, cw, NULL);
    } else if (half) captions(B, TPL(B, t180, t180b), left ? "left" : "right", NULL);
    else captions(B, TPL(B, t90, t90b), left ? "left" : "right", NULL);
}

static void fam_circle(build *B)
{
    static const char *const tpl[] = { "%s walks in a circle%s", "%s walks around in a circle%s",
                                       "%s is walking in a circular path%s", "%s walks in a circle to the %s" };
    int ccw = rnd_u(B->r) < 0.5;
    double v = rnd_range(B->r, 0.9, 1.3), R = rnd_range(B->r, 0.9, 1.8);
    gait g = gait_walk(B->r, v);
    double dur = rnd_range(B->r, 6, 9.5);
    R = fmin(R, 0.9 * v * (dur - 0.8) / (2 * PI)); /* at least one whole circle */
    seg s = { dur, v, 0, (ccw ? 1 : -1) * v / R };
    B->T = frames_for(s.dur);
    locomotion(B->c, B->T, B->b, &g, &s, 1);
    const char *dir = ccw ? " counterclockwise" : " clockwise";
    static const char *const tpl2[] = { "%s walks in a%s circle", "%s walks around in a%s circle",
                                        "%s walks%s in a circle", "%s walks in a circle to the %s" };
    if (B->v2) {
        static const char *const cw3[] = { "%s walks in a%s circle", "%s walks around in a%s circle",
                                           "%s walks%s in a circle", "%s walks in a circle%s",
                                           "%s circles around%s", "%s walks a full circle%s",
                                           "%s walks in a loop%s" };
        static const char *const lr3[] = { "%s walks in a circle to the %s", "%s walks around in a circle to the %s",
                                           "%s walks in a circle turning %s", "%s circles around to the %s",
                                           "%s walks a full circle, turning to the %s" };
        if (rnd_u(B->r) < 0.6) captions(B, cw3, 7, dir, NULL);
        else captions(B, lr3, 5, ccw ? "left" : "right", NULL);
        return;
    }
    if (rnd_u(B->r) < 0.5) captions(B, tpl, 3, "", NULL), snprintf(B->cap[2], SYNTH_CAPTION_LEN, "%s walks in a circle to the %s", rnd_pick(B->r, subjects, NSUBJ), ccw ? "left" : "right");
    else captions(B, tpl2, 3, dir, NULL);
    (void)tpl2[3];
}

/* Jumps: crouch, take off with the heels rising, a ballistic flight, land and
 * absorb.  forward > 0 moves each jump that far. */
static void fam_jump(build *B, int forward)
{
    static const char *const inplace[] = { "%s jumps up and down%s", "%s jumps in place%s", "%s jumps on the spot%s",
                                           "%s hops up in place%s" };
    static const char *const fwd[] = { "%s jumps forward%s", "%s leaps forward%s", "%s does a long jump forward%s",
                                       "%s jumps ahead with both feet%s" };
    mola_rng *r = B->r;
    int reps = 1 + rnd_int(r, 3);
    double h = rnd_range(r, 0.12, 0.3), D = forward ? rnd_range(r, 0.5, 1.1) : 0;
    double tf = 2 * sqrt(2 * h / 9.81) + (forward ? 0.08 : 0);
    double tcr = rnd_range(r, 0.4, 0.55), tland = rnd_range(r, 0.4, 0.55), pause = rnd_range(r, 0.2, 0.6);
    double depth = rnd_range(r, 0.12, 0.22);
    double t0 = rnd_range(r, 0.3, 0.7), period = tcr + tf + tland + pause;
    B->T = frames_for(t0 + reps * period + 0.5);
    stand_all(B);
    plant pl[2][8];
    for (int s = 0; s < 2; s++)
        for (int k = 0; k <= reps; k++) {
            plant *p = &pl[s][k];
            memset(p, 0, sizeof *p);
            memcpy(p->toe, B->c[0].toe[s], sizeof p->toe);
            p->toe[2] += D * k;
            p->yaw = B->c[0].foot_yaw[s];
            p->t_on = k == 0 ? -1e9 : t0 + (k - 1) * period + tcr + tf;
            p->t_off = k == reps ? 1e9 : t0 + k * period + tcr;
            p->lift = h * 0.9;
        }
    for (int s = 0; s < 2; s++) foot_track(B->c, B->T, s, pl[s], reps + 1, 35 * DEG);
    double y0 = B->c[0].root[1];
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        double tm = t * DT, dy = 0, arm = 0, lean = 0, z = 0;
        int k = (int)floor((tm - t0) / period);
        if (k >= reps) k = reps - 1;
        if (k < 0) k = 0;
        double u = tm - t0 - k * period;
        z = D * k;
        if (u < 0) {
        } else if (u < tcr) {
            double q = u / tcr;
            dy = -depth * bump(q * 0.85) + 0.06 * smooth3((q - 0.8) / 0.2); /* extend onto the toes */
            arm = -0.7 * smooth3(q / 0.7) + 1.2 * smooth3((q - 0.7) / 0.3);
            lean = 0.35 * bump(q * 0.85);
            z += 0.08 * D * q;
        } else if (u < tcr + tf) {
            double q = (u - tcr) / tf;
            dy = 0.06 + 4 * h * q * (1 - q);
            arm = 0.5 + 1.3 * bump(q);
            z += D * (0.08 + 0.84 * q);
            lean = 0.05;
        } else if (u < tcr + tf + tland) {
            double q = (u - tcr - tf) / tland;
            dy = 0.06 * (1 - smooth3(q / 0.2)) - depth * 0.8 * bump(q);
            arm = 0.5 * (1 - smooth3(q));
            lean = 0.3 * bump(q);
            z += D * (0.92 + 0.08 * q);
        } else {
            z += D;
        }
        if (tm >= t0 + reps * period) z = D * reps, dy = 0, arm = 0, lean = 0;
        c->root[1] = y0 + dy;
        c->root[2] = z;
        c->pitch = lean * 0.6;
        c->bend = lean * 0.6;
        c->neck = -lean * 0.6;
        arm_set(c, 0, arm, 0.3, 0.08);
        arm_set(c, 1, arm, 0.3, 0.08);
    }
    static const char *const inplace2[] = { "%s jumps up and down%s", "%s jumps in place%s", "%s jumps on the spot%s",
                                            "%s hops up in place%s", "%s jumps straight up%s",
                                            "%s does a jump in place%s", "without moving forward, %s jumps%s" };
    static const char *const fwd2[] = { "%s jumps forward%s", "%s leaps forward%s", "%s does a long jump forward%s",
                                        "%s jumps ahead with both feet%s", "%s hops forward%s",
                                        "%s jumps forwards%s", "with both feet together, %s jumps ahead%s" };
    const char *cnt = reps == 1 ? (rnd_u(r) < 0.5 ? " once" : "") : reps == 2 ? " twice" : " three times";
    if (forward) captions(B, TPL(B, fwd, fwd2), cnt, NULL);
    else captions(B, TPL(B, inplace, inplace2), cnt, NULL);
}

static void fam_squat(build *B)
{
    static const char *const tpl[] = { "%s squats down and stands back up%s", "%s does squats%s",
                                       "%s bends the knees and squats%s", "%s squats%s",
                                       "%s lowers into a squat and rises again%s" };
    mola_rng *r = B->r;
    int reps = 1 + rnd_int(r, 4);
    double depth = rnd_range(r, 0.25, 0.42), down = rnd_range(r, 0.7, 1.1), hold = rnd_range(r, 0.1, 0.5);
    double up = rnd_range(r, 0.7, 1.1), t0 = rnd_range(r, 0.3, 0.6), period = down + hold + up + 0.2;
    if (t0 + reps * period > 9.3) reps = (int)((9.3 - t0) / period);
    if (reps < 1) reps = 1;
    B->T = frames_for(t0 + reps * period + 0.5);
    stand_all(B);
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        for (int s = 0; s < 2; s++) {
            double sx = s == 0 ? 1 : -1;
            c->toe[s][0] = sx * 0.13;
            c->foot_yaw[s] = sx * 15 * DEG;
        }
        double u = t * DT - t0, k = 0;
        if (u > 0 && u < reps * period) {
            double q = fmod(u, period);
            k = q < down ? smooth3(q / down) : q < down + hold ? 1 : q < down + hold + up ? 1 - smooth3((q - down - hold) / up) : 0;
        }
        c->root[1] -= depth * k;
        c->root[2] = -0.12 * k;
        c->pitch = 0.55 * k;
        c->bend = 0.15 * k;
        c->neck = -0.5 * k;
        arm_set(c, 0, 1.5 * k, 0.15, 0.05);
        arm_set(c, 1, 1.5 * k, 0.15, 0.05);
    }
    static const char *const tpl2[] = { "%s squats down and stands back up%s", "%s does squats%s",
                                        "%s bends the knees and squats%s", "%s squats%s",
                                        "%s lowers into a squat and rises again%s", "%s squats down%s",
                                        "%s bends both knees deeply into a squat and comes back up%s",
                                        "keeping the back straight, %s squats%s" };
    captions(B, TPL(B, tpl, tpl2), reps == 1 ? "" : counts[reps], NULL);
}

/* arm s at the waving pose blended by k (0 hang .. 1 up), forearm angle th */
static void arm_wave(ctl *c, int s, double k, double th)
{
    double sx = s == 0 ? 1 : -1;
    double u1[3] = { sx * sin(140 * DEG), -cos(140 * DEG), 0.15 }, w1[3] = { sx * sin(th), cos(th), 0.15 };
    for (int i = 0; i < 3; i++) {
        c->arm_u[s][i] = c->arm_u[s][i] * (1 - k) + u1[i] * k;
        c->arm_w[s][i] = c->arm_w[s][i] * (1 - k) + w1[i] * k;
    }
    v_unit(c->arm_u[s]);
    v_unit(c->arm_w[s]);
}

static void fam_wave(build *B)
{
    static const char *const tpl[] = { "%s waves with the %s hand", "%s raises the %s hand and waves",
                                       "%s waves hello with the %s hand", "%s lifts the %s arm and waves it",
                                       "%s waves the %s hand in greeting" };
    mola_rng *r = B->r;
    int s = rnd_u(r) < 0.5 ? 0 : 1, n = 3 + rnd_int(r, 4);
    double f = rnd_range(r, 1.5, 2.5), t0 = rnd_range(r, 0.3, 0.8), tr = rnd_range(r, 0.5, 0.8);
    double amp = rnd_range(r, 20, 35) * DEG, tw = n / f;
    B->T = frames_for(t0 + 2 * tr + tw + rnd_range(r, 0.3, 1.0));
    stand_all(B);
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        double u = t * DT - t0;
        double k = smooth3(u / tr) * (1 - smooth3((u - tr - tw) / tr));
        double th = 10 * DEG + amp * sin(2 * PI * f * fmax(0, u - tr)) * smooth3((u - tr * 0.5) / (tr * 0.5));
        arm_wave(c, s, k, -th);
        c->side = (s == 0 ? -1 : 1) * 0.04 * k;
    }
    static const char *const tpl2[] = { "%s waves with the %s hand%s", "%s raises the %s hand and waves%s",
                                        "%s waves hello with the %s hand%s", "%s lifts the %s arm and waves it%s",
                                        "%s waves the %s hand in a friendly way%s", "%s waves hello to someone with the %s hand%s",
                                        "%s, with the %s hand raised, waves%s" };
    if (B->v2) {
        /* the count: the swings (maxima of the forearm angle, at u = tr + (m + 1/4) / f)
         * made with the arm up; named only when it does not depend on where "up"
         * begins (the same with the arm blended in by more than 0.1 or than 0.9) */
        int n_lo = 0, n_hi = 0;
        for (int m = 0; m < 12; m++) {
            double u = tr + (m + 0.25) / f, k = smooth3(u / tr) * (1 - smooth3((u - tr - tw) / tr));
            n_lo += k > 0.1, n_hi += k > 0.9;
        }
        const char *cnt = n_lo == n_hi && n_hi <= 4 && rnd_u(r) < 0.5 ? counts[n_hi] : "";
        captions(B, tpl2, 7, s == 0 ? "left" : "right", cnt);
        return;
    }
    captions(B, tpl, 5, s == 0 ? "left" : "right", NULL);
}

static void fam_raise(build *B)
{
    static const char *const fwd[] = { "%s raises both arms%s", "%s lifts both arms above the head%s",
                                       "%s puts both hands up in the air%s", "%s raises both hands over the head%s" };
    static const char *const side[] = { "%s raises both arms out to the sides%s", "%s lifts both arms sideways%s",
                                        "%s spreads both arms out to the side%s", "%s raises both arms sideways%s" };
    mola_rng *r = B->r;
    int sideways = rnd_u(r) < 0.4, reps = 1 + rnd_int(r, 3);
    double top = sideways ? rnd_range(r, 80, 100) * DEG : rnd_range(r, 150, 175) * DEG;
    double up = rnd_range(r, 0.6, 1.0), hold = rnd_range(r, 0.3, 1.0), down = rnd_range(r, 0.6, 1.0);
    double t0 = rnd_range(r, 0.3, 0.6), period = up + hold + down + 0.2;
    B->T = frames_for(t0 + reps * period + 0.4);
    stand_all(B);
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        double u = t * DT - t0, k = 0;
        if (u > 0 && u < reps * period) {
            double q = fmod(u, period);
            k = q < up ? smooth3(q / up) : q < up + hold ? 1 : q < up + hold + down ? 1 - smooth3((q - up - hold) / down) : 0;
        }
        for (int s = 0; s < 2; s++) {
            if (sideways) arm_set(c, s, 0, 0.1 * (1 - k), 0.07 + top * k);
            else arm_set(c, s, top * k, 0.15 * (1 - k), 0.07 + 0.1 * k);
        }
        c->neck = -0.2 * k * !sideways;
    }
    static const char *const fwd2[] = { "%s raises both arms%s", "%s lifts both arms above the head%s",
                                        "%s puts both hands up in the air%s", "%s raises both hands over the head%s",
                                        "%s reaches up high with both hands%s", "%s holds both arms up overhead%s" };
    static const char *const side2[] = { "%s raises both arms out to the sides%s", "%s lifts both arms sideways%s",
                                         "%s spreads both arms out to the side%s", "%s raises both arms sideways%s",
                                         "%s stretches both arms out to the sides%s", "%s opens both arms wide%s" };
    const char *cnt = reps == 1 ? "" : counts[reps];
    if (sideways) captions(B, TPL(B, side, side2), cnt, NULL);
    else captions(B, TPL(B, fwd, fwd2), cnt, NULL);
}

static void fam_kick(build *B)
{
    static const char *const tpl[] = { "%s kicks with the %s leg%s", "%s kicks forward with the %s foot%s",
                                       "%s does a front kick with the %s leg%s", "%s kicks the %s leg out in front%s" };
    mola_rng *r = B->r;
    int s = rnd_u(r) < 0.5 ? 0 : 1, reps = 1 + rnd_int(r, 2);
    double tk = rnd_range(r, 0.6, 0.85), pause = rnd_range(r, 0.4, 0.8), t0 = rnd_range(r, 0.4, 0.8);
    double kd = rnd_range(r, 0.55, 0.75), kh = rnd_range(r, 0.4, 0.75);
    double period = tk + pause;
    B->T = frames_for(t0 + reps * period + 0.4);
    stand_all(B);
    plant pl[4];
    for (int k = 0; k <= reps; k++) {
        memset(&pl[k], 0, sizeof pl[k]);
        memcpy(pl[k].toe, B->c[0].toe[s], sizeof pl[k].toe);
        pl[k].yaw = B->c[0].foot_yaw[s];
        pl[k].t_on = k == 0 ? -1e9 : t0 + (k - 1) * period + tk;
        pl[k].t_off = k == reps ? 1e9 : t0 + k * period;
        pl[k].lift = 0.05, pl[k].kick_d = kd, pl[k].kick_h = kh;
    }
    foot_track(B->c, B->T, s, pl, reps + 1, 0);
    double sx = s == 0 ? 1 : -1;
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        double u = t * DT - t0, k = 0, shift = 0;
        if (u > -0.3 && u < reps * period) {
            double q = fmod(u + 0.3, period) - 0.3;
            k = bump((q) / tk);
            shift = bump((q + 0.3) / (tk + 0.5));
        }
        c->root[0] = -sx * 0.07 * shift; /* weight over the standing foot */
        c->pitch = -0.18 * k;
        c->roll = sx * 0.05 * shift;
        arm_set(c, 0, -0.3 * k * sx, 0.3, 0.1 + 0.5 * shift);
        arm_set(c, 1, 0.3 * k * sx, 0.3, 0.1 + 0.5 * shift);
    }
    static const char *const tpl2[] = { "%s kicks with the %s leg%s", "%s kicks forward with the %s foot%s",
                                        "%s does a front kick with the %s leg%s", "%s kicks the %s leg out in front%s",
                                        "%s lifts the %s leg in a kick%s", "%s kicks the air with the %s foot%s",
                                        "standing on one leg, %s kicks with the %s leg%s" };
    const char *cnt = reps == 1 ? (B->v2 && rnd_u(r) < 0.4 ? " once" : "") : " twice";
    captions(B, TPL(B, tpl, tpl2), s == 0 ? "left" : "right", cnt);
}

static void fam_bow(build *B)
{
    static const char *const tpl[] = { "%s bows%s", "%s bends forward at the waist and stands back up%s",
                                       "%s takes a bow%s", "%s bows forward%s" };
    mola_rng *r = B->r;
    int reps = 1 + rnd_int(r, 2);
    double ang = rnd_range(r, 30, 70) * DEG, down = rnd_range(r, 0.7, 1.1), hold = rnd_range(r, 0.3, 1.0);
    double up = rnd_range(r, 0.7, 1.1), t0 = rnd_range(r, 0.3, 0.7), period = down + hold + up + 0.3;
    B->T = frames_for(t0 + reps * period + 0.4);
    stand_all(B);
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        double u = t * DT - t0, k = 0;
        if (u > 0 && u < reps * period) {
            double q = fmod(u, period);
            k = q < down ? smooth3(q / down) : q < down + hold ? 1 : q < down + hold + up ? 1 - smooth3((q - down - hold) / up) : 0;
        }
        c->pitch = 0.45 * ang * k;
        c->bend = 0.55 * ang * k;
        c->root[2] = -0.12 * sin(ang) * k;
        c->neck = 0.15 * k;
        arm_set(c, 0, ang * k * 0.9, 0.1, 0.06);
        arm_set(c, 1, ang * k * 0.9, 0.1, 0.06);
    }
    static const char *const tpl2[] = { "%s bows%s", "%s bends forward at the waist and stands back up%s",
                                        "%s takes a bow%s", "%s bows forward%s", "%s bows down%s",
                                        "%s leans forward in a bow%s", "bending at the waist, %s bows%s" };
    const char *a = ang > 55 * DEG ? " deeply" : reps == 2 ? " twice" : "";
    if (B->v2 && reps == 2) a = ang > 55 * DEG ? " deeply twice" : " twice";
    captions(B, TPL(B, tpl, tpl2), a, NULL);
}

static void fam_composed(build *B, int family)
{
    static const char *const turn[] = { "%s walks forward then turns %s", "%s walks ahead and then turns to the %s",
                                        "%s walks forwards and turns %s", "%s takes a few steps forward and turns %s" };
    static const char *const back[] = { "%s walks forward, turns around and walks back",
                                        "%s walks ahead, turns around, and comes back",
                                        "%s walks forward then turns around and walks back",
                                        "%s walks a few steps, turns around and returns" };
    static const char *const wave[] = { "%s walks forward, stops and waves with the %s hand",
                                        "%s walks a few steps then waves the %s hand",
                                        "%s walks forward and then waves with the %s hand",
                                        "%s walks up and waves the %s hand" };
    mola_rng *r = B->r;
    double v = rnd_range(r, 0.9, 1.4), tw = rnd_range(r, 2.0, 3.2);
    gait g = gait_walk(r, v);
    int left = rnd_u(r) < 0.5;
    if (family == SYN_WALK_TURN) {
        double dur = rnd_range(r, 1.4, 2.0), ang = (left ? 1 : -1) * PI / 2;
        seg s[3] = { { tw, v, 0, 0 }, { dur, 0, 0, ang / dur }, { 1, 0, 0, 0 } };
        g.t_stop = tw + dur + 0.4;
        B->T = frames_for(tw + dur + 1.4);
        locomotion(B->c, B->T, B->b, &g, s, 3);
        static const char *const turn2[] = { "%s walks forward then turns %s", "%s walks ahead and then turns to the %s",
                                             "%s walks forwards and turns %s", "%s takes a few steps forward and turns %s",
                                             "%s walks straight and then makes a %s turn",
                                             "after walking forward, %s turns to the %s" };
        captions(B, TPL(B, turn, turn2), left ? "left" : "right", NULL);
    } else if (family == SYN_WALK_TURN_BACK) {
        double dur = rnd_range(r, 2.0, 2.6), tw2 = rnd_range(r, 2.0, 3.0);
        tw = fmin(tw, 8.8 - dur - tw2);
        seg s[3] = { { tw, v, 0, 0 }, { dur, 0.1, 0, (left ? 1 : -1) * PI / dur }, { tw2, v, 0, 0 } };
        B->T = frames_for(tw + dur + tw2 + 0.4);
        locomotion(B->c, B->T, B->b, &g, s, 3);
        static const char *const back2[] = { "%s walks forward, turns around and walks back",
                                             "%s walks ahead, turns around, and comes back",
                                             "%s walks forward then turns around and walks back",
                                             "%s walks a few steps, turns around and returns",
                                             "%s walks forward, turns around to the %s and walks back",
                                             "%s walks away, turns back over the %s shoulder and returns",
                                             "%s goes forward, turns around %s and comes back" };
        if (B->v2) {
            int cw = rnd_u(r) < 0.3;
            static const char *const cw3[] = { "%s walks forward, turns around %s and walks back",
                                               "%s walks ahead, turns %s and comes back" };
            if (cw) captions(B, cw3, 2, left ? "counterclockwise" : "clockwise", NULL);
            else captions(B, back2, 7, left ? "left" : "right", NULL);
        } else
            captions(B, back, 4, NULL, NULL);
    } else {
        int s = left ? 0 : 1, n = 3 + rnd_int(r, 3);
        double f = rnd_range(r, 1.5, 2.3), tr = 0.6, t1 = tw + 1.2;
        seg sg[2] = { { tw, v, 0, 0 }, { 5, 0, 0, 0 } };
        g.t_stop = tw + 0.5;
        B->T = frames_for(t1 + 2 * tr + n / f + 0.4);
        locomotion(B->c, B->T, B->b, &g, sg, 2);
        for (int t = 0; t < B->T; t++) {
            double u = t * DT - t1;
            double k = smooth3(u / tr) * (1 - smooth3((u - tr - n / f) / tr));
            double th = 10 * DEG + 30 * DEG * sin(2 * PI * f * fmax(0, u - tr));
            arm_wave(&B->c[t], s, k, -th);
        }
        static const char *const wave2[] = { "%s walks forward, stops and waves with the %s hand",
                                             "%s walks a few steps then waves the %s hand",
                                             "%s walks forward and then waves with the %s hand",
                                             "%s walks up and waves the %s hand",
                                             "%s walks up to someone and waves the %s hand",
                                             "after a short walk, %s stops and waves the %s hand" };
        captions(B, TPL(B, wave, wave2), left ? "left" : "right", NULL);
    }
}

/* ---- the families of the v2 set --------------------------------------- */

/* 0 -> 1 in `up` seconds, held `hold`, 1 -> 0 in `down`, at time q after the start. */
static double plateau(double q, double up, double hold, double down)
{
    if (q <= 0) return 0;
    if (q < up) return smooth3(q / up);
    if (q < up + hold) return 1;
    return 1 - smooth3((q - up - hold) / down);
}

/* A sequence of transitions of a scalar "amount" k (0 standing .. 1 seated /
 * crouched): transition i goes from its start value to `to` between t0 and
 * t0 + dur.  Values at time tm; lead > 0 gives the variable that leads (the
 * pelvis going back before it goes down), and the progress bump (0 at rest, 1
 * mid-transition) for the lean. */
typedef struct {
    double t0, dur, to;
} transition;

static void amount_at(double *k, double *k_lead, double *busy, const transition *tr, int n, double k0, double tm)
{
    double v = k0, vl = k0, bz = 0;
    for (int i = 0; i < n; i++) {
        double q = (tm - tr[i].t0) / tr[i].dur;
        if (q <= 0) break;
        double from = i == 0 ? k0 : tr[i - 1].to;
        v = from + (tr[i].to - from) * smooth5(q);
        vl = from + (tr[i].to - from) * smooth3(q / 0.8);
        bz = bump(q);
    }
    *k = v, *k_lead = vl, *busy = bz;
}

/* Sit down on a chair that is not modelled (family SYN_SIT_DOWN: sit and stay,
 * or sit and stand back up once or twice; SYN_STAND_UP: start seated, stand).
 * Seated: the pelvis is behind the feet by most of a thigh, at about knee
 * height (shin near vertical), the feet stay planted throughout; the trunk
 * leans forward while the weight moves, the hands rest on the thighs. */
static void fam_sit(build *B, int family)
{
    static const char *const stay[] = { "%s sits down%s", "%s sits down on a chair%s", "%s takes a seat%s",
                                        "%s lowers into a chair and stays seated%s", "%s sits on a chair%s",
                                        "%s sits down and remains seated%s" };
    static const char *const back_up[] = { "%s sits down and stands back up%s", "%s sits on a chair and then gets up%s",
                                           "%s takes a seat, then rises again%s", "%s sits down then stands up%s",
                                           "%s sits down briefly and gets back up%s" };
    static const char *const up[] = { "%s stands up from a chair%s", "%s gets up from a seated position%s",
                                      "%s rises from the chair%s", "%s stands up%s",
                                      "%s is sitting and then stands up%s", "%s gets up out of a chair%s" };
    mola_rng *r = B->r;
    const synth_body *b = B->b;
    double back = b->leg_thigh * rnd_range(r, 0.72, 0.88);
    double ysit = b->ankle_y + b->leg_shin * rnd_range(r, 0.9, 1.0) - b->offset[1][1];
    double lean = rnd_range(r, 0.45, 0.65), sit_pitch = rnd_range(r, 0.02, 0.15);
    int mode = family == SYN_STAND_UP ? 2 : rnd_u(r) < 0.5 ? 0 : 1, reps = mode == 1 && rnd_u(r) < 0.35 ? 2 : 1;
    transition tr[4];
    int n = 0;
    double t = mode == 2 ? rnd_range(r, 0.5, 1.5) : rnd_range(r, 0.3, 0.8), k0 = mode == 2 ? 1 : 0;
    for (int i = 0; i < (mode == 1 ? 2 * reps : 1); i++) { /* at most 9.5 s in all */
        double dur = reps == 2 ? rnd_range(r, 0.9, 1.2) : rnd_range(r, 1.0, 1.5);
        tr[n].t0 = t, tr[n].dur = dur, tr[n].to = mode == 2 ? 0 : (i % 2 == 0 ? 1 : 0);
        n++;
        double hold = i % 2 == 0 && mode != 2 ? rnd_range(r, 0.8, 2.2) : rnd_range(r, 0.3, 0.7);
        if (reps == 2 && i % 2 == 0) hold = rnd_range(r, 0.6, 1.1);
        t += dur + hold;
    }
    if (mode == 0) t += rnd_range(r, 0.2, 1.0);
    B->T = frames_for(t);
    stand_all(B);
    double y0 = B->c[0].root[1];
    for (int f = 0; f < B->T; f++) {
        ctl *c = &B->c[f];
        double k, kl, bz;
        amount_at(&k, &kl, &bz, tr, n, k0, f * DT);
        c->root[1] = y0 + (ysit - y0) * k;
        c->root[2] = -back * kl;
        c->pitch = lean * bz + sit_pitch * k + 0.02;
        c->bend = 0.25 * bz + 0.05 * k;
        c->neck = -0.5 * bz;
        for (int s = 0; s < 2; s++) arm_set(c, s, 0.5 * bz + 0.35 * k, 0.1 + 0.9 * k, 0.07 + 0.08 * k);
    }
    if (mode == 0) captions(B, stay, 6, "", NULL);
    else if (mode == 1) captions(B, back_up, 5, reps == 2 ? " twice" : "", NULL);
    else captions(B, up, 6, "", NULL);
}

/* Arm s between the fists-up guard (k 0) and the straight punch forward at
 * shoulder height (k 1); g blends in the guard from hanging arms. */
static void arm_punch(ctl *c, int s, double g, double k)
{
    double a = 0.55 + 0.97 * k, e = 1.95 - 1.9 * k, ab = 0.25 - 0.32 * k;
    arm_set(c, s, a * g, 0.1 + (e - 0.1) * g, 0.07 + (ab - 0.07) * g);
}

/* Punches: the guard up, then n straight punches of one fist (or alternating
 * fists), the trunk twisting into each. */
static void fam_punch(build *B)
{
    static const char *const one[] = { "%s punches with the %s hand%s", "%s punches forward with the %s fist%s",
                                       "%s jabs with the %s arm%s", "%s strikes forward with the %s fist%s",
                                       "%s boxes with the %s hand%s", "%s punches straight ahead with the %s arm%s",
                                       "with the fists raised, %s punches with the %s hand%s" };
    static const char *const both[] = { "%s punches with both hands%s", "%s punches forward with both fists%s",
                                        "%s punches left and right alternately%s", "%s boxes, punching with both arms%s",
                                        "%s throws punches with both fists%s", "%s jabs with both arms in turn%s" };
    mola_rng *r = B->r;
    int mode = rnd_int(r, 3); /* 0 left, 1 right, 2 both alternately */
    int n = mode == 2 ? 2 + rnd_int(r, 3) : 1 + rnd_int(r, 4), first = rnd_u(r) < 0.5 ? 0 : 1;
    double t0 = rnd_range(r, 0.3, 0.6), tg = rnd_range(r, 0.35, 0.5), period = rnd_range(r, 0.5, 0.8);
    double te = rnd_range(r, 0.12, 0.18), tr = rnd_range(r, 0.2, 0.3), t1 = t0 + tg + 0.2;
    double end = t1 + n * period + 0.2;
    B->T = frames_for(end + tg + rnd_range(r, 0.3, 0.8));
    stand_all(B);
    for (int f = 0; f < B->T; f++) {
        ctl *c = &B->c[f];
        double tm = f * DT, g = smooth3((tm - t0) / tg) * (1 - smooth3((tm - end) / tg)), k[2] = { 0, 0 };
        for (int i = 0; i < n; i++) {
            int s = mode == 2 ? (first + i) % 2 : mode;
            double q = tm - (t1 + i * period);
            double v = q < te ? smooth3(q / te) : 1 - smooth3((q - te) / tr);
            if (q > 0 && q < te + tr) k[s] = fmax(k[s], v);
        }
        for (int s = 0; s < 2; s++) arm_punch(c, s, g, k[s]);
        c->twist = 0.4 * (k[1] - k[0]); /* a right punch turns the shoulders to the left */
        c->yaw = 0.08 * (k[1] - k[0]);
        c->neck = -0.1 * g;
        c->pitch = 0.02 + 0.06 * g;
    }
    const char *cnt = n == 1 ? (rnd_u(r) < 0.5 ? " once" : "") : counts[n];
    if (mode == 2) captions(B, both, 6, cnt, NULL);
    else captions(B, one, 7, mode == 0 ? "left" : "right", cnt);
}

/* Arm s between two chest-frame poses (upper arm ua, forearm wa -> ub, wb; x
 * mirrored for the right arm), normalised linear blend by k. */
static void arm_blend(ctl *c, int s, const double ua[3], const double wa[3], const double ub[3], const double wb[3], double k)
{
    double sx = s == 0 ? 1 : -1;
    for (int i = 0; i < 3; i++) {
        double m = i == 0 ? sx : 1;
        c->arm_u[s][i] = m * (ua[i] * (1 - k) + ub[i] * k);
        c->arm_w[s][i] = m * (wa[i] * (1 - k) + wb[i] * k);
    }
    v_unit(c->arm_u[s]);
    v_unit(c->arm_w[s]);
}

/* An overhand throw with hand s: wind-up (the arm back and up, the trunk
 * turned away, the other foot stepping forward), the whip forward with the
 * trunk turning into it, follow-through and recovery. */
static void fam_throw(build *B)
{
    static const char *const tpl[] = { "%s throws a ball with the %s hand%s", "%s throws something forward with the %s arm%s",
                                       "%s makes an overhand throw with the %s hand%s",
                                       "%s winds up and throws with the %s arm%s",
                                       "%s tosses a ball forward with the %s hand%s",
                                       "%s throws an object overhand using the %s arm%s",
                                       "stepping forward, %s throws with the %s hand%s" };
    mola_rng *r = B->r;
    int s = rnd_u(r) < 0.5 ? 0 : 1, o = 1 - s, reps = rnd_u(r) < 0.3 ? 2 : 1;
    double sx = s == 0 ? 1 : -1, step = rnd_range(r, 0.25, 0.4), t0 = rnd_range(r, 0.3, 0.7);
    double tw = rnd_range(r, 0.6, 0.9), tt = rnd_range(r, 0.2, 0.3), tf = rnd_range(r, 0.4, 0.6), trec = rnd_range(r, 0.6, 0.9);
    double period = tw + tt + tf + trec;
    B->T = frames_for(t0 + reps * period + rnd_range(r, 0.3, 0.7));
    stand_all(B);
    /* the other foot steps forward during the first wind-up */
    plant pl[2];
    memset(pl, 0, sizeof pl);
    memcpy(pl[0].toe, B->c[0].toe[o], sizeof pl[0].toe);
    pl[0].yaw = B->c[0].foot_yaw[o];
    pl[1] = pl[0];
    pl[1].toe[2] += step;
    pl[0].t_on = -1e9, pl[0].t_off = t0 + 0.35 * tw, pl[0].lift = 0.07;
    pl[1].t_on = t0 + tw * 0.95, pl[1].t_off = 1e9;
    foot_track(B->c, B->T, o, pl, 2, 0);
    for (int f = 0; f < B->T; f++) {
        ctl *c = &B->c[f];
        double tm = f * DT, u = tm - t0;
        int k = u < 0 ? 0 : (int)(u / period);
        if (k >= reps) k = reps - 1;
        double q = u - k * period;
        /* throwing-arm poses (chest frame, left arm; the right one mirrored) */
        static const double hang_u[3] = { 0.07, -1, 0 }, hang_w[3] = { 0.03, -0.96, 0.26 };
        static const double cock_u[3] = { 0.9, 0.1, -0.35 }, cock_w[3] = { 0.1, 0.9, -0.4 };
        static const double rel_u[3] = { 0.35, 0.5, 0.8 }, rel_w[3] = { 0.1, 0.45, 0.9 };
        static const double fol_u[3] = { -0.1, -0.6, 0.8 }, fol_w[3] = { -0.3, -0.7, 0.6 };
        double tw_, p; /* trunk twist (+ left) and pitch */
        double wind = smooth3(q / tw), whip = smooth3((q - tw) / tt), fol = smooth3((q - tw - tt) / tf);
        double rec = smooth3((q - tw - tt - tf) / trec);
        if (u < 0) wind = whip = fol = rec = 0;
        if (u > reps * period) rec = 1;
        if (whip <= 0) arm_blend(c, s, hang_u, hang_w, cock_u, cock_w, wind);
        else if (fol <= 0) arm_blend(c, s, cock_u, cock_w, rel_u, rel_w, whip);
        else if (rec <= 0) arm_blend(c, s, rel_u, rel_w, fol_u, fol_w, fol);
        else arm_blend(c, s, fol_u, fol_w, hang_u, hang_w, rec);
        tw_ = sx * (0.45 * wind - 0.85 * whip - 0.1 * fol);
        p = -0.1 * wind + 0.4 * whip + 0.05 * fol;
        double r1 = 1 - rec;
        arm_set(c, o, (0.9 * wind - 0.6 * whip) * r1, 0.1 + 0.5 * wind * r1, 0.07 + 0.25 * wind * r1);
        c->twist = tw_ * r1;
        c->pitch = 0.02 + p * r1;
        c->neck = -0.6 * p * r1;
        c->root[2] = step * 0.5 * smooth3((tm - t0 - 0.35 * tw) / (0.65 * tw + tt));
    }
    captions(B, tpl, 7, s == 0 ? "left" : "right", reps == 2 ? " twice" : "");
}

/* Walk, stop (feet together), walk on: parts of locomotion, each starting
 * from the standing pose the previous one ended in. */
static void fam_stop_start(build *B)
{
    static const char *const one[] = { "%s walks forward, stops, and then walks on",
                                       "%s walks, pauses for a moment and keeps walking",
                                       "%s walks forward, stops briefly, then continues walking",
                                       "%s starts walking, stops, and starts walking again",
                                       "%s walks a few steps, halts, then walks again",
                                       "%s walks forward with one pause in between",
                                       "after a few steps, %s stops, then walks forward again" };
    static const char *const two[] = { "%s walks forward and stops twice along the way",
                                       "%s walks, stops, walks, stops and walks again",
                                       "%s walks forward with two pauses",
                                       "%s keeps stopping and starting while walking forward, twice",
                                       "%s walks and pauses two times before walking on" };
    mola_rng *r = B->r;
    int stops = rnd_u(r) < 0.4 ? 2 : 1;
    double v = rnd_range(r, 0.9, 1.35), tw[3], tp[2], total = 0;
    gait g = gait_walk(r, v);
    /* each stop: 1.2 s to come to rest (the closing step), then tp standing;
     * at most 9.8 s in all */
    for (int i = 0; i <= stops; i++) {
        tw[i] = stops == 2 ? rnd_range(r, 1.2, 1.7) : rnd_range(r, 1.5, 2.4);
        if (i < stops) tp[i] = stops == 2 ? rnd_range(r, 0.5, 1.0) : rnd_range(r, 0.7, 1.5);
        total += tw[i] + (i < stops ? 1.2 + tp[i] : 0.3);
    }
    B->T = frames_for(total);
    stand_all(B);
    int f0 = 0;
    for (int i = 0; i <= stops && f0 < B->T - 1; i++) {
        gait gi = g;
        seg sg[2] = { { tw[i], v, 0, 0 }, { 9, 0, 0, 0 } };
        int last = i == stops;
        gi.t_stop = last ? 0 : tw[i] + 0.4;
        int n = last ? B->T - f0 : (int)((tw[i] + 1.2 + tp[i]) * SYNTH_FPS + 0.5);
        if (f0 + n > B->T) n = B->T - f0;
        if (f0 > 0) {
            const ctl *e = &B->c[f0 - 1];
            ctl *c = &B->c[f0];
            c->root[0] = e->root[0], c->root[2] = e->root[2], c->yaw = e->yaw;
        }
        locomotion(B->c + f0, n, B->b, &gi, sg, last ? 1 : 2);
        f0 += n;
    }
    if (stops == 1) captions(B, one, 7, NULL, NULL);
    else captions(B, two, 5, NULL, NULL);
}

/* Crouch: down low on the toes (heels up), the trunk forward, the hands in
 * front of the knees; stay down, or rise (once or twice). */
static void fam_crouch(build *B)
{
    static const char *const stay[] = { "%s crouches down%s", "%s crouches down low and stays there%s",
                                        "%s gets down into a crouch%s", "%s ducks down and stays low%s",
                                        "%s crouches low to the ground%s", "%s squats down on the toes and stays down%s" };
    static const char *const rise[] = { "%s crouches down and stands back up%s", "%s crouches, then rises again%s",
                                        "%s ducks down low and gets back up%s", "%s crouches briefly and stands up%s",
                                        "%s drops into a low crouch and comes back up%s" };
    mola_rng *r = B->r;
    int stay_down = rnd_u(r) < 0.5, reps = !stay_down && rnd_u(r) < 0.3 ? 2 : 1;
    double depth = B->b->height * rnd_range(r, 0.24, 0.29), down = rnd_range(r, 0.8, 1.3);
    double hold = reps == 2 ? rnd_range(r, 0.4, 1.0) : rnd_range(r, 0.8, 2.0), up = rnd_range(r, 0.9, 1.3);
    double t0 = rnd_range(r, 0.3, 0.7);
    double period = down + hold + up + 0.3;
    double lean = rnd_range(r, 0.55, 0.8), heel = rnd_range(r, 20, 35) * DEG;
    B->T = frames_for(stay_down ? t0 + down + hold + rnd_range(r, 0.5, 1.5) : t0 + reps * period + 0.4);
    stand_all(B);
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        double u = t * DT - t0, k = 0;
        if (stay_down) k = u > 0 ? smooth3(u / down) : 0;
        else if (u > 0 && u < reps * period) k = plateau(fmod(u, period), down, hold, up);
        for (int s = 0; s < 2; s++) {
            double sx = s == 0 ? 1 : -1;
            c->toe[s][0] = sx * 0.12;
            c->foot_yaw[s] = sx * 12 * DEG;
            c->foot_pitch[s] = heel * k;
        }
        c->root[1] -= depth * k;
        c->root[2] = -0.08 * k;
        c->pitch = 0.02 + lean * k;
        c->bend = 0.25 * k;
        c->neck = -0.75 * k;
        for (int s = 0; s < 2; s++) arm_set(c, s, 1.0 * k, 0.1 + 0.4 * k, 0.07 + 0.08 * k);
    }
    if (stay_down) captions(B, stay, 6, "", NULL);
    else captions(B, rise, 5, reps == 2 ? " twice" : "", NULL);
}

/* The track of a point that is planted, lifts, travels and lands again:
 * out[t] for frames 0..T-1 from plants pl[0..n) (toe = the point), lift height
 * `lift`; down[t] = 1 while planted. */
static void point_track(double (*out)[3], int *down, int T, const plant *pl, int n, double lift)
{
    for (int t = 0; t < T; t++) {
        double tm = t * DT;
        int i = 0;
        while (i + 1 < n && tm > pl[i].t_off && tm >= pl[i + 1].t_on) i++;
        const plant *a = &pl[i];
        if (tm <= a->t_off || i + 1 >= n) {
            memcpy(out[t], a->toe, sizeof a->toe);
            down[t] = 1;
            continue;
        }
        const plant *b = &pl[i + 1];
        double u = (tm - a->t_off) / (b->t_on - a->t_off), hf = smooth5((u - 0.14) / 0.72);
        for (int k = 0; k < 3; k++) out[t][k] = a->toe[k] + (b->toe[k] - a->toe[k]) * hf;
        out[t][1] += lift * pow(bump(u), 0.6);
        down[t] = 0;
    }
}

/* The pelvis of a crawl frame: the height and the roll (about the world's
 * forward axis, after the pitch) that put each hip joint one thigh length
 * from its knee target kn[s] (a planted knee on the floor, a swinging one
 * lifted), so the leg IK lands the knees on their targets.  Writes the
 * rotation as the ctl's yaw / pitch / roll (R = Ry Rx Rz) and root[1]. */
static void crawl_pelvis(ctl *c, const synth_body *b, double pitch, const double kn[2][3])
{
    double L1 = b->leg_thigh, span = 2 * fabs(b->offset[1][0]), rho = 0, y = c->root[1];
    double mid[3] = { 0, b->offset[1][1], b->offset[1][2] };
    mat3 R = m_rx(pitch);
    for (int it = 0; it < 4; it++) {
        double h[2], d[3];
        for (int s = 0; s < 2; s++) {
            m_apply(d, R, b->offset[1 + s]);
            double dx = kn[s][0] - (c->root[0] + d[0]), dz = kn[s][2] - (c->root[2] + d[2]);
            h[s] = kn[s][1] + sqrt(fmax(0, L1 * L1 - dx * dx - dz * dz));
        }
        rho = asin(fmax(-0.5, fmin(0.5, (h[0] - h[1]) / span)));
        R = m_mul(m_rz(rho), m_rx(pitch));
        m_apply(d, R, mid);
        y = 0.5 * (h[0] + h[1]) - d[1];
    }
    c->root[1] = y;
    c->pitch = asin(fmax(-1, fmin(1, -R.m[5])));
    c->yaw = atan2(R.m[2], R.m[8]);
    c->roll = atan2(R.m[3], R.m[4]);
}

/* Crawling on hands and knees.  The trunk is pitched forward until the
 * shoulders are at the height of a nearly straight arm; the hip joints sit
 * above the knees (crawl_pelvis); knees and wrists are planted by a diagonal
 * gait (left hand with the right knee); each shin lies on the floor behind
 * its knee with the foot pointing back, so the feet go with the knees. */
static void fam_crawl(build *B)
{
    static const char *const fwd[] = { "%s crawls forward on hands and knees%s", "%s crawls forward%s",
                                       "%s is crawling on all fours%s", "%s gets on all fours and crawls ahead%s",
                                       "%s crawls along the floor%s", "on hands and knees, %s crawls forward%s" };
    static const char *const bwd[] = { "%s crawls backwards on hands and knees%s", "%s crawls backward%s",
                                       "%s is crawling backwards on all fours%s", "%s moves backward on hands and knees%s",
                                       "on all fours, %s crawls back%s" };
    mola_rng *r = B->r;
    const synth_body *b = B->b;
    int backwards = rnd_u(r) < 0.35;
    double v = rnd_range(r, 0.22, 0.42) * (backwards ? -0.8 : 1), f = rnd_range(r, 0.7, 0.95), duty = 0.72;
    double t_go = rnd_range(r, 0.3, 0.6), t_end = t_go + rnd_range(r, 3.0, 6.5);
    const double yk = 0.055, yw = 0.045, eps = 3 * DEG, fp = 150 * DEG;
    B->T = frames_for(t_end + 1.4);
    /* the pitch that puts the shoulders at yw + 0.86 arm lengths (reachable as
     * the pelvis bobs and rolls) */
    double arm = v_norm(b->offset[18]) + v_norm(b->offset[20]), lo = 0.8, hi = 1.9, pitch = 1.3, ry = 0;
    double hip_b[2][3], sh_b[2][3]; /* hips and shoulders relative to the pelvis, body frame */
    for (int it = 0; it < 40; it++) {
        ctl c;
        mat3 G[SYNTH_J];
        double p[SYNTH_J][3];
        pitch = 0.5 * (lo + hi);
        ctl_stand(&c, b);
        c.pitch = pitch, c.bend = 0.15, c.planted[0] = c.planted[1] = 0;
        c.root[1] = 1.0;
        pose_solve(b, &c, G, p);
        ry = yk + 0.985 * b->leg_thigh - (p[1][1] - p[0][1]);
        for (int s = 0; s < 2; s++)
            for (int k = 0; k < 3; k++) hip_b[s][k] = p[1 + s][k] - p[0][k], sh_b[s][k] = p[16 + s][k] - p[0][k];
        double shy = ry + sh_b[0][1];
        if (shy > yw + 0.86 * arm) lo = pitch; else hi = pitch;
    }
    /* the pelvis path: straight along +z at v, ramped */
    double pz[SYNTH_MAX_FRAMES + PATH_EXTRA];
    int TX = B->T + PATH_EXTRA;
    pz[0] = 0;
    for (int t = 1; t < TX; t++) {
        double tm = t * DT;
        pz[t] = pz[t - 1] + v * smooth3((tm - t_go) / 0.8) * (1 - smooth3((tm - t_end) / 0.8)) * DT;
    }
    /* limbs 0/1 left/right knee, 2/3 left/right wrist; phases of the diagonal gait */
    static const double phase[4] = { 0.6, 0.1, 0.0, 0.5 };
    double track[4][SYNTH_MAX_FRAMES][3];
    int down[4][SYNTH_MAX_FRAMES];
    for (int L = 0; L < 4; L++) {
        plant pl[MAX_PLANTS];
        int np = 0, s = L % 2;
        const double *anchor = L < 2 ? hip_b[s] : sh_b[s];
        double y = L < 2 ? yk : yw, fwd_off = L < 2 ? 0.0 : 0.04;
        for (int k = 0; k < MAX_PLANTS - 1; k++) {
            double tmid = (k + phase[L]) / f, ton = tmid - duty / (2 * f), toff = tmid + duty / (2 * f);
            if (k > 0 && ton > t_end + 0.4) break;
            int im = (int)fmin(TX - 1, fmax(0, tmid * SYNTH_FPS));
            plant *p = &pl[np++];
            memset(p, 0, sizeof *p);
            p->toe[0] = anchor[0] * 1.1;
            p->toe[1] = y;
            p->toe[2] = (k == 0 ? pz[0] : pz[im]) + anchor[2] + fwd_off;
            p->t_on = k == 0 ? -1e9 : ton;
            p->t_off = toff;
        }
        plant *last = &pl[np - 1], *p = &pl[np++]; /* closing plant where the body comes to rest */
        *p = *last;
        p->toe[2] = pz[TX - 1] + anchor[2] + fwd_off;
        p->t_on = last->t_off + (1 - duty) / f;
        p->t_off = 1e9;
        point_track(track[L], down[L], B->T, pl, np, L < 2 ? 0.04 : 0.07);
    }
    double arm_pole[3] = { 0.3, -1, 0 };
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        double tm = t * DT;
        ctl_stand(c, b);
        c->root[0] = 0, c->root[1] = ry, c->root[2] = pz[t];
        c->bend = 0.15, c->neck = -1.0;
        double kn2[2][3];
        memcpy(kn2[0], track[0][t], sizeof kn2[0]);
        memcpy(kn2[1], track[1][t], sizeof kn2[1]);
        crawl_pelvis(c, b, pitch, kn2);
        (void)tm;
        for (int s = 0; s < 2; s++) {
            double *kn = track[s][t], sx = s == 0 ? 1 : -1;
            double el = eps + 12 * DEG * fmin(1, (kn[1] - yk) / 0.04); /* a swinging shin lifts the foot */
            double ank[3] = { kn[0], kn[1] + b->leg_shin * sin(el), kn[2] - b->leg_shin * cos(el) }, d[3];
            mat3 Gf = m_mul(m_ry(0), m_rx(fp));
            m_apply(d, Gf, b->offset[10 + s]);
            for (int k = 0; k < 3; k++) c->toe[s][k] = ank[k] + d[k];
            c->foot_yaw[s] = 0, c->foot_pitch[s] = fp;
            c->planted[s] = 0; /* no reach clamp: the hips sit above the knees */
            c->hand_ik[s] = 1;
            memcpy(c->wrist[s], track[2 + s][t], sizeof c->wrist[s]);
            c->elbow_pole[s][0] = sx * arm_pole[0], c->elbow_pole[s][1] = arm_pole[1], c->elbow_pole[s][2] = arm_pole[2];
        }
    }
    const char *adv = fabs(v) < 0.28 ? " slowly" : "";
    if (backwards) captions(B, bwd, 5, adv, NULL);
    else captions(B, fwd, 6, adv, NULL);
}

/* Dance: side steps to one side and back (2-4 moves, the first to the named
 * side), the arms swinging up and out on every step, the trunk leaning into
 * the move. */
static void fam_dance(build *B)
{
    static const char *const tpl[] = { "%s dances side to side, starting to the %s",
                                       "%s does a side step dance to the %s and back to the %s",
                                       "%s dances, stepping to the %s then to the %s while swinging the arms",
                                       "%s steps %s and %s in a dance, moving the arms",
                                       "%s dances from side to side, first to the %s",
                                       "moving the arms, %s dances to the %s and then to the %s" };
    mola_rng *r = B->r;
    int left = rnd_u(r) < 0.5, n = 2 + rnd_int(r, 3);
    double tm = rnd_range(r, 0.9, 1.3), d = rnd_range(r, 0.3, 0.5), t0 = rnd_range(r, 0.2, 0.5);
    gait g = gait_walk(r, 1.0);
    g.freq = 1.0 / tm, g.duty = 0.62, g.lift = rnd_range(r, 0.06, 0.09), g.width = 0.13, g.heel = 0, g.bias = 0;
    g.arm_amp = 0, g.sway = 0, g.lean = 0, g.smooth = 0.35, g.t_stop = t0 + n * tm + 0.2;
    seg sg[6];
    sg[0] = (seg){ t0, 0, 0, 0 };
    for (int i = 0; i < n; i++) sg[1 + i] = (seg){ tm, 0, ((i % 2 == 0) == left ? 1 : -1) * d / tm, 0 };
    B->T = frames_for(t0 + n * tm + rnd_range(r, 0.8, 1.3));
    locomotion(B->c, B->T, B->b, &g, sg, n + 1);
    double amp = rnd_range(r, 1.8, 2.4); /* the arms swing up past the horizontal on every step */
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        double u = t * DT - t0, on = smooth3(u / 0.4) * (1 - smooth3((u - n * tm) / 0.5));
        double beat = 0.5 - 0.5 * cos(2 * PI * u / tm);
        int i = (int)floor(u / tm);
        double dir = i < 0 || i >= n ? 0 : ((i % 2 == 0) == left ? 1 : -1);
        for (int s = 0; s < 2; s++) arm_set(c, s, 0.3 * on, 0.1 + 0.6 * on, 0.07 + amp * beat * on);
        c->side = -0.12 * dir * bump(u / tm - i) * on; /* leans into the move (side > 0 bends to the right) */
        c->roll = 0.05 * dir * bump(u / tm - i) * on;
    }
    const char *a = left ? "left" : "right", *o = left ? "right" : "left";
    captions(B, tpl, 6, a, o);
}

/* Spins: one or two whole turns in place, quick steps, the arms out. */
static void fam_spin(build *B)
{
    static const char *const lr[] = { "%s spins around to the %s%s", "%s does a full turn to the %s%s",
                                      "%s twirls around to the %s%s", "%s spins in place to the %s%s",
                                      "%s makes a full spin to the %s%s", "with the arms out, %s spins to the %s%s" };
    static const char *const cw[] = { "%s spins %s%s", "%s twirls %s%s", "%s spins around %s%s",
                                      "%s does a full turn %s%s" };
    mola_rng *r = B->r;
    int left = rnd_u(r) < 0.5, turns = rnd_u(r) < 0.35 ? 2 : 1;
    double dur = turns * rnd_range(r, 1.4, 2.0), ang = (left ? 1 : -1) * 2 * PI * turns;
    gait g = gait_turn(r);
    g.freq = rnd_range(r, 1.7, 2.1), g.duty = 0.58, g.lift = rnd_range(r, 0.09, 0.12), g.smooth = 0.4;
    g.arm_amp = 0;
    seg s[3] = { { 0.3, 0, 0, 0 }, { dur, 0, 0, ang / dur }, { 1.0, 0, 0, 0 } };
    g.t_stop = 0.3 + dur + 0.3;
    B->T = frames_for(0.3 + dur + rnd_range(r, 1.2, 1.8));
    locomotion(B->c, B->T, B->b, &g, s, 3);
    for (int t = 0; t < B->T; t++) {
        ctl *c = &B->c[t];
        double u = t * DT - 0.3, k = smooth3(u / 0.4) * (1 - smooth3((u - dur) / 0.5));
        for (int q = 0; q < 2; q++) arm_set(c, q, 0.2 * k, 0.1 + 0.3 * k, 0.07 + 1.1 * k);
    }
    const char *cnt = turns == 2 ? " twice" : rnd_u(r) < 0.5 ? " once" : "";
    if (rnd_u(r) < 0.4) captions(B, cw, 4, left ? "counterclockwise" : "clockwise", cnt);
    else captions(B, lr, 6, left ? "left" : "right", cnt);
}

/* ---- clips ------------------------------------------------------------ */

void synth_make_family(synth_clip *c, int version, int family, uint64_t seed)
{
    if (!synth_n_families(version)) version = SYNTH_DEFAULT_VERSION;
    mola_rng r;
    mola_rng_seed(&r, seed);
    static _Thread_local build storage; /* ~70 KB: off the stack of worker threads */
    build *B = &storage;
    memset(B, 0, sizeof *B);
    if (family < 0 || family >= synth_n_families(version)) family = SYN_WALK;
    double H = rnd_range(&r, 1.6, 1.9);
    synth_body_make(&c->body, H, mola_rng_next(&r) | 1);
    B->r = &r;
    B->b = &c->body;
    B->v2 = version >= SYNTH_V2;
    stand_all(B);
    switch (family) {
    case SYN_WALK: case SYN_RUN: case SYN_JOG: case SYN_WALK_BACK: fam_walk(B, family); break;
    case SYN_SIDE_STEP: fam_side(B); break;
    case SYN_TURN: fam_turn(B); break;
    case SYN_CIRCLE: fam_circle(B); break;
    case SYN_JUMP: fam_jump(B, 0); break;
    case SYN_JUMP_FORWARD: fam_jump(B, 1); break;
    case SYN_SQUAT: fam_squat(B); break;
    case SYN_WAVE: fam_wave(B); break;
    case SYN_RAISE_ARMS: fam_raise(B); break;
    case SYN_KICK: fam_kick(B); break;
    case SYN_BOW: fam_bow(B); break;
    case SYN_SIT_DOWN: case SYN_STAND_UP: fam_sit(B, family); break;
    case SYN_PUNCH: fam_punch(B); break;
    case SYN_THROW: fam_throw(B); break;
    case SYN_WALK_STOP_START: fam_stop_start(B); break;
    case SYN_CROUCH: fam_crouch(B); break;
    case SYN_CRAWL: fam_crawl(B); break;
    case SYN_DANCE_STEP: fam_dance(B); break;
    case SYN_SPIN: fam_spin(B); break;
    default: fam_composed(B, family); break;
    }
    c->family = family;
    c->T = B->T;
    memcpy(c->captions, B->cap, sizeof c->captions);
    double floor_y = 1e9;
    for (int t = 0; t < c->T; t++) {
        mat3 G[SYNTH_J];
        double p[SYNTH_J][3];
        pose_solve(&c->body, &B->c[t], G, p);
        for (int j = 0; j < SYNTH_J; j++) {
            for (int k = 0; k < 3; k++) c->joints[t][j][k] = (float)p[j][k];
            memcpy(c->rot[t][j], G[j].m, sizeof G[j].m);
            if (p[j][1] < floor_y) floor_y = p[j][1];
        }
    }
    /* floor at y = 0 (HumanML3D's floor: the lowest joint of the clip) */
    for (int t = 0; t < c->T; t++)
        for (int j = 0; j < SYNTH_J; j++) c->joints[t][j][1] = (float)(c->joints[t][j][1] - floor_y);
}

void synth_make_clip(synth_clip *c, int version, uint64_t seed, long index)
{
    if (!synth_n_families(version)) version = SYNTH_DEFAULT_VERSION;
    synth_make_family(c, version, (int)(index % synth_n_families(version)), mix_seed(seed, (uint64_t)index));
}

void synth_example_caption(char *out, int n, int version, int family)
{
    synth_clip *c = malloc(sizeof *c);
    if (n > 0) out[0] = 0;
    if (!c) return;
    synth_make_family(c, version, family, 1);
    snprintf(out, (size_t)(n > 0 ? n : 0), "%s", c->captions[0]);
    free(c);
}

void synth_foot_skate(const float *joints, int T, long *skating, long *pairs)
{
    for (int t = 0; t + 1 < T; t++) {
        int skate = 0;
        for (int f = 10; f <= 11; f++) {
            const float *a = joints + ((size_t)t * SYNTH_J + f) * 3, *b = a + SYNTH_J * 3;
            if (!(a[1] < 0.05f && b[1] < 0.05f)) continue;
            double dx = b[0] - a[0], dz = b[2] - a[2];
            if (sqrt(dx * dx + dz * dz) * SYNTH_FPS > 0.5) skate = 1;
        }
        *skating += skate;
    }
    if (T > 1) *pairs += T - 1;
}

/* ---- captions with tokens ---------------------------------------------- */

/* "caption#word/TAG ...#0.0#0.0" (HumanML3D texts/ line), tags from text.c. */
static void caption_line(char *out, size_t n, const char *caption)
{
    char toks[1024] = "";
    text_token tk[64];
    int nt = text_tokenize(tk, 64, caption);
    if (nt > 64) nt = 64;
    text_format_tokens(toks, sizeof toks, tk, nt);
    snprintf(out, n, "%s#%s#0.0#0.0\n", caption, toks);
}

/* ---- the corpus ------------------------------------------------------- */

#define STAT_SCALE 16777216.0 /* 2^24: statistics are summed in fixed point so
                                 the result does not depend on the thread count */

typedef struct {
    const char *dir;
    long count;
    uint64_t seed;
    int version;
    long next;               /* next clip index (under lock) */
    pthread_mutex_t lock;
    int failed;
    char err[1024];
    /* results, merged under lock (integers: order independent) */
    int64_t sum[MOTION_T2M_FEATS], sumsq[MOTION_T2M_FEATS];
    long rows, per_family[SYN_N_FAMILIES], skate, pairs;
    double hmin, hmax;
} corpus_job;

static int write_raw(const char *path, const void *data, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f) {
        mola_error("%s: cannot write: %s", path, strerror(errno));
        return -1;
    }
    int bad = fwrite(data, 1, n, f) != n;
    bad |= fclose(f) != 0;
    if (bad) {
        mola_error("%s: write failed", path);
        return -1;
    }
    return 0;
}

static int write_npy_raw(const char *path, const float *data, int ndim, const int64_t *shape)
{
    uint8_t *buf = NULL;
    size_t n = 0;
    if (npy_serialize(NPY_F32, data, ndim, shape, &buf, &n)) return -1;
    int rc = write_raw(path, buf, n);
    free(buf);
    return rc;
}

static int corpus_clip(corpus_job *J, long i, synth_clip *c, float *feats, float *proc)
{
    char name[32], path[4200];
    snprintf(name, sizeof name, "%06ld", i);
    synth_make_clip(c, J->version, J->seed, i);
    int T = c->T;
    /* the corpus convention (double precision, sign-continuous yaw): its
     * bytes are pinned by models/training/stage1/corpus.sha256 (doc/data.md) */
    static const motion_features_opts corpus = { 1, 1, NULL };
    if (motion_features(feats, NULL, &c->joints[0][0][0], T, SYNTH_J, &corpus)) return -1;
    /* new_joints as HumanML3D makes them: recover_from_ric of the features */
    recover_from_ric(proc, feats, T - 1, SYNTH_J, MOTION_T2M_FEATS);
    int64_t fs[2] = { T - 1, MOTION_T2M_FEATS }, js[3] = { T - 1, SYNTH_J, 3 };
    snprintf(path, sizeof path, "%s/new_joint_vecs/%s.npy", J->dir, name);
    if (write_npy_raw(path, feats, 2, fs)) return -1;
    snprintf(path, sizeof path, "%s/new_joints/%s.npy", J->dir, name);
    if (write_npy_raw(path, proc, 3, js)) return -1;
    char text[4 * 1400] = "";
    size_t m = 0;
    for (int k = 0; k < SYNTH_CAPTIONS; k++) {
        caption_line(text + m, sizeof text - m, c->captions[k]);
        m += strlen(text + m);
    }
    snprintf(path, sizeof path, "%s/texts/%s.txt", J->dir, name);
    if (write_raw(path, text, m)) return -1;
    /* statistics and foot skating */
    int64_t s[MOTION_T2M_FEATS] = { 0 }, q[MOTION_T2M_FEATS] = { 0 };
    for (int t = 0; t < T - 1; t++)
        for (int k = 0; k < MOTION_T2M_FEATS; k++) {
            double x = feats[(size_t)t * MOTION_T2M_FEATS + k];
            s[k] += llround(x * STAT_SCALE);
            q[k] += llround(x * x * STAT_SCALE);
        }
    long sk = 0, pr = 0;
    synth_foot_skate(&c->joints[0][0][0], T, &sk, &pr);
    pthread_mutex_lock(&J->lock);
    for (int k = 0; k < MOTION_T2M_FEATS; k++) J->sum[k] += s[k], J->sumsq[k] += q[k];
    J->rows += T - 1;
    J->per_family[c->family]++;
    J->skate += sk, J->pairs += pr;
    if (c->body.height < J->hmin) J->hmin = c->body.height;
    if (c->body.height > J->hmax) J->hmax = c->body.height;
    pthread_mutex_unlock(&J->lock);
    return 0;
}

static void *corpus_worker(void *arg)
{
    corpus_job *J = arg;
    synth_clip *c = malloc(sizeof *c);
    float *feats = malloc(sizeof(float) * SYNTH_MAX_FRAMES * MOTION_T2M_FEATS);
    float *proc = malloc(sizeof(float) * SYNTH_MAX_FRAMES * SYNTH_J * 3);
    if (!c || !feats || !proc) {
        pthread_mutex_lock(&J->lock);
        if (!J->failed) snprintf(J->err, sizeof J->err, "out of memory");
        J->failed = 1;
        pthread_mutex_unlock(&J->lock);
    }
    for (;;) {
        pthread_mutex_lock(&J->lock);
        long i = J->failed ? J->count : J->next++;
        pthread_mutex_unlock(&J->lock);
        if (i >= J->count) break;
        if (corpus_clip(J, i, c, feats, proc)) {
            pthread_mutex_lock(&J->lock);
            if (!J->failed) snprintf(J->err, sizeof J->err, "%s", mola_last_error());
            J->failed = 1;
            pthread_mutex_unlock(&J->lock);
            break;
        }
        if (i % 97 == 0) mola_progress("synth", i, J->count);
    }
    free(c);
    free(feats);
    free(proc);
    return NULL;
}

static const char *const corpus_subdirs[] = { "new_joint_vecs", "new_joints", "texts" };
static const char *const corpus_files[] = { "train.txt", "val.txt", "test.txt", "all.txt", "Mean.npy", "Std.npy" };

/* Remove a corpus directory we created (only the names we write). */
static void corpus_remove(const char *dir, long count)
{
    char path[4200];
    static const char *const ext[] = { "npy", "npy", "txt" };
    for (int d = 0; d < 3; d++) {
        for (long i = 0; i < count; i++) {
            snprintf(path, sizeof path, "%s/%s/%06ld.%s", dir, corpus_subdirs[d], i, ext[d]);
            unlink(path);
        }
        snprintf(path, sizeof path, "%s/%s", dir, corpus_subdirs[d]);
        rmdir(path);
    }
    for (int f = 0; f < 6; f++) {
        snprintf(path, sizeof path, "%s/%s", dir, corpus_files[f]);
        unlink(path);
    }
    rmdir(dir);
}

static int write_split(const char *dir, const char *name, const long *idx, long n)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    size_t cap = (size_t)n * 8 + 1;
    char *buf = mola_malloc(cap), *p = buf;
    if (!buf) return -1;
    for (long i = 0; i < n; i++) p += sprintf(p, "%06ld\n", idx[i]);
    int rc = write_raw(path, buf, (size_t)(p - buf));
    free(buf);
    return rc;
}

int synth_corpus(const char *out_dir, long count, uint64_t seed, int version, int threads, synth_summary *sum)
{
    double t0 = mola_now();
    struct stat st;
    if (!synth_n_families(version)) {
        mola_error("family set %d: unknown (v1 or v2)", version);
        return -1;
    }
    if (count < 1 || count > 1000000) {
        mola_error("--count: %ld is outside 1 .. 1000000", count);
        return -1;
    }
    if (stat(out_dir, &st) == 0) {
        if (!S_ISDIR(st.st_mode)) {
            mola_error("%s: exists and is not a directory", out_dir);
            return -1;
        }
        if (rmdir(out_dir) != 0 && errno != ENOENT) { /* only an empty directory may be replaced */
            mola_error("%s: exists and is not empty (choose a new directory)", out_dir);
            return -1;
        }
    }
    char tmp[4200], path[4300];
    if (snprintf(tmp, sizeof tmp, "%s.tmp.%ld", out_dir, (long)getpid()) >= (int)sizeof tmp) {
        mola_error("%s: path too long", out_dir);
        return -1;
    }
    if (mkdir(tmp, 0777) != 0) {
        mola_error("%s: cannot create directory: %s", out_dir, strerror(errno));
        return -1;
    }
    for (int d = 0; d < 3; d++) {
        snprintf(path, sizeof path, "%s/%s", tmp, corpus_subdirs[d]);
        if (mkdir(path, 0777) != 0) {
            mola_error("%s: cannot create directory: %s", path, strerror(errno));
            corpus_remove(tmp, 0);
            return -1;
        }
    }
    corpus_job *J = calloc(1, sizeof *J);
    if (!J) {
        mola_error("out of memory");
        corpus_remove(tmp, 0);
        return -1;
    }
    J->dir = tmp, J->count = count, J->seed = seed, J->version = version, J->hmin = 1e9, J->hmax = 0;
    pthread_mutex_init(&J->lock, NULL);
    if (threads <= 0) threads = 2;
    if (threads > 64) threads = 64;
    pthread_t th[64];
    int started = 0;
    for (int k = 0; k < threads; k++)
        if (pthread_create(&th[k], NULL, corpus_worker, J) == 0) started++;
        else break;
    if (started == 0) corpus_worker(J);
    for (int k = 0; k < started; k++) pthread_join(th[k], NULL);
    mola_progress_end();
    int rc = -1;
    long *idx = NULL;
    if (J->failed) {
        mola_error("%s", J->err);
        goto done;
    }
    /* Mean / Std as HumanML3D's notebook: per feature, then std averaged within groups */
    float mean[MOTION_T2M_FEATS], stdv[MOTION_T2M_FEATS];
    double sd[MOTION_T2M_FEATS];
    for (int k = 0; k < MOTION_T2M_FEATS; k++) {
        double m = J->sum[k] / STAT_SCALE / J->rows, e2 = J->sumsq[k] / STAT_SCALE / J->rows;
        mean[k] = (float)m;
        sd[k] = sqrt(fmax(0, e2 - m * m));
    }
    static const int groups[8] = { 0, 1, 3, 4, 67, 193, 259, 263 };
    for (int g = 0; g < 7; g++) {
        double a = 0;
        for (int k = groups[g]; k < groups[g + 1]; k++) a += sd[k];
        a /= groups[g + 1] - groups[g];
        if (!(a > 1e-8)) a = 1e-8; /* a constant group: keep normalisation finite */
        for (int k = groups[g]; k < groups[g + 1]; k++) stdv[k] = (float)a;
    }
    int64_t shp[1] = { MOTION_T2M_FEATS };
    snprintf(path, sizeof path, "%s/Mean.npy", tmp);
    if (write_npy_raw(path, mean, 1, shp)) goto done;
    snprintf(path, sizeof path, "%s/Std.npy", tmp);
    if (write_npy_raw(path, stdv, 1, shp)) goto done;
    /* splits: seeded Fisher-Yates, then 80 / 5 / 15 (all.txt in index order) */
    idx = mola_malloc(sizeof(long) * (size_t)count);
    if (!idx) goto done;
    for (long i = 0; i < count; i++) idx[i] = i;
    if (write_split(tmp, "all.txt", idx, count)) goto done;
    mola_rng r;
    mola_rng_seed(&r, mix_seed(seed, 0xA11u));
    for (long i = count - 1; i > 0; i--) {
        long j = (long)(mola_rng_next(&r) % (uint64_t)(i + 1)), t = idx[i];
        idx[i] = idx[j], idx[j] = t;
    }
    long ntr = count * 80 / 100, nva = count * 5 / 100;
    if (count >= 3 && nva == 0) nva = 1;
    if (count >= 3 && ntr + nva >= count) ntr = count - nva - 1;
    if (write_split(tmp, "train.txt", idx, ntr) || write_split(tmp, "val.txt", idx + ntr, nva) ||
        write_split(tmp, "test.txt", idx + ntr + nva, count - ntr - nva))
        goto done;
    if (rename(tmp, out_dir) != 0) {
        mola_error("%s: cannot move the corpus into place: %s", out_dir, strerror(errno));
        goto done;
    }
    rc = 0;
    if (sum) {
        memset(sum, 0, sizeof *sum);
        sum->clips = count, sum->rows = J->rows;
        sum->version = version, sum->n_families = synth_n_families(version);
        memcpy(sum->per_family, J->per_family, sizeof sum->per_family);
        sum->skate_pairs = J->pairs, sum->skate_frames = J->skate;
        sum->min_height = J->hmin, sum->max_height = J->hmax;
        sum->threads = started ? started : 1;
        sum->seconds = mola_now() - t0;
    }
done:
    if (rc) corpus_remove(tmp, count);
    free(idx);
    pthread_mutex_destroy(&J->lock);
    free(J);
    return rc;
}

/* ---- BVH -------------------------------------------------------------- */

static const char *const smpl_names[SYNTH_J] = {
    "Pelvis", "L_Hip", "R_Hip", "Spine1", "L_Knee", "R_Knee", "Spine2", "L_Ankle", "R_Ankle", "Spine3", "L_Foot",
    "R_Foot", "Neck", "L_Collar", "R_Collar", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist",
    "R_Wrist",
};

static void bvh_joint(FILE *f, const synth_clip *c, int j, int depth, int *order, int *n)
{
    char ind[64];
    int d = depth < 30 ? depth : 30;
    memset(ind, '\t', (size_t)d);
    ind[d] = 0;
    const double *o = c->body.offset[j];
    fprintf(f, "%s%s %s\n%s{\n", ind, j == 0 ? "ROOT" : "JOINT", smpl_names[j], ind);
    fprintf(f, "%s\tOFFSET %.6f %.6f %.6f\n", ind, o[0] * 100, o[1] * 100, o[2] * 100);
    if (j == 0) fprintf(f, "%s\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n", ind);
    else fprintf(f, "%s\tCHANNELS 3 Zrotation Xrotation Yrotation\n", ind);
    order[(*n)++] = j;
    int kids = 0;
    for (int k = 1; k < SYNTH_J; k++)
        if (synth_parent[k] == j) bvh_joint(f, c, k, depth + 1, order, n), kids++;
    if (!kids) fprintf(f, "%s\tEnd Site\n%s\t{\n%s\t\tOFFSET 0.000000 0.000000 5.000000\n%s\t}\n", ind, ind, ind, ind);
    fprintf(f, "%s}\n", ind);
}

/* Euler angles (degrees) of M = Rz(z) Rx(x) Ry(y). */
static void euler_zxy(double out[3], const double *m)
{
    double sx = fmax(-1, fmin(1, m[7]));
    double x = asin(sx), y, z;
    if (fabs(sx) < 0.9999999) {
        y = atan2(-m[6], m[8]);
        z = atan2(-m[1], m[4]);
    } else { /* gimbal lock: put everything in z */
        y = 0;
        z = atan2(m[3], m[0]);
    }
    out[0] = z / DEG, out[1] = x / DEG, out[2] = y / DEG;
}

int synth_write_bvh(const char *path, const synth_clip *c)
{
    mola_out o;
    if (mola_out_open(&o, path)) return -1;
    FILE *f = o.fp;
    int order[SYNTH_J], n = 0;
    fprintf(f, "HIERARCHY\n");
    bvh_joint(f, c, 0, 0, order, &n);
    fprintf(f, "MOTION\nFrames: %d\nFrame Time: %.6f\n", c->T, 1.0 / SYNTH_FPS);
    float floor_shift = 0; /* joints are floored; the rotations are not affected */
    for (int t = 0; t < c->T; t++) {
        for (int i = 0; i < n; i++) {
            int j = order[i];
            mat3 G, P, L;
            memcpy(G.m, c->rot[t][j], sizeof G.m);
            if (j == 0) {
                L = G;
                fprintf(f, "%.6f %.6f %.6f ", c->joints[t][0][0] * 100.0, (c->joints[t][0][1] + floor_shift) * 100.0,
                        c->joints[t][0][2] * 100.0);
            } else {
                memcpy(P.m, c->rot[t][synth_parent[j]], sizeof P.m);
                L = m_mul(m_t(P), G);
            }
            double e[3];
            euler_zxy(e, L.m);
            fprintf(f, "%.6f %.6f %.6f%s", e[0], e[1], e[2], i + 1 < n ? " " : "\n");
        }
    }
    if (ferror(f)) {
        mola_out_abort(&o);
        mola_error("%s: write failed", path);
        return -1;
    }
    return mola_out_commit(&o);
}
