/* test_mocap.c — CMU ASF/AMC and BVH import (ref/data/mocap.h).
 * Real data: ../shared/data/cmu-mocap (skipped when absent): rigid bones,
 * standing height, walking and running speeds, facing.  Hand-made files:
 * the hostile cases.  BVH: the synth body written as BVH and read back. */
#include <unistd.h>

#include "testutil.h"
#include "data/mocap.h"
#include "mola_arch.h"
#include "infer/motion.h"
#include "data/synth.h"

#define CMU "../shared/data/cmu-mocap"

static void cmu_paths(char *asf, char *amc, size_t n, const char *clip)
{
    snprintf(asf, n, CMU "/%.2s/%.2s.asf", clip, clip);
    snprintf(amc, n, CMU "/%.2s/%.15s.amc", clip, clip);
}

/* clip names of descriptions.tsv whose description contains word (up to max) */
static int cmu_clips(char clips[][16], int max, const char *word)
{
    FILE *f = fopen(CMU "/descriptions.tsv", "r");
    if (!f) return 0;
    char line[512];
    int n = 0;
    while (fgets(line, sizeof line, f) && n < max) {
        char *tab = strchr(line, '\t');
        if (!tab || !strncmp(line, "clip", 4)) continue;
        *tab = 0;
        if (!word || strstr(tab + 1, word)) snprintf(clips[n++], 16, "%.15s", line);
    }
    fclose(f);
    return n;
}

/* pelvis speed (m/s) over a clip at 20 frames/s */
static double speed_of(const float *j20, int T)
{
    double dx = j20[(size_t)(T - 1) * 66] - j20[0], dz = j20[(size_t)(T - 1) * 66 + 2] - j20[2];
    return sqrt(dx * dx + dz * dz) / ((T - 1) / 20.0);
}

static void test_cmu_clips(void **state)
{
    (void)state;
    if (!tu_exists(CMU "/descriptions.tsv")) {
        print_message("skipped: " CMU " is absent\n");
        skip();
    }
    char clips[32][16], asf[256], amc[256];
    int n = cmu_clips(clips, 32, NULL);
    assert_true(n >= 3);
    double worst_spread = 0;
    for (int c = 0; c < n; c++) {
        float *j, *ends;
        int T;
        asf_skeleton *s = malloc(sizeof *s);
        cmu_paths(asf, amc, sizeof asf, clips[c]);
        if (mocap_read_asf_amc(asf, amc, &j, &ends, &T, s)) fail_msg("%s", mola_last_error());
        assert_true(T > 50);
        /* the 22 joints move rigidly: every parent-child distance within 1 % of its mean */
        for (int q = 1; q < 22; q++) {
            int p = motion_skeleton_for(22)->parent[q];
            double lo = 1e9, hi = 0, sum = 0;
            for (int t = 0; t < T; t++) {
                const float *a = j + ((size_t)t * 22 + q) * 3, *b = j + ((size_t)t * 22 + p) * 3;
                double d = sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
                lo = fmin(lo, d), hi = fmax(hi, d), sum += d;
            }
            double mean = sum / T, spread = (hi - lo) / mean;
            worst_spread = fmax(worst_spread, spread);
            if (!(mean > 0.02 && spread < 0.01)) fail_msg("%s bone %d-%d: %.4f .. %.4f m", clips[c], p, q, lo, hi);
        }
        /* standing height: the most, over frames, of the top of the head
         * above that frame's lowest point */
        int head = -1;
        for (int b = 0; b < s->n_bones; b++)
            if (!strcmp(s->bones[b].name, "head")) head = b;
        assert_true(head >= 0);
        double h = 0;
        for (int t = 0; t < T; t++) {
            const float *e = ends + (size_t)t * (s->n_bones + 1) * 3;
            double lo = 1e9;
            for (int i = 0; i < s->n_bones + 1; i++) lo = fmin(lo, e[3 * i + 1]);
            h = fmax(h, e[(head + 1) * 3 + 1] - lo);
        }
        print_message("%s: %d frames, standing height %.2f m\n", clips[c], T, h);
        if (!(h > 1.5 && h < 2.0)) fail_msg("%s: height %.2f m", clips[c], h);
        free(j), free(ends), free(s);
    }
    print_message("largest bone-length spread over a clip: %.3g %%\n", 100 * worst_spread);
}

/* A standing walk clip reaches 1.5-2.0 m; walks advance 0.8-1.8 m/s; the run is faster. */
static void test_cmu_speeds(void **state)
{
    (void)state;
    if (!tu_exists(CMU "/descriptions.tsv")) {
        print_message("skipped: " CMU " is absent\n");
        skip();
    }
    char asf[256], amc[256], runs[4][16];
    double v[3];
    const char *names[3] = { "02_01", "02_02", NULL };
    assert_true(cmu_clips(runs, 4, "run") >= 1);
    names[2] = runs[0];
    for (int c = 0; c < 3; c++) {
        float *j, *j20, *feats, *proc;
        int T, T20;
        cmu_paths(asf, amc, sizeof asf, names[c]);
        if (mocap_read_asf_amc(asf, amc, &j, NULL, &T, NULL)) fail_msg("%s", mola_last_error());
        assert_int_equal(mocap_resample(&j20, &T20, j, T, 22, 120, 20), 0);
        assert_int_equal(T20, (T - 1) / 6 + 1);
        assert_memory_equal(j20 + 66, j + 6 * 66, 66 * sizeof(float)); /* every 6th frame */
        v[c] = speed_of(j20, T20);
        /* features like new_joint_vecs; the processed clip walks toward +z
         * (left/right mapped correctly, else it would face backwards) */
        feats = malloc(sizeof(float) * (size_t)T20 * 263);
        proc = malloc(sizeof(float) * (size_t)T20 * 66);
        assert_int_equal(features_from_joints(feats, proc, j20, T20, 22), 0);
        for (long i = 0; i < (long)(T20 - 1) * 263; i++) assert_true(isfinite(feats[i]));
        double dz = proc[(size_t)(T20 - 1) * 66 + 2] - proc[2], dx = proc[(size_t)(T20 - 1) * 66] - proc[0];
        assert_true(dz > 2 * fabs(dx) && dz > 1.0);
        /* standing height of the 22-joint figure: head joint well above the feet */
        double hy = proc[15 * 3 + 1];
        assert_true(hy > 1.3 && hy < 1.9);
        print_message("%s: %.2f m/s over %d frames at 20 fps, head joint %.2f m\n", names[c], v[c], T20, hy);
        free(j), free(j20), free(feats), free(proc);
    }
    assert_true(v[0] > 0.8 && v[0] < 1.8);
    assert_true(v[1] > 0.8 && v[1] < 1.8);
    assert_true(v[2] > v[0] && v[2] > v[1]);
}

/* ---- hand-made files -------------------------------------------------- */

/* The CMU bone tree, straight lines in a rest pose (units of the file: x0.45 in). */
static const char *const tree[][2] = {
    { "root", "lhipjoint" }, { "lhipjoint", "lfemur" }, { "lfemur", "ltibia" }, { "ltibia", "lfoot" }, { "lfoot", "ltoes" },
    { "root", "rhipjoint" }, { "rhipjoint", "rfemur" }, { "rfemur", "rtibia" }, { "rtibia", "rfoot" }, { "rfoot", "rtoes" },
    { "root", "lowerback" }, { "lowerback", "upperback" }, { "upperback", "thorax" }, { "thorax", "lowerneck" },
    { "lowerneck", "upperneck" }, { "upperneck", "head" }, { "thorax", "lclavicle" }, { "lclavicle", "lhumerus" },
    { "lhumerus", "lradius" }, { "lradius", "lwrist" }, { "thorax", "rclavicle" }, { "rclavicle", "rhumerus" },
    { "rhumerus", "rradius" }, { "rradius", "rwrist" },
};
#define NTREE 24

static void make_asf(char *buf, size_t n, const char *extra_bone, const char *extra_hier)
{
    size_t m = 0;
    m += snprintf(buf + m, n - m, "# test\n:version 1.10\n:units\n  mass 1.0\n  length 0.45\n  angle deg\n:root\n"
                  "  order TX TY TZ RX RY RZ\n  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n:bonedata\n");
    for (int i = 0; i < NTREE; i++) {
        const char *b = tree[i][1];
        int leg = strstr(b, "hip") || strstr(b, "femur") || strstr(b, "tibia") || strstr(b, "foot") || strstr(b, "toes");
        int left = b[0] == 'l' && strcmp(b, "lowerback") && strcmp(b, "lowerneck");
        double dx = strstr(b, "hip") || strstr(b, "clavicle") ? (left ? 1 : -1) : 0;
        double dy = leg && !strstr(b, "hip") ? -1 : strstr(b, "humerus") || strstr(b, "radius") || strstr(b, "wrist") ? -1 : 1;
        if (strstr(b, "toes")) dy = 0;
        double dz = strstr(b, "toes") ? 1 : 0;
        if (strstr(b, "hip") || strstr(b, "clavicle")) dy = 0;
        m += snprintf(buf + m, n - m, "  begin\n    id %d\n    name %s\n    direction %g %g %g\n    length %g\n"
                      "    axis 0 0 %d XYZ\n    dof rx ry rz\n    limits (-160.0 20.0)\n           (-70 70)\n"
                      "           (-60 70)\n  end\n",
                      i + 1, b, dx, dy, dz, strstr(b, "femur") || strstr(b, "tibia") ? 7.5 : 2.5, i % 3 ? 20 : 0);
    }
    if (extra_bone) m += snprintf(buf + m, n - m, "%s", extra_bone);
    m += snprintf(buf + m, n - m, ":hierarchy\n  begin\n");
    for (int i = 0; i < NTREE; i++) {
        m += snprintf(buf + m, n - m, "    %s %s\n", tree[i][0], tree[i][1]);
    }
    if (extra_hier) m += snprintf(buf + m, n - m, "%s", extra_hier);
    snprintf(buf + m, n - m, "  end\n");
}

static void make_amc(char *buf, size_t n, int frames)
{
    size_t m = snprintf(buf, n, "#!OML:ASF test\n:FULLY-SPECIFIED\n:DEGREES\n");
    for (int t = 1; t <= frames; t++) {
        m += snprintf(buf + m, n - m, "%d\nroot %g 17 0 0 %d 0\n", t, t * 0.5, t);
        for (int i = 0; i < NTREE; i++) m += snprintf(buf + m, n - m, "%s %d 0 -%d\n", tree[i][1], t, t);
    }
}

static int amc_error(const asf_skeleton *s, const char *text, const char *want)
{
    float *j = NULL;
    int T;
    mola_clear_error();
    int rc = amc_parse(&j, NULL, &T, s, text, strlen(text), "t.amc");
    free(j);
    if (rc == 0) fail_msg("accepted a bad AMC (expected '%s')", want);
    if (!strstr(mola_last_error(), want)) fail_msg("error '%s', expected '%s'", mola_last_error(), want);
    assert_null(strchr(mola_last_error(), '\n'));
    return 0;
}

static void test_asf_amc_hostile(void **state)
{
    (void)state;
    static char asf[65536], amc[65536], bad[70000];
    asf_skeleton *s = malloc(sizeof *s);
    make_asf(asf, sizeof asf, NULL, NULL);
    if (asf_parse(s, asf, strlen(asf), "t.asf")) fail_msg("%s", mola_last_error());
    assert_int_equal(s->n_bones, NTREE);
    make_amc(amc, sizeof amc, 3);
    float *j, *e;
    int T;
    if (amc_parse(&j, &e, &T, s, amc, strlen(amc), "t.amc")) fail_msg("%s", mola_last_error());
    assert_int_equal(T, 3);
    /* the root translation is in file units: 0.5 units = 0.5 * 0.0254 / 0.45 m */
    assert_float_equal(j[66 * 1 + 0] - j[0], 0.5 * 0.0254 / 0.45, 1e-6);
    free(j), free(e);
    /* truncated: the last frame stops halfway */
    snprintf(bad, sizeof bad, "%.*s", (int)(strstr(amc, "lradius 3") - amc), amc);
    amc_error(s, bad, "missing bone");
    /* unknown bone, too many values, huge numbers, NaN, repeated bone, no frames, values before a frame */
    snprintf(bad, sizeof bad, "%s4\nroot 0 0 0 0 0 0\nltail 1 2 3\n", amc);
    amc_error(s, bad, "unknown bone 'ltail'");
    snprintf(bad, sizeof bad, "%s4\nroot 0 0 0 0 0 0\nlfemur 1 2 3 4\n", amc);
    amc_error(s, bad, "has 4 values, expected 3");
    snprintf(bad, sizeof bad, "%s4\nroot 0 0 0 0 0 1e300\n", amc);
    amc_error(s, bad, "not a finite number");
    snprintf(bad, sizeof bad, "%s4\nroot 0 0 0 0 0 nan\n", amc);
    amc_error(s, bad, "not a finite number");
    snprintf(bad, sizeof bad, "%s4\nroot 0 0 0 0 0 0\nroot 0 0 0 0 0 0\n", amc);
    amc_error(s, bad, "root given twice");
    amc_error(s, ":FULLY-SPECIFIED\n", "no frames");
    amc_error(s, "lfemur 1 2 3\n1\n", "before the first frame");
    amc_error(s, "1\nroot 1 2\n", "root needs 6 values");
    /* ASF: unknown bone in the hierarchy, second parent, bad dof, truncated block, orphan */
    make_asf(bad, sizeof bad, NULL, "    lfemur ltail\n");
    assert_int_equal(asf_parse(s, bad, strlen(bad), "t.asf"), -1);
    assert_non_null(strstr(mola_last_error(), "unknown bone 'ltail'"));
    make_asf(bad, sizeof bad, NULL, "    ltibia lfoot\n");
    assert_int_equal(asf_parse(s, bad, strlen(bad), "t.asf"), -1);
    assert_non_null(strstr(mola_last_error(), "second parent"));
    make_asf(bad, sizeof bad, "  begin\n    name tail\n    direction 1 0 0\n    length 1\n    dof rx tx\n  end\n", NULL);
    assert_int_equal(asf_parse(s, bad, strlen(bad), "t.asf"), -1);
    assert_non_null(strstr(mola_last_error(), "unsupported or repeated dof"));
    make_asf(bad, sizeof bad, "  begin\n    name tail\n    direction 1 0 0\n    length 1\n  end\n", NULL);
    assert_int_equal(asf_parse(s, bad, strlen(bad), "t.asf"), -1);
    assert_non_null(strstr(mola_last_error(), "'tail' is not connected"));
    snprintf(bad, sizeof bad, "%.*s", (int)(strstr(asf, "name lradius") - asf), asf);
    assert_int_equal(asf_parse(s, bad, strlen(bad), "t.asf"), -1);
    assert_non_null(strstr(mola_last_error(), "truncated"));
    assert_int_equal(asf_parse(s, "hello\n", 6, "t.asf"), -1);
    /* a skeleton without the bones of the 22-joint mapping */
    make_asf(asf, sizeof asf, NULL, NULL);
    assert_int_equal(asf_parse(s, asf, strlen(asf), "t.asf"), 0);
    /* random damage never crashes: flip bytes / cut the texts */
    mola_rng r;
    mola_rng_seed(&r, 9);
    for (int k = 0; k < 300; k++) {
        const char *src = k & 1 ? amc : asf;
        size_t len = strlen(src);
        memcpy(bad, src, len + 1);
        for (int q = 0; q < 4; q++) bad[mola_rng_next(&r) % len] = (char)(mola_rng_next(&r) & 0xFF);
        size_t cut = mola_rng_next(&r) % (len + 1);
        asf_skeleton *s2 = malloc(sizeof *s2);
        if (k & 1) {
            if (amc_parse(&j, NULL, &T, s, bad, cut, "t.amc") == 0) free(j);
        } else {
            (void)asf_parse(s2, bad, cut, "t.asf");
        }
        free(s2);
    }
    free(s);
}

/* ---- BVH ---------------------------------------------------------------- */

static void test_bvh_round_trip(void **state)
{
    (void)state;
    synth_clip *c = malloc(sizeof *c);
    char path[] = "/tmp/mola-bvh-XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    double worst = 0;
    for (int f = 0; f < SYN_N_FAMILIES; f++) {
        synth_make_family(c, SYNTH_DEFAULT_VERSION, f, 31 + f);
        assert_int_equal(synth_write_bvh(path, c), 0);
        float *j;
        int T;
        double fps;
        if (mocap_read_bvh(path, &j, &T, &fps, 0)) fail_msg("%s", mola_last_error());
        assert_int_equal(T, c->T);
        assert_float_equal(fps, 20, 1e-6);
        for (long i = 0; i < (long)T * 66; i++) worst = fmax(worst, fabs(j[i] - (&c->joints[0][0][0])[i]));
        free(j);
    }
    print_message("synth -> BVH -> import: max position error %.2g m\n", worst);
    assert_true(worst < 1e-4);
    unlink(path);
    free(c);
}

static const char *bvh_small =
    "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    " JOINT LeftUpLeg\n {\n  OFFSET 10 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "  JOINT LeftLeg\n  {\n   OFFSET 0 -40 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "   JOINT LeftFoot\n   {\n    OFFSET 0 -40 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "    JOINT LeftToeBase\n    {\n     OFFSET 0 -5 10\n     CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "     End Site\n     {\n      OFFSET 0 0 5\n     }\n    }\n   }\n  }\n }\n"
    " JOINT RightUpLeg\n {\n  OFFSET -10 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "  JOINT RightLeg\n  {\n   OFFSET 0 -40 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "   JOINT RightFoot\n   {\n    OFFSET 0 -40 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "    JOINT RightToeBase\n    {\n     OFFSET 0 -5 10\n     CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "     End Site\n     {\n      OFFSET 0 0 5\n     }\n    }\n   }\n  }\n }\n"
    " JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "  JOINT Spine1\n  {\n   OFFSET 0 10 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "   JOINT Spine2\n   {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "    JOINT Neck\n    {\n     OFFSET 0 15 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "     JOINT Head\n     {\n      OFFSET 0 10 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "      End Site\n      {\n       OFFSET 0 10 0\n      }\n     }\n    }\n"
    "    JOINT LeftShoulder\n    {\n     OFFSET 5 12 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "     JOINT LeftArm\n     {\n      OFFSET 10 0 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "      JOINT LeftForeArm\n      {\n       OFFSET 0 -25 0\n       CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "       JOINT LeftHand\n       {\n        OFFSET 0 -25 0\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "        End Site\n        {\n         OFFSET 0 -5 0\n        }\n       }\n      }\n     }\n    }\n"
    "    JOINT RightShoulder\n    {\n     OFFSET -5 12 0\n     CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "     JOINT RightArm\n     {\n      OFFSET -10 0 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "      JOINT RightForeArm\n      {\n       OFFSET 0 -25 0\n       CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "       JOINT RightHand\n       {\n        OFFSET 0 -25 0\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "        End Site\n        {\n         OFFSET 0 -5 0\n        }\n       }\n      }\n     }\n    }\n   }\n  }\n }\n}\n"
    "MOTION\nFrames: 2\nFrame Time: 0.0333333\n";

static void bvh_motion(char *buf, size_t n, int frames, const char *tail)
{
    size_t m = snprintf(buf, n, "%s", bvh_small);
    for (int t = 0; t < frames; t++) {
        m += snprintf(buf + m, n - m, "%d 95 0 90 0 0", t * 3);
        for (int k = 1; k < 22; k++) m += snprintf(buf + m, n - m, " 0 0 0");
        m += snprintf(buf + m, n - m, "\n");
    }
    snprintf(buf + m, n - m, "%s", tail ? tail : "");
}

static void bvh_error(const char *text, const char *want)
{
    float *j = NULL;
    int T;
    double fps;
    int rc = bvh_parse(&j, &T, &fps, text, strlen(text), "t.bvh", 0);
    free(j);
    if (rc == 0) fail_msg("accepted a bad BVH (expected '%s')", want);
    if (!strstr(mola_last_error(), want)) fail_msg("error '%s', expected '%s'", mola_last_error(), want);
}

static void test_bvh_hostile(void **state)
{
    (void)state;
    static char buf[65536], bad[70000];
    bvh_motion(buf, sizeof buf, 2, NULL);
    float *j;
    int T;
    double fps;
    if (bvh_parse(&j, &T, &fps, buf, strlen(buf), "t.bvh", 0)) fail_msg("%s", mola_last_error());
    assert_int_equal(T, 2);
    assert_float_equal(fps, 30, 1e-3);
    /* centimetres guessed; Hips at (0, 95, 0) cm, rotated 90 degrees about z;
     * the left hip 10 cm along +x becomes +y */
    assert_float_equal(j[1], 0.95, 1e-6);
    assert_float_equal(j[3 + 0], 0.0, 1e-6);
    assert_float_equal(j[3 + 1], 1.05, 1e-6);
    /* mapping: spine1 = Spine (0, 10, 0) cm -> rotated (-10, 0); left collar =
     * LeftShoulder at (5, 42) -> (-42, 5); left wrist = LeftHand at (15, -8) -> (8, 15) */
    assert_float_equal(j[3 * 3], -0.10, 1e-6);
    assert_float_equal(j[3 * 13], -0.42, 1e-6);
    assert_float_equal(j[3 * 13 + 1], 1.00, 1e-6);
    assert_float_equal(j[3 * 20], 0.08, 1e-6);
    assert_float_equal(j[3 * 20 + 1], 1.10, 1e-6);
    assert_float_equal(j[66], 0.03, 1e-6); /* frame 1: Xposition 3 cm */
    free(j);
    bvh_motion(bad, sizeof bad, 1, NULL);
    bvh_error(bad, "incomplete");
    bvh_motion(bad, sizeof bad, 3, NULL);
    bvh_error(bad, "more values");
    bvh_motion(bad, sizeof bad, 2, NULL);
    *strstr(bad, "95") = 'x';
    bvh_error(bad, "not a finite number");
    bvh_motion(bad, sizeof bad, 2, NULL);
    memcpy(strstr(bad, "LeftHand"), "LeftPalm", 8);
    bvh_error(bad, "no left wrist");
    bvh_motion(bad, sizeof bad, 2, NULL);
    memcpy(strstr(bad, "CHANNELS 3"), "CHANNELS 7", 10);
    bvh_error(bad, "CHANNELS count");
    bvh_error("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n", "expected 'CHANNELS'");
    bvh_error("MOTION\n", "expected 'HIERARCHY'");
    /* a hierarchy 100 deep */
    size_t m = snprintf(bad, sizeof bad, "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 0\n");
    for (int k = 0; k < 100; k++) m += snprintf(bad + m, sizeof bad - m, "JOINT J%d\n{\nOFFSET 0 1 0\nCHANNELS 0\n", k);
    bvh_error(bad, "deeper than");
    /* random damage never crashes */
    mola_rng r;
    mola_rng_seed(&r, 5);
    size_t len = strlen(buf);
    for (int k = 0; k < 300; k++) {
        memcpy(bad, buf, len + 1);
        for (int q = 0; q < 3; q++) bad[mola_rng_next(&r) % len] = (char)(mola_rng_next(&r) & 0xFF);
        if (bvh_parse(&j, &T, &fps, bad, mola_rng_next(&r) % (len + 1), "t.bvh", 0) == 0) free(j);
    }
}

static void test_resample(void **state)
{
    (void)state;
    float in[7 * 3], *out;
    for (int t = 0; t < 7; t++) in[3 * t] = (float)t, in[3 * t + 1] = 0, in[3 * t + 2] = (float)(2 * t);
    int T;
    assert_int_equal(mocap_resample(&out, &T, in, 7, 1, 30, 20), 0); /* t = 0, 1.5, 3, 4.5, 6 */
    assert_int_equal(T, 5);
    assert_float_equal(out[3 * 1], 1.5, 1e-6);
    assert_float_equal(out[3 * 3 + 2], 9.0, 1e-6);
    free(out);
    assert_int_equal(mocap_resample(&out, &T, in, 7, 1, 60, 20), 0); /* every 3rd */
    assert_int_equal(T, 3);
    assert_float_equal(out[3 * 2], 6, 0);
    free(out);
    assert_int_equal(mocap_resample(&out, &T, in, 7, 1, 0, 20), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cmu_clips),      cmocka_unit_test(test_cmu_speeds),  cmocka_unit_test(test_asf_amc_hostile),
        cmocka_unit_test(test_bvh_round_trip), cmocka_unit_test(test_bvh_hostile), cmocka_unit_test(test_resample),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
