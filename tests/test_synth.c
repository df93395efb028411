/* test_synth.c — the procedural corpus (ref/data/synth.h): determinism, clip
 * lengths, statures, rigid bones, foot skating, captions that match the
 * motion they name, finite statistics, and features -> recover_from_ric
 * reproducing the synthesized joints. */
#include <dirent.h>
#include <unistd.h>

#include "testutil.h"
#include "infer/motion.h"
#include "data/synth.h"
#include "text/text.h"

#define NSEED 6 /* clips per family in the sweeps */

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

static void test_lengths_heights_bones(void **state)
{
    (void)state;
    synth_clip *c = new_clip();
    for (int f = 0; f < SYN_N_FAMILIES; f++)
        for (int s = 0; s < NSEED; s++) {
            synth_make_family(c, f, 1000 + s * 31 + f);
            if (c->T - 1 < SYNTH_MIN_ROWS || c->T - 1 > SYNTH_MAX_ROWS)
                fail_msg("%s: %d rows", synth_family_name(f), c->T - 1);
            assert_true(c->body.height >= 1.6 && c->body.height <= 1.9);
            /* standing at frame 0: head joint at 0.88-0.93 of the stature (the top of the
             * head is 0.09 H above it), and the lowest joint on the floor */
            double hy = c->joints[0][15][1], lo = 1e9;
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
            synth_make_family(c, f, 77 + s * 13 + f);
            synth_foot_skate(&c->joints[0][0][0], c->T, &a, &b);
            sk += a, pairs += b;
            if (a > 0.12 * b) fail_msg("%s seed %d: skating %ld of %ld", synth_family_name(f), s, a, b);
        }
    double ratio = (double)sk / pairs;
    print_message("foot skate ratio %.4f (%ld of %ld frame pairs)\n", ratio, sk, pairs);
    assert_true(ratio < 0.05);
    /* the metric sees a sliding foot: drag a standing clip's feet at 1 m/s */
    synth_make_family(c, SYN_BOW, 5);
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
            synth_make_family(c, f, 555 + 7 * s + f);
            speed[f] += root_dist(c) / ((c->T - 1) / 20.0) / NSEED;
            for (int k = 0; k < SYNTH_CAPTIONS; k++) {
                const char *t = c->captions[k];
                int ok = 0;
                switch (f) {
                case SYN_WALK: ok = has(t, "walk") || has(t, "steps forward"); break;
                case SYN_RUN: ok = has(t, "run") || has(t, "sprint"); break;
                case SYN_JOG: ok = has(t, "jog") || has(t, "slow pace"); break;
                case SYN_WALK_BACK: ok = has(t, "backward"); break;
                case SYN_SIDE_STEP: ok = has(t, "side"); break;
                case SYN_TURN: ok = has(t, "turn") || has(t, "rotate"); break;
                case SYN_CIRCLE: ok = has(t, "circle") || has(t, "circular"); break;
                case SYN_JUMP: ok = has(t, "jump") || has(t, "hop"); break;
                case SYN_JUMP_FORWARD: ok = (has(t, "jump") || has(t, "leap")) && (has(t, "forward") || has(t, "ahead")); break;
                case SYN_SQUAT: ok = has(t, "squat"); break;
                case SYN_WAVE: ok = has(t, "wave"); break;
                case SYN_RAISE_ARMS: ok = has(t, "arms") || has(t, "hands"); break;
                case SYN_KICK: ok = has(t, "kick"); break;
                case SYN_BOW: ok = has(t, "bow") || has(t, "bends forward"); break;
                case SYN_WALK_TURN: ok = (has(t, "walk") || has(t, "steps forward")) && has(t, "turn"); break;
                case SYN_WALK_TURN_BACK: ok = has(t, "walk") && has(t, "turns around"); break;
                case SYN_WALK_STOP_WAVE: ok = has(t, "walk") && has(t, "wave"); break;
                }
                if (!ok) fail_msg("%s: caption '%s'", synth_family_name(f), t);
                /* tokens: the caption line parses */
                text_token tk[64];
                assert_true(text_tokenize(tk, 64, t) > 2);
            }
            const char *c0 = c->captions[0];
            if (f == SYN_TURN || f == SYN_WALK_TURN) {
                double a = turned(c);
                int left = has(c0, "left"), right = has(c0, "right");
                assert_true(left != right);
                if (!(left ? a > 1.2 : a < -1.2)) fail_msg("%s '%s': turned %.2f rad", synth_family_name(f), c0, a);
            }
            if (f == SYN_WALK_TURN_BACK) assert_true(fabs(fabs(turned(c)) - M_PI) < 0.5);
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
                if (!(has(c0, "left") ? yl > yr + 0.3 : yr > yl + 0.3) || !(fmax(yl, yr) > c->joints[0][15][1]))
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
    return f == SYN_JUMP || f == SYN_SQUAT || f == SYN_WAVE || f == SYN_RAISE_ARMS || f == SYN_BOW;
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
            synth_make_family(c, f, 4242 + s * 100 + f);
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
    long n = 40;
    synth_summary s1, s2;
    assert_int_equal(synth_corpus(a, n, 3, 2, &s1), 0);
    assert_int_equal(synth_corpus(b, n, 3, 1, &s2), 0); /* other thread count: same bytes */
    assert_true(same_tree(a, b, n));
    assert_int_equal(synth_corpus(d, n, 4, 2, NULL), 0); /* another seed: other motions */
    assert_false(same_tree(a, d, n));
    assert_int_equal(s1.clips, n);
    for (int f = 0; f < SYN_N_FAMILIES; f++) assert_true(s1.per_family[f] >= 2);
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
    int seen[40] = { 0 };
    for (int k = 0; k < 3; k++) {
        snprintf(path, sizeof path, "%s/%s", a, sp[k]);
        assert_int_equal(read_all(path, &txt, &tn), 0);
        for (char *line = strtok((char *)txt, "\n"); line; line = strtok(NULL, "\n")) {
            int id = atoi(line);
            assert_true(id >= 0 && id < 40 && !seen[id]);
            seen[id] = 1;
            cnt[k]++;
        }
        free(txt);
    }
    assert_int_equal(cnt[0] + cnt[1] + cnt[2], 40);
    assert_int_equal(cnt[0], 32);
    assert_true(cnt[1] >= 1);
    /* a non-empty directory is refused and left alone */
    assert_int_equal(synth_corpus(a, 5, 1, 2, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "not empty"));
    snprintf(path, sizeof path, "%s/Mean.npy", a);
    assert_true(tu_exists(path));
    /* a path under a regular file: error, nothing written */
    snprintf(path, sizeof path, "%s/Mean.npy/sub", a);
    assert_int_equal(synth_corpus(path, 5, 1, 2, NULL), -1);
    rm_corpus(base);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lengths_heights_bones),
        cmocka_unit_test(test_foot_skate),
        cmocka_unit_test(test_captions_match_motion),
        cmocka_unit_test(test_features_recover_joints),
        cmocka_unit_test(test_corpus_files),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
