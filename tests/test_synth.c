/* test_synth.c — the procedural corpus (ref/data/synth.h): determinism, clip
 * lengths, statures, rigid bones, foot skating, captions that match the
 * motion they name (the direction words and the counts included), words the
 * text lexicon knows, finite statistics, features -> recover_from_ric
 * reproducing the synthesized joints, and the v1 family set unchanged. */
#include <ctype.h>
#include <dirent.h>
#include <unistd.h>

#include "testutil.h"
#include "infer/motion.h"
#include "eval/motion_stats.h"
#include "data/synth.h"
#include "text/text.h"

#define NSEED 6 /* clips per family in the sweeps */
#define V2 SYNTH_V2

static synth_clip *new_clip(void)
{
    synth_clip *c = malloc(sizeof *c);
    assert_non_null(c);
    return c;
}

/* Root (pelvis) horizontal displacement from frame 0 to T-1. */
static double root_dist(const synth_clip *c)
{
    double dx = c->joints[c->T - 1][0][0] - c->joints[0][0][0], dz = c->joints[c->T - 1][0][2] - c->joints[0][0][2];
    return sqrt(dx * dx + dz * dz);
}

/* Heading of frame t from the hips (HumanML3D: forward = cross(y, r_hip - l_hip)), radians, 0 = +z. */
static double heading(const synth_clip *c, int t)
{
    double ax = c->joints[t][2][0] - c->joints[t][1][0], az = c->joints[t][2][2] - c->joints[t][1][2];
    /* cross((0,1,0), (ax,0,az)) = (az, 0, -ax) */
    return atan2(az, -ax);
}

/* Unwrapped heading change over the clip. */
static double turned(const synth_clip *c)
{
    double tot = 0, prev = heading(c, 0);
    for (int t = 1; t < c->T; t++) {
        double h = heading(c, t), d = h - prev;
        while (d > M_PI) d -= 2 * M_PI;
        while (d < -M_PI) d += 2 * M_PI;
        tot += d;
        prev = h;
    }
    return tot;
}

static int has(const char *s, const char *w) { return strstr(s, w) != NULL; }

/* +1 when the caption names the left (or counterclockwise), -1 the right (or
 * clockwise), 0 neither; the first named side when both are ("to the left
 * and then to the right"). */
static int side_of(const char *s)
{
    const char *l = strstr(s, "left"), *r = strstr(s, "right"), *ccw = strstr(s, "counterclockwise");
    const char *cw = strstr(s, " clockwise");
    if (ccw && !l) l = ccw;
    if (cw && !r) r = cw;
    if (l && r) return l < r ? 1 : -1;
    return l ? 1 : r ? -1 : 0;
}

/* The count a caption asks for: once 1, twice 2, three / four times, "two" /
 * "three" (e.g. "two pauses"); def when it names none. */
static int count_of(const char *s, int def)
{
    if (has(s, "once")) return 1;
    if (has(s, "twice") || has(s, "two ")) return 2;
    if (has(s, "three")) return 3;
    if (has(s, "four")) return 4;
    return def;
}

static void test_lengths_heights_bones(void **state)
{
    (void)state;
    synth_clip *c = new_clip();
    for (int f = 0; f < SYN_N_FAMILIES; f++)
        for (int s = 0; s < NSEED; s++) {
            synth_make_family(c, V2, f, 1000 + s * 31 + f);
            if (c->T - 1 < SYNTH_MIN_ROWS || c->T - 1 > SYNTH_MAX_ROWS)
                fail_msg("%s: %d rows", synth_family_name(f), c->T - 1);
            assert_true(c->body.height >= 1.6 && c->body.height <= 1.9);
            /* standing at frame 0 (stand_up and crawl start seated / on all fours: at
             * the last frame for stand_up): head joint at 0.88-0.93 of the stature
             * (the top of the head is 0.09 H above it), and the lowest joint on the floor */
            int t_up = f == SYN_STAND_UP ? c->T - 1 : 0;
            double hy = c->joints[t_up][15][1], lo = 1e9;
            if (f == SYN_CRAWL) hy = 0.9 * c->body.height; /* checked in test_v2_families */
            if (!(hy > 0.86 * c->body.height && hy < 0.93 * c->body.height))
                fail_msg("%s: head joint %.3f m for stature %.3f", synth_family_name(f), hy, c->body.height);
            for (int t = 0; t < c->T; t++)
                for (int j = 0; j < SYNTH_J; j++) {
                    assert_true(isfinite(c->joints[t][j][0]) && isfinite(c->joints[t][j][1]));
                    if (c->joints[t][j][1] < lo) lo = c->joints[t][j][1];
                }
            assert_true(fabs(lo) < 1e-6);
            /* rigid bones: every bone keeps its rest length in every frame */
            for (int t = 0; t < c->T; t++)
                for (int j = 1; j < SYNTH_J; j++) {
                    int p = synth_parent[j];
                    double d[3], L = 0, L0 = 0;
                    for (int k = 0; k < 3; k++) {
                        d[k] = c->joints[t][j][k] - c->joints[t][p][k];
                        L += d[k] * d[k];
                        L0 += c->body.offset[j][k] * c->body.offset[j][k];
                    }
                    if (fabs(sqrt(L) - sqrt(L0)) > 1e-4)
                        fail_msg("%s frame %d bone %d: %.5f vs %.5f", synth_family_name(f), t, j, sqrt(L), sqrt(L0));
                }
        }
    free(c);
}

static void test_foot_skate(void **state)
{
    (void)state;
    synth_clip *c = new_clip();
    long sk = 0, pairs = 0;
    for (int f = 0; f < SYN_N_FAMILIES; f++)
        for (int s = 0; s < NSEED; s++) {
            long a = 0, b = 0;
            synth_make_family(c, V2, f, 77 + s * 13 + f);
            synth_foot_skate(&c->joints[0][0][0], c->T, &a, &b);
            sk += a, pairs += b;
            if (a > 0.12 * b) fail_msg("%s seed %d: skating %ld of %ld", synth_family_name(f), s, a, b);
        }
    double ratio = (double)sk / pairs;
    print_message("foot skate ratio %.4f (%ld of %ld frame pairs)\n", ratio, sk, pairs);
    assert_true(ratio < 0.05);
    /* the metric sees a sliding foot: drag a standing clip's feet at 1 m/s */
    synth_make_family(c, V2, SYN_BOW, 5);
    for (int t = 0; t < c->T; t++)
        for (int j = 0; j < SYNTH_J; j++) c->joints[t][j][2] += (float)(t * 0.05);
    sk = pairs = 0;
    synth_foot_skate(&c->joints[0][0][0], c->T, &sk, &pairs);
    assert_int_equal(sk, pairs);
    free(c);
}

/* Each family's captions name it, and left / right / speed words match the motion. */
static void test_captions_match_motion(void **state)
{
    (void)state;
    synth_clip *c = new_clip();
    double speed[SYN_N_FAMILIES] = { 0 };
    for (int f = 0; f < SYN_N_FAMILIES; f++)
        for (int s = 0; s < NSEED; s++) {
            synth_make_family(c, V2, f, 555 + 7 * s + f);
            speed[f] += root_dist(c) / ((c->T - 1) / 20.0) / NSEED;
            for (int k = 0; k < SYNTH_CAPTIONS; k++) {
                const char *t = c->captions[k];
                int ok = 0;
                switch (f) {
                case SYN_WALK: ok = has(t, "walk") || has(t, "steps forward") || has(t, "stroll") || has(t, "forward on foot") || has(t, "moves forward"); break;
                case SYN_RUN: ok = has(t, "run") || has(t, "sprint") || has(t, "dash") || has(t, "race"); break;
                case SYN_JOG: ok = has(t, "jog") || has(t, "slow pace"); break;
                case SYN_WALK_BACK: ok = has(t, "backward") || has(t, "walks back"); break;
                case SYN_SIDE_STEP: ok = has(t, "side"); break;
                case SYN_TURN: ok = has(t, "turn") || has(t, "rotate") || has(t, "pivot"); break;
                case SYN_CIRCLE: ok = has(t, "circle") || has(t, "circular") || has(t, "loop"); break;
                case SYN_JUMP: ok = has(t, "jump") || has(t, "hop"); break;
                case SYN_JUMP_FORWARD: ok = (has(t, "jump") || has(t, "leap") || has(t, "hop")) && (has(t, "forward") || has(t, "ahead")); break;
                case SYN_SQUAT: ok = has(t, "squat"); break;
                case SYN_WAVE: ok = has(t, "wave"); break;
                case SYN_RAISE_ARMS: ok = has(t, "arms") || has(t, "hands"); break;
                case SYN_KICK: ok = has(t, "kick"); break;
                case SYN_BOW: ok = has(t, "bow") || has(t, "bends forward"); break;
                case SYN_WALK_TURN: ok = (has(t, "walk") || has(t, "steps forward")) && has(t, "turn"); break;
                case SYN_WALK_TURN_BACK: ok = (has(t, "walk") || has(t, "goes forward")) && (has(t, "turns around") || has(t, "comes back") || has(t, "returns") || has(t, "walks back")); break;
                case SYN_WALK_STOP_WAVE: ok = has(t, "walk") && has(t, "wave"); break;
                case SYN_SIT_DOWN: ok = has(t, "sit") || has(t, "seat"); break;
                case SYN_STAND_UP: ok = has(t, "stand") || has(t, "rises") || has(t, "gets up"); break;
                case SYN_PUNCH: ok = has(t, "punch") || has(t, "jab") || has(t, "strikes") || has(t, "boxes"); break;
                case SYN_THROW: ok = has(t, "throw") || has(t, "toss"); break;
                case SYN_WALK_STOP_START: ok = has(t, "walk") && (has(t, "stop") || has(t, "pause") || has(t, "halt")); break;
                case SYN_CROUCH: ok = has(t, "crouch") || has(t, "duck") || has(t, "squats down on the toes"); break;
                case SYN_CRAWL: ok = has(t, "crawl") || has(t, "hands and knees"); break;
                case SYN_DANCE_STEP: ok = has(t, "danc"); break;
                case SYN_SPIN: ok = has(t, "spin") || has(t, "twirl") || has(t, "full turn"); break;
                }
                if (!ok) fail_msg("%s: caption '%s'", synth_family_name(f), t);
                /* tokens: the caption line parses */
                text_token tk[64];
                assert_true(text_tokenize(tk, 64, t) >= 2); /* "someone squats" */
            }
            const char *c0 = c->captions[0];
            if (f == SYN_TURN || f == SYN_WALK_TURN) {
                double a = turned(c);
                int side = side_of(c0);
                assert_true(side != 0);
                if (!(side > 0 ? a > 1.2 : a < -1.2)) fail_msg("%s '%s': turned %.2f rad", synth_family_name(f), c0, a);
            }
            if (f == SYN_WALK_TURN_BACK) {
                assert_true(fabs(fabs(turned(c)) - M_PI) < 0.5);
                for (int k = 0; k < SYNTH_CAPTIONS; k++) /* a named side is the way it turns */
                    if (side_of(c->captions[k]) * turned(c) < 0) fail_msg("walk_turn_back '%s'", c->captions[k]);
            }
            if (f == SYN_CIRCLE) { /* a whole circle, in the named sense */
                double a = turned(c);
                assert_true(fabs(a) > 2 * M_PI * 0.97);
                if (has(c0, "counterclockwise") || has(c0, "left")) assert_true(a > 0);
                else if (has(c0, "clockwise") || has(c0, "right")) assert_true(a < 0);
            }
            if (f == SYN_WAVE || f == SYN_WALK_STOP_WAVE) { /* the raised wrist is the named hand */
                double yl = 0, yr = 0;
                for (int t = 0; t < c->T; t++) {
                    if (c->joints[t][20][1] > yl) yl = c->joints[t][20][1];
                    if (c->joints[t][21][1] > yr) yr = c->joints[t][21][1];
                }
                if (!(side_of(c0) > 0 ? yl > yr + 0.3 : yr > yl + 0.3) || !(fmax(yl, yr) > c->joints[0][15][1]))
                    fail_msg("%s '%s': wrists up to %.2f / %.2f m, head %.2f m", synth_family_name(f), c0, yl, yr,
                             c->joints[0][15][1]);
            }
            if (f == SYN_KICK) { /* the kicking foot rises, the other stays down */
                double yl = 0, yr = 0;
                for (int t = 0; t < c->T; t++) {
                    if (c->joints[t][10][1] > yl) yl = c->joints[t][10][1];
                    if (c->joints[t][11][1] > yr) yr = c->joints[t][11][1];
                }
                assert_true(has(c0, "left") ? yl > 0.3 && yr < 0.05 : yr > 0.3 && yl < 0.05);
            }
            if (f == SYN_SIDE_STEP) { /* left = +x in the body frame of frame 0 */
                double dx = c->joints[c->T - 1][0][0] - c->joints[0][0][0];
                assert_true(has(c0, "left") ? dx > 0.5 : dx < -0.5);
            }
            if (f == SYN_WALK_BACK) assert_true(c->joints[c->T - 1][0][2] < c->joints[0][0][2] - 1.0);
            if (f == SYN_SQUAT) {
                double lo = 9;
                for (int t = 0; t < c->T; t++) lo = fmin(lo, c->joints[t][0][1]);
                assert_true(lo < c->joints[0][0][1] - 0.2);
            }
        }
    print_message("mean pelvis speed: walk %.2f jog %.2f run %.2f jump_forward %.2f jump %.2f m/s\n", speed[SYN_WALK],
                  speed[SYN_JOG], speed[SYN_RUN], speed[SYN_JUMP_FORWARD], speed[SYN_JUMP]);
    assert_true(speed[SYN_WALK] > 0.6 && speed[SYN_WALK] < 1.7);
    assert_true(speed[SYN_JOG] > speed[SYN_WALK] + 0.4);
    assert_true(speed[SYN_RUN] > speed[SYN_JOG] + 0.4);
    assert_true(speed[SYN_JUMP] < 0.05 && speed[SYN_JUMP_FORWARD] > 0.15);
    free(c);
}

/* ---- the v2 families do what their captions say ------------------------ */

static motion_stats stats_of(const synth_clip *c)
{
    motion_stats s;
    assert_int_equal(motion_describe(&s, &c->joints[0][0][0], c->T, SYNTH_J, 20.0), 0);
    return s;
}

/* Rising edges of x[t] > hi after having been below lo (hysteresis): the
 * number of separate episodes above hi. */
static int episodes(const double *x, int T, double lo, double hi)
{
    int n = 0, below = 1;
    for (int t = 0; t < T; t++) {
        if (below && x[t] > hi) n++, below = 0;
        else if (x[t] < lo) below = 1;
    }
    return n;
}

/* Forward reach of wrist w: its +z distance in front of the pelvis (the
 * clips face +z at frame 0 and the v2 in-place families do not turn). */
static void reach(double *out, const synth_clip *c, int w)
{
    for (int t = 0; t < c->T; t++) out[t] = c->joints[t][w][2] - c->joints[t][0][2];
}

/* Horizontal pelvis speed (m/s), central differences. */
static void pelvis_speed(double *out, const synth_clip *c)
{
    for (int t = 0; t < c->T; t++) {
        int a = t > 0 ? t - 1 : 0, b = t + 1 < c->T ? t + 1 : t;
        double dx = c->joints[b][0][0] - c->joints[a][0][0], dz = c->joints[b][0][2] - c->joints[a][0][2];
        out[t] = sqrt(dx * dx + dz * dz) * 20.0 / (b - a);
    }
}

static void check_sit(const synth_clip *c, const char *cap, int f)
{
    double y[SYNTH_MAX_FRAMES], y0 = c->joints[0][0][1], y1 = c->joints[c->T - 1][0][1], lo = 9;
    for (int t = 0; t < c->T; t++) y[t] = c->joints[t][0][1], lo = fmin(lo, y[t]);
    if (f == SYN_STAND_UP) { /* seated first, standing at the end */
        if (!(y0 < y1 - 0.3)) fail_msg("stand_up '%s': pelvis %.2f -> %.2f m", cap, y0, y1);
        return;
    }
    int back_up = has(cap, "stand") || has(cap, "get") || has(cap, "rise");
    motion_stats s = stats_of(c);
    if (!(s.drop_m > 0.3)) fail_msg("sit_down '%s': pelvis drop %.2f m", cap, s.drop_m);
    if (back_up ? fabs(y1 - y0) > 0.05 : y1 > y0 - 0.3) fail_msg("sit_down '%s': pelvis %.2f -> %.2f m", cap, y0, y1);
    /* seated below the middle of standing and sitting: how many times */
    int n = episodes(y, c->T, 0, 0), downs = 0, below = 0;
    (void)n;
    for (int t = 0; t < c->T; t++) {
        double mid = 0.5 * (y0 + lo);
        if (!below && y[t] < mid - 0.05) downs++, below = 1;
        else if (y[t] > mid + 0.05) below = 0;
    }
    if (downs != (back_up ? count_of(cap, 1) : 1)) fail_msg("sit_down '%s': sat %d times", cap, downs);
    /* the feet stay where they were */
    for (int k = 10; k <= 11; k++)
        for (int t = 0; t < c->T; t++)
            assert_true(fabs(c->joints[t][k][2] - c->joints[0][k][2]) < 1e-4 && c->joints[t][k][1] < 0.05);
}

static void check_punch(const synth_clip *c, const char *cap)
{
    double rl[SYNTH_MAX_FRAMES], rr[SYNTH_MAX_FRAMES], ml = -9, mr = -9;
    reach(rl, c, 20), reach(rr, c, 21);
    for (int t = 0; t < c->T; t++) ml = fmax(ml, rl[t]), mr = fmax(mr, rr[t]);
    /* the guard holds the fists about 0.21 H in front of the pelvis, a punch reaches 0.36 H */
    const double H = c->body.height;
    int nl = episodes(rl, c->T, 0.25 * H, 0.29 * H), nr = episodes(rr, c->T, 0.25 * H, 0.29 * H), side = side_of(cap);
    int both = has(cap, "both") || (has(cap, "left") && has(cap, "right"));
    if (both) {
        if (!(nl >= 1 && nr >= 1 && nl + nr == count_of(cap, nl + nr))) fail_msg("punch '%s': %d + %d punches", cap, nl, nr);
    } else {
        int n = side > 0 ? nl : nr, other = side > 0 ? nr : nl;
        if (n != count_of(cap, 1) || other != 0)
            fail_msg("punch '%s': %d punches of the named fist, %d of the other (reach %.2f / %.2f m)", cap, n, other, ml, mr);
    }
}

static void check_throw(const synth_clip *c, const char *cap)
{
    int w = side_of(cap) > 0 ? 20 : 21, o = 41 - w;
    double up[SYNTH_MAX_FRAMES], vmax[2] = { 0, 0 };
    for (int t = 0; t < c->T; t++) {
        up[t] = c->joints[t][w][1] - c->joints[t][15][1];
        for (int k = 0; k < 2 && t > 0; k++) {
            int j = k ? o : w;
            double d = 0;
            for (int q = 0; q < 3; q++) d += pow(c->joints[t][j][q] - c->joints[t - 1][j][q], 2);
            vmax[k] = fmax(vmax[k], sqrt(d) * 20);
        }
    }
    int n = episodes(up, c->T, -0.1, 0.0);
    if (n != count_of(cap, 1) || !(vmax[0] > 2 * vmax[1] && vmax[0] > 4))
        fail_msg("throw '%s': the hand above the head %d times; wrist speeds %.1f / %.1f m/s", cap, n, vmax[0], vmax[1]);
    motion_stats s = stats_of(c);
    assert_true(s.forward_m > 0.05 && fabs(s.turn_deg) < 20); /* the step forward */
}

static void check_stop_start(const synth_clip *c, const char *cap)
{
    double v[SYNTH_MAX_FRAMES], still[SYNTH_MAX_FRAMES];
    pelvis_speed(v, c);
    /* still: the speed stays below 0.05 m/s for 0.4 s around the frame */
    for (int t = 0; t < c->T; t++) {
        double m = 0;
        for (int q = t - 4; q <= t + 4; q++) m = fmax(m, v[q < 0 ? 0 : q >= c->T ? c->T - 1 : q]);
        still[t] = m < 0.05 ? 1 : 0;
    }
    int stops = episodes(still, c->T, 0.5, 0.5);
    if (still[0] > 0.5) stops--; /* standing at the start is not a stop */
    motion_stats s = stats_of(c);
    /* the stops asked for: a count word, else the stops named ("stops, walks, stops") */
    int named = 0;
    for (const char *p = cap; (p = strpbrk(p, "sph")) != NULL; p++)
        named += !strncmp(p, "stop", 4) || !strncmp(p, "pause", 5) || !strncmp(p, "halt", 4);
    if (stops != count_of(cap, named) || !(s.forward_m > 1.5) || v[c->T - 1] < 0.3)
        fail_msg("walk_stop_start '%s': %d stops, %.2f m forward, end speed %.2f", cap, stops, s.forward_m, v[c->T - 1]);
}

static void check_crouch(const synth_clip *c, const char *cap)
{
    double y[SYNTH_MAX_FRAMES], y0 = c->joints[0][0][1], y1 = c->joints[c->T - 1][0][1], lo = 9;
    for (int t = 0; t < c->T; t++) y[t] = c->joints[t][0][1], lo = fmin(lo, y[t]);
    int rise = has(cap, "up") || has(cap, "rise");
    if (!(y0 - lo > 0.38)) fail_msg("crouch '%s': down %.2f m", cap, y0 - lo);
    if (rise ? fabs(y1 - y0) > 0.03 : y1 > y0 - 0.35) fail_msg("crouch '%s': pelvis %.2f -> %.2f m", cap, y0, y1);
    int n = episodes(y, c->T, 0, 0);
    (void)n;
    for (int t = 0; t < c->T; t++) y[t] = -y[t];
    if (episodes(y, c->T, -(y0 - 0.1), -(lo + 0.1)) != (rise ? count_of(cap, 1) : 1)) fail_msg("crouch '%s': count", cap);
}

static void check_crawl(const synth_clip *c, const char *cap)
{
    const double H = c->body.height;
    double wmin = 9, kmax = 0, hmax = 0, pmax = 0;
    for (int t = 0; t < c->T; t++) {
        wmin = fmin(wmin, fmin(c->joints[t][20][1], c->joints[t][21][1]));
        kmax = fmax(kmax, fmax(c->joints[t][4][1], c->joints[t][5][1]));
        hmax = fmax(hmax, c->joints[t][15][1]);
        pmax = fmax(pmax, c->joints[t][0][1]);
    }
    motion_stats s = stats_of(c);
    int back = has(cap, "back");
    if (!(pmax < 0.35 * H && hmax < 0.45 * H && wmin < 0.03 && kmax < 0.1) || (back ? s.forward_m > -0.4 : s.forward_m < 0.5))
        fail_msg("crawl '%s': pelvis up to %.2f, head %.2f, wrists down to %.3f, knees up to %.3f m; forward %.2f m", cap,
                 pmax, hmax, wmin, kmax, s.forward_m);
    /* hands and knees are planted: on the floor they do not slide */
    static const int pts[4] = { 4, 5, 20, 21 };
    for (int i = 0; i < 4; i++)
        for (int t = 0; t + 1 < c->T; t++) {
            const float *a = c->joints[t][pts[i]], *b = c->joints[t + 1][pts[i]];
            if (a[1] < 0.02 && b[1] < 0.02 && hypot(b[0] - a[0], b[2] - a[2]) * 20 > 0.1)
                fail_msg("crawl: joint %d slides at frame %d", pts[i], t);
        }
}

static void check_dance(const synth_clip *c, const char *cap)
{
    /* the first lateral excursion of the pelvis is to the named side (left = +x) */
    int first = 0;
    for (int t = 0; t < c->T && !first; t++) {
        double dx = c->joints[t][0][0] - c->joints[0][0][0];
        if (fabs(dx) > 0.12) first = dx > 0 ? 1 : -1;
    }
    double wl = -9, wr = -9;
    for (int t = 0; t < c->T; t++) wl = fmax(wl, c->joints[t][20][1] - c->joints[t][16][1]), wr = fmax(wr, c->joints[t][21][1] - c->joints[t][17][1]);
    motion_stats s = stats_of(c);
    if (first != side_of(cap) || !(wl > 0 && wr > 0) || fabs(s.turn_deg) > 20)
        fail_msg("dance_step '%s': first move %d, wrists up to %.2f / %.2f m over the shoulders, turn %.0f", cap, first, wl, wr,
                 s.turn_deg);
}

static void check_spin(const synth_clip *c, const char *cap)
{
    double a = turned(c), want = side_of(cap) * 2 * M_PI * count_of(cap, 1);
    motion_stats s = stats_of(c);
    if (!(fabs(a - want) < 0.12 * fabs(want)) || s.travel_m > 0.3)
        fail_msg("spin '%s': turned %.0f deg, travelled %.2f m", cap, a * 180 / M_PI, s.travel_m);
}

static void test_v2_families(void **state)
{
    (void)state;
    synth_clip *c = new_clip();
    for (int f = SYN_N_FAMILIES_V1; f < SYN_N_FAMILIES; f++)
        for (int s = 0; s < 4 * NSEED; s++) {
            synth_make_family(c, V2, f, 9001 + 17 * s + f);
            for (int k = 0; k < SYNTH_CAPTIONS; k++) {
                const char *cap = c->captions[k];
                switch (f) {
                case SYN_SIT_DOWN: case SYN_STAND_UP: check_sit(c, cap, f); break;
                case SYN_PUNCH: check_punch(c, cap); break;
                case SYN_THROW: check_throw(c, cap); break;
                case SYN_WALK_STOP_START: check_stop_start(c, cap); break;
                case SYN_CROUCH: check_crouch(c, cap); break;
                case SYN_CRAWL: check_crawl(c, cap); break;
                case SYN_DANCE_STEP: check_dance(c, cap); break;
                case SYN_SPIN: check_spin(c, cap); break;
                }
            }
        }
    free(c);
}

/* v2 counts and directions of the v1 families: waves, jumps, squats, spins. */
static void test_v2_counts(void **state)
{
    (void)state;
    synth_clip *c = new_clip();
    for (int s = 0; s < 4 * NSEED; s++) {
        synth_make_family(c, V2, SYN_WAVE, 300 + s);
        int w = side_of(c->captions[0]) > 0 ? 20 : 21, e = w - 2;
        double x[SYNTH_MAX_FRAMES], elo = 9, ehi = -9, mn = 9, mx = -9;
        for (int t = 0; t < c->T; t++) elo = fmin(elo, c->joints[t][e][1]), ehi = fmax(ehi, c->joints[t][e][1]);
        for (int t = 0; t < c->T; t++) { /* the forearm's sideways swing while the arm is up (the elbow high) */
            int up = c->joints[t][e][1] > 0.5 * (elo + ehi);
            x[t] = (w == 20 ? 1 : -1) * (c->joints[t][e][0] - c->joints[t][w][0]);
            if (up) mn = fmin(mn, x[t]), mx = fmax(mx, x[t]);
            else x[t] = -9;
        }
        int n = episodes(x, c->T, mn + 0.3 * (mx - mn), mn + 0.7 * (mx - mn));
        for (int k = 0; k < SYNTH_CAPTIONS; k++)
            if (count_of(c->captions[k], 0) && count_of(c->captions[k], 0) != n)
                fail_msg("wave '%s': %d waves", c->captions[k], n);
        synth_make_family(c, V2, SYN_JUMP, 400 + s);
        double y[SYNTH_MAX_FRAMES];
        for (int t = 0; t < c->T; t++) y[t] = fmin(c->joints[t][10][1], c->joints[t][11][1]);
        n = episodes(y, c->T, 0.02, 0.06); /* both feet off the floor */
        for (int k = 0; k < SYNTH_CAPTIONS; k++)
            if (count_of(c->captions[k], n) != n) fail_msg("jump '%s': %d jumps", c->captions[k], n);
    }
    free(c);
}

/* The v1 families move in v2 exactly as in v1 (only their captions differ), and
 * every word of every caption is one the text lexicon knows. */
static void test_v1_motions_and_words(void **state)
{
    (void)state;
    synth_clip *a = new_clip(), *b = new_clip();
    for (int f = 0; f < SYN_N_FAMILIES_V1; f++)
        for (int s = 0; s < 3; s++) {
            synth_make_family(a, SYNTH_V1, f, 70 + s);
            synth_make_family(b, V2, f, 70 + s);
            assert_int_equal(a->T, b->T);
            assert_memory_equal(a->joints, b->joints, sizeof(float) * a->T * SYNTH_J * 3);
        }
    assert_int_equal(synth_n_families(SYNTH_V1), 17);
    assert_int_equal(synth_n_families(SYNTH_V2), SYN_N_FAMILIES);
    assert_true(SYN_N_FAMILIES >= 25);
    assert_int_equal(synth_n_families(7), 0);
    assert_int_equal(synth_version_parse("v1"), SYNTH_V1);
    assert_int_equal(synth_version_parse("v3"), 0);
    /* the words: v1 keeps two it always had unknown (sprints, greeting: adding them
     * would change the tags of the v1 corpus, which must stay byte-identical) */
    long words = 0;
    for (int f = 0; f < SYN_N_FAMILIES; f++)
        for (int s = 0; s < 60; s++) {
            synth_make_family(a, V2, f, 5000 + s);
            for (int k = 0; k < SYNTH_CAPTIONS; k++)
                for (const char *p = a->captions[k]; *p;) {
                    char w[48];
                    int n = 0;
                    while (*p && !isalpha((unsigned char)*p)) p++;
                    while (isalpha((unsigned char)*p) || *p == '-') {
                        if (*p != '-' && n < 47) w[n++] = (char)tolower((unsigned char)*p);
                        p++;
                    }
                    w[n] = 0;
                    if (!n) continue;
                    words++;
                    if (!text_word_known(w)) fail_msg("%s: '%s' of '%s' is not in the lexicon", synth_family_name(f), w, a->captions[k]);
                }
        }
    assert_true(words > 10000);
    assert_true(text_word_known("sit") && text_word_known("dances") && text_word_known("crawling") && !text_word_known("zorbles"));
    free(a), free(b);
}

/* HumanML3D's alignment done here independently: floor, first root x/z to the
 * origin, rotate about y so the first frame's facing (from hips and shoulders)
 * is +z.  out (T, 22, 3). */
static void align(float *out, const synth_clip *c)
{
    const float *p0 = &c->joints[0][0][0];
    double ax = (p0[3 * 2] - p0[3 * 1]) + (p0[3 * 17] - p0[3 * 16]);
    double az = (p0[3 * 2 + 2] - p0[3 * 1 + 2]) + (p0[3 * 17 + 2] - p0[3 * 16 + 2]);
    double fx = az, fz = -ax; /* cross(y, across) */
    double ang = atan2(fx, fz); /* rotate by -ang about y to face +z */
    double cs = cos(-ang), sn = sin(-ang);
    double lo = 1e9;
    for (int t = 0; t < c->T; t++)
        for (int j = 0; j < SYNTH_J; j++) lo = fmin(lo, c->joints[t][j][1]);
    for (int t = 0; t < c->T; t++)
        for (int j = 0; j < SYNTH_J; j++) {
            double x = c->joints[t][j][0] - p0[0], z = c->joints[t][j][2] - p0[2];
            float *o = out + ((size_t)t * SYNTH_J + j) * 3;
            o[0] = (float)(cs * x + sn * z);
            o[1] = (float)(c->joints[t][j][1] - lo);
            o[2] = (float)(-sn * x + cs * z);
        }
}

/* Families whose facing does not change: HumanML3D's features reproduce their
 * joints exactly.  For the others, HumanML3D's procedure itself drifts a
 * little: ric and the root velocity are expressed in the Gaussian-smoothed
 * (sigma 20 frames) facing, whose frame-0 value differs slightly from the
 * frame-0 facing used for the +z alignment, and recover_from_ric assumes
 * they agree, so the recovered motion is turned by that small angle as a
 * whole (HumanML3D's own new_joints carry the same turn).  Clips turning
 * past 180 degrees (circles, turning around) are compared in full: ref/infer/motion.c
 * makes the root rotations sign-continuous, where HumanML3D's yaw velocity
 * would take the wrong sign for one frame. */
static int in_place(int f)
{
    return f == SYN_JUMP || f == SYN_SQUAT || f == SYN_WAVE || f == SYN_RAISE_ARMS || f == SYN_BOW || f == SYN_SIT_DOWN ||
           f == SYN_STAND_UP || f == SYN_CROUCH;
}

static void test_features_recover_joints(void **state)
{
    (void)state;
    synth_clip *c = new_clip();
    float *feats = malloc(sizeof(float) * SYNTH_MAX_FRAMES * 263), *proc = malloc(sizeof(float) * SYNTH_MAX_FRAMES * 66);
    float *rec = malloc(sizeof(float) * SYNTH_MAX_FRAMES * 66), *al = malloc(sizeof(float) * SYNTH_MAX_FRAMES * 66);
    double worst_in = 0, worst_res = 0, worst_yaw = 0;
    long compared = 0;
    for (int f = 0; f < SYN_N_FAMILIES; f++)
        for (int s = 0; s < 3; s++) {
            synth_make_family(c, V2, f, 4242 + s * 100 + f);
            assert_int_equal(features_from_joints(feats, proc, &c->joints[0][0][0], c->T, SYNTH_J), 0);
            recover_from_ric(rec, feats, c->T - 1, SYNTH_J, 263);
            align(al, c);
            double w = 0, path = 0;
            int Tc = c->T - 1;
            compared += Tc;
            for (long i = 0; i < (long)Tc * 66; i++) w = fmax(w, fabs(rec[i] - al[i]));
            for (int t = 1; t < c->T - 1; t++) {
                double dx = al[t * 66] - al[(t - 1) * 66], dz = al[t * 66 + 2] - al[(t - 1) * 66 + 2];
                path += sqrt(dx * dx + dz * dz);
            }
            (void)path;
            /* the best single yaw about the origin taking the aligned joints onto the recovered ones */
            double sc = 0, ss = 0;
            long n = (long)Tc * SYNTH_J;
            for (long i = 0; i < n; i++) {
                const float *a = al + 3 * i, *r = rec + 3 * i;
                sc += r[0] * a[0] + r[2] * a[2];
                ss += r[0] * a[2] - r[2] * a[0];
            }
            double th = atan2(ss, sc), cs = cos(th), sn = sin(th), res = 0;
            for (long i = 0; i < n; i++) {
                const float *a = al + 3 * i, *r = rec + 3 * i;
                double x = cs * a[0] + sn * a[2], z = -sn * a[0] + cs * a[2];
                res = fmax(res, fmax(fabs(x - r[0]), fmax(fabs(a[1] - r[1]), fabs(z - r[2]))));
            }
            worst_res = fmax(worst_res, res);
            worst_yaw = fmax(worst_yaw, fabs(th));
            if (res > 1e-4) fail_msg("%s: recovered joints differ by %.3g m beyond a global yaw of %.3g rad", synth_family_name(f), res, th);
            if (in_place(f)) {
                worst_in = fmax(worst_in, w);
                if (w > 1e-4) fail_msg("%s: recover_from_ric differs from the synthesized joints by %.3g m", synth_family_name(f), w);
            }
        }
    print_message("features -> recover_from_ric vs synthesized joints: in-place families max %.2g m; all families "
                  "max %.2g m after one global yaw (largest yaw %.3g rad); %ld frames\n",
                  worst_in, worst_res, worst_yaw, compared);
    free(c), free(feats), free(proc), free(rec), free(al);
}

/* ---- the corpus folder ----------------------------------------------- */

static int read_all(const char *path, uint8_t **buf, size_t *n) { return mola_read_file(path, 1 << 26, buf, n); }

/* 1 when every file of corpus a has a byte-identical twin in b */
static int same_tree(const char *a, const char *b, long count)
{
    static const char *const files[] = { "Mean.npy", "Std.npy", "train.txt", "val.txt", "test.txt", "all.txt" };
    char pa[512], pb[512];
    for (long i = -6; i < 3 * count; i++) {
        if (i < 0) {
            snprintf(pa, sizeof pa, "%s/%s", a, files[i + 6]);
            snprintf(pb, sizeof pb, "%s/%s", b, files[i + 6]);
        } else {
            static const char *const sub[] = { "new_joint_vecs/%06ld.npy", "new_joints/%06ld.npy", "texts/%06ld.txt" };
            char rel[64];
            snprintf(rel, sizeof rel, sub[i % 3], i / 3);
            snprintf(pa, sizeof pa, "%s/%s", a, rel);
            snprintf(pb, sizeof pb, "%s/%s", b, rel);
        }
        uint8_t *x, *y;
        size_t nx, ny;
        if (read_all(pa, &x, &nx)) return 0;
        if (read_all(pb, &y, &ny)) { free(x); return 0; }
        int same = nx == ny && memcmp(x, y, nx) == 0;
        free(x), free(y);
        if (!same) return 0;
    }
    return 1;
}

static void rm_corpus(const char *dir)
{
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
}

static void test_corpus_files(void **state)
{
    (void)state;
    char base[] = "/tmp/mola-synth-XXXXXX", a[128], b[128], d[128], path[256];
    assert_non_null(mkdtemp(base));
    snprintf(a, sizeof a, "%s/a", base);
    snprintf(b, sizeof b, "%s/b", base);
    snprintf(d, sizeof d, "%s/d", base);
    long n = 60;
    synth_summary s1, s2;
    assert_int_equal(synth_corpus(a, n, 3, V2, 2, &s1), 0);
    assert_int_equal(synth_corpus(b, n, 3, V2, 1, &s2), 0); /* other thread count: same bytes */
    assert_true(same_tree(a, b, n));
    assert_int_equal(synth_corpus(d, n, 4, V2, 2, NULL), 0); /* another seed: other motions */
    assert_false(same_tree(a, d, n));
    assert_int_equal(s1.clips, n);
    assert_int_equal(s1.version, V2);
    assert_int_equal(s1.n_families, SYN_N_FAMILIES);
    for (int f = 0; f < SYN_N_FAMILIES; f++) assert_true(s1.per_family[f] >= 2);
    /* the v1 set: 17 families, the same first clip motion as v2's for the seed */
    char e[128];
    snprintf(e, sizeof e, "%s/e", base);
    assert_int_equal(synth_corpus(e, 34, 3, SYNTH_V1, 2, &s2), 0);
    assert_int_equal(s2.n_families, 17);
    for (int f = 0; f < SYN_N_FAMILIES; f++) assert_int_equal(s2.per_family[f], f < 17 ? 2 : 0);
    snprintf(path, sizeof path, "%s/x", base);
    assert_int_equal(synth_corpus(path, 5, 1, 3, 2, NULL), -1); /* no such family set */
    assert_false(tu_exists(path));
    /* statistics finite, std > 0 and constant within groups */
    tensor m, sd;
    snprintf(path, sizeof path, "%s/Mean.npy", a);
    assert_int_equal(npy_read_f32(path, &m, 1, 1), 0);
    snprintf(path, sizeof path, "%s/Std.npy", a);
    assert_int_equal(npy_read_f32(path, &sd, 1, 1), 0);
    assert_int_equal(m.shape[0], 263);
    const float *sv = sd.data;
    for (int k = 0; k < 263; k++) assert_true(sv[k] > 0);
    for (int k = 5; k < 67; k++) assert_true(sv[k] == sv[4]);
    for (int k = 68; k < 193; k++) assert_true(sv[k] == sv[67]);
    assert_true(sv[1] == sv[2] && sv[0] != sv[1]);
    /* root height mean about the pelvis height of a 1.6-1.9 m body */
    assert_true(((float *)m.data)[3] > 0.8 && ((float *)m.data)[3] < 1.1);
    tensor_free(&m);
    tensor_free(&sd);
    /* one clip: shapes and caption lines "caption#tokens#0.0#0.0" with parsable tokens */
    tensor f, j;
    snprintf(path, sizeof path, "%s/new_joint_vecs/000005.npy", a);
    assert_int_equal(npy_read_f32(path, &f, 2, 2), 0);
    snprintf(path, sizeof path, "%s/new_joints/000005.npy", a);
    assert_int_equal(npy_read_f32(path, &j, 3, 3), 0);
    assert_int_equal(f.shape[1], 263);
    assert_int_equal(j.shape[0], f.shape[0]);
    assert_true(f.shape[0] >= 40 && f.shape[0] <= 196);
    /* new_joints = recover_from_ric(new_joint_vecs), as HumanML3D's */
    float *rj = malloc(sizeof(float) * (size_t)f.shape[0] * 66);
    recover_from_ric(rj, f.data, (int)f.shape[0], 22, 263);
    assert_close(rj, (float *)j.data, (size_t)f.shape[0] * 66, 1e-6);
    free(rj);
    tensor_free(&f);
    tensor_free(&j);
    uint8_t *txt;
    size_t tn;
    snprintf(path, sizeof path, "%s/texts/000005.txt", a);
    assert_int_equal(read_all(path, &txt, &tn), 0);
    int lines = 0;
    for (char *line = strtok((char *)txt, "\n"); line; line = strtok(NULL, "\n"), lines++) {
        char *h1 = strchr(line, '#');
        assert_non_null(h1);
        char *h2 = strchr(h1 + 1, '#');
        assert_non_null(h2);
        assert_string_equal(h2, "#0.0#0.0");
        *h2 = 0;
        text_token tk[64];
        assert_true(text_parse_tokens(tk, 64, h1 + 1, "caption") > 2);
    }
    assert_int_equal(lines, 3);
    free(txt);
    /* splits: disjoint, 80/5/15, together all.txt */
    long cnt[3] = { 0, 0, 0 };
    static const char *const sp[3] = { "train.txt", "val.txt", "test.txt" };
    int seen[60] = { 0 };
    for (int k = 0; k < 3; k++) {
        snprintf(path, sizeof path, "%s/%s", a, sp[k]);
        assert_int_equal(read_all(path, &txt, &tn), 0);
        for (char *line = strtok((char *)txt, "\n"); line; line = strtok(NULL, "\n")) {
            int id = atoi(line);
            assert_true(id >= 0 && id < 60 && !seen[id]);
            seen[id] = 1;
            cnt[k]++;
        }
        free(txt);
    }
    assert_int_equal(cnt[0] + cnt[1] + cnt[2], 60);
    assert_int_equal(cnt[0], 48);
    assert_true(cnt[1] >= 1);
    /* a non-empty directory is refused and left alone */
    assert_int_equal(synth_corpus(a, 5, 1, V2, 2, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "not empty"));
    snprintf(path, sizeof path, "%s/Mean.npy", a);
    assert_true(tu_exists(path));
    /* a path under a regular file: error, nothing written */
    snprintf(path, sizeof path, "%s/Mean.npy/sub", a);
    assert_int_equal(synth_corpus(path, 5, 1, V2, 2, NULL), -1);
    rm_corpus(base);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lengths_heights_bones),
        cmocka_unit_test(test_foot_skate),
        cmocka_unit_test(test_captions_match_motion),
        cmocka_unit_test(test_v2_families),
        cmocka_unit_test(test_v2_counts),
        cmocka_unit_test(test_v1_motions_and_words),
        cmocka_unit_test(test_features_recover_joints),
        cmocka_unit_test(test_corpus_files),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
