/* test_motion_stats.c — ref/eval/motion_stats.c: the numbers agree with what the
 * procedural families are built to do (ref/data/synth.c), and they do not change
 * when the whole motion is turned about the vertical or moved on the floor. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "testutil.h"

#include "eval/motion_stats.h"
#include "data/synth.h"

static synth_clip *clip_of_v(int version, int family, uint64_t seed)
{
    synth_clip *c = malloc(sizeof *c);
    assert_non_null(c);
    synth_make_family(c, version, family, seed);
    return c;
}
static synth_clip *clip_of(int family, uint64_t seed) { return clip_of_v(SYNTH_V1, family, seed); }

/* +1 left / counterclockwise, -1 right / clockwise (the first named), 0 neither */
static int side_of(const char *s)
{
    const char *l = strstr(s, "left"), *r = strstr(s, "right"), *ccw = strstr(s, "counterclockwise");
    const char *cw = strstr(s, " clockwise");
    if (ccw && !l) l = ccw;
    if (cw && !r) r = cw;
    if (l && r) return l < r ? 1 : -1;
    return l ? 1 : r ? -1 : 0;
}

static motion_stats stats_of(const synth_clip *c)
{
    motion_stats s;
    assert_int_equal(motion_describe(&s, &c->joints[0][0][0], c->T, SYNTH_J, 20.0), 0);
    return s;
}

/* Each family, several seeds: the number that characterises it is where its construction puts it. */
static void test_families(void **state)
{
    (void)state;
    for (uint64_t seed = 1; seed <= 5; seed++) {
        synth_clip *c;
        motion_stats s;
        c = clip_of(SYN_WALK, seed), s = stats_of(c);
        assert_true(s.forward_m > 1.0 && fabs(s.sideways_m) < 0.3 * s.forward_m && fabs(s.turn_deg) < 20);
        free(c);
        c = clip_of(SYN_RUN, seed), s = stats_of(c);
        assert_true(s.forward_m > 2.0 && s.speed_mps > 2.0);
        free(c);
        c = clip_of(SYN_WALK_BACK, seed), s = stats_of(c);
        assert_true(s.forward_m < -0.5);
        free(c);
        c = clip_of(SYN_JUMP, seed), s = stats_of(c);
        assert_true(s.rise_m > 0.1 && s.travel_m < 0.3);
        free(c);
        c = clip_of(SYN_SQUAT, seed), s = stats_of(c);
        assert_true(s.drop_m > 0.2 && s.travel_m < 0.3);
        free(c);
        c = clip_of(SYN_RAISE_ARMS, seed), s = stats_of(c);
        assert_true(s.wrist_max_m > -0.2);
        free(c);
        c = clip_of(SYN_KICK, seed), s = stats_of(c);
        assert_true(s.foot_max_m > 0.3);
        free(c);
        /* a turn: the sign follows the caption's side */
        c = clip_of(SYN_TURN, seed), s = stats_of(c);
        int left = strstr(c->captions[0], "left") != NULL, right = strstr(c->captions[0], "right") != NULL;
        if (left) assert_true(s.turn_deg > 45);
        if (right) assert_true(s.turn_deg < -45);
        free(c);
    }
}

/* The families of the v2 set and the sided ones, by describe's numbers: what
 * `mola describe` would print for the clip matches its first caption. */
static void test_families_v2(void **state)
{
    (void)state;
    for (uint64_t seed = 1; seed <= 8; seed++) {
        synth_clip *c;
        motion_stats s;
        const char *cap;
        int side, k;
        c = clip_of_v(SYNTH_V2, SYN_KICK, seed), s = stats_of(c), side = side_of(c->captions[0]), k = side > 0 ? 0 : 1;
        assert_true(side != 0 && s.foot_side_max_m[k] > 0.3 && s.foot_side_max_m[1 - k] < 0.05); /* the named foot kicks */
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_WAVE, seed), s = stats_of(c), side = side_of(c->captions[0]), k = side > 0 ? 0 : 1;
        assert_true(s.wrist_side_max_m[k] > 0 && s.wrist_side_max_m[1 - k] < -0.3); /* the named hand above the head */
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_PUNCH, seed), s = stats_of(c), cap = c->captions[0], side = side_of(cap);
        if (!strstr(cap, "both") && !(strstr(cap, "left") && strstr(cap, "right"))) {
            k = side > 0 ? 0 : 1;
            assert_true(s.reach_side_m[k] > 0.5 && s.reach_side_m[k] > s.reach_side_m[1 - k] + 0.2); /* the other in guard */
        }
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_THROW, seed), s = stats_of(c), side = side_of(c->captions[0]), k = side > 0 ? 0 : 1;
        assert_true(s.wrist_side_max_m[k] > 0 && s.wrist_side_max_m[1 - k] < 0 && s.forward_m > 0.05);
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_SIT_DOWN, seed), s = stats_of(c), cap = c->captions[0];
        int back_up = strstr(cap, "stand") || strstr(cap, "get") || strstr(cap, "rise");
        assert_true(s.drop_m > 0.3 && (back_up ? fabs(s.end_drop_m) < 0.05 : s.end_drop_m > 0.3) && s.travel_m < 0.5);
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_STAND_UP, seed), s = stats_of(c);
        assert_true(s.end_drop_m < -0.3 && s.rise_m > 0.3);
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_CROUCH, seed), s = stats_of(c);
        assert_true(s.drop_m > 0.38 && s.head_drop_m > 0.4 && s.travel_m < 0.3);
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_CRAWL, seed), s = stats_of(c), cap = c->captions[0];
        assert_true(strstr(cap, "back") ? s.forward_m < -0.4 : s.forward_m > 0.5);
        assert_true(fabs(s.turn_deg) < 20 && s.foot_max_m < 0.3);
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_SPIN, seed), s = stats_of(c), side = side_of(c->captions[0]);
        int turns = strstr(c->captions[0], "twice") ? 2 : 1;
        assert_true(side * s.turn_deg > 360 * turns * 0.88 && side * s.turn_deg < 360 * turns * 1.12 && s.travel_m < 0.3);
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_DANCE_STEP, seed), s = stats_of(c);
        assert_true(fabs(s.turn_deg) < 20 && s.hands_above_head_s > 0 && fabs(s.forward_m) < 0.3);
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_WALK_STOP_START, seed), s = stats_of(c);
        assert_true(s.forward_m > 1.5 && fabs(s.turn_deg) < 20);
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_CIRCLE, seed), s = stats_of(c), side = side_of(c->captions[0]);
        assert_true(side * s.turn_deg > 340); /* a whole circle, the named way (clockwise: about -360) */
        free(c);
        c = clip_of_v(SYNTH_V2, SYN_TURN, seed), s = stats_of(c), side = side_of(c->captions[0]);
        assert_true(side * s.turn_deg > 60);
        free(c);
    }
}

/* Rotating every joint about y by a and shifting it on the floor leaves every number unchanged. */
static void test_invariance(void **state)
{
    (void)state;
    synth_clip *c = clip_of(SYN_WALK_TURN, 7);
    motion_stats a = stats_of(c);
    const double ang = 2.1, ca = cos(ang), sa = sin(ang);
    for (int t = 0; t < c->T; t++)
        for (int j = 0; j < SYNTH_J; j++) {
            float *p = c->joints[t][j];
            double x = p[0], z = p[2];
            p[0] = (float)(ca * x + sa * z + 3.0);
            p[2] = (float)(-sa * x + ca * z - 1.5);
        }
    motion_stats b = stats_of(c);
    assert_true(fabs(a.travel_m - b.travel_m) < 1e-4 && fabs(a.forward_m - b.forward_m) < 1e-4);
    assert_true(fabs(a.sideways_m - b.sideways_m) < 1e-4 && fabs(a.turn_deg - b.turn_deg) < 1e-2);
    assert_true(fabs(a.path_m - b.path_m) < 1e-4 && a.rise_m == b.rise_m && a.foot_max_m == b.foot_max_m);
    for (int k = 0; k < 2; k++)
        assert_true(fabs(a.reach_side_m[k] - b.reach_side_m[k]) < 1e-4 && a.foot_side_max_m[k] == b.foot_side_max_m[k] &&
                    a.wrist_side_max_m[k] == b.wrist_side_max_m[k]);
    assert_true(a.end_drop_m == b.end_drop_m);
    free(c);
}

/* A hand-made motion with known numbers: the pelvis moves 2 m along the body's left in 2 s. */
static void test_known(void **state)
{
    (void)state;
    enum { T = 41 };
    static float j[T][22][3];
    for (int t = 0; t < T; t++) {
        for (int k = 0; k < 22; k++) j[t][k][1] = 1.0f;
        j[t][1][0] = 0.1f, j[t][2][0] = -0.1f;   /* left hip +x: facing +z */
        j[t][16][0] = 0.2f, j[t][17][0] = -0.2f;
        j[t][15][1] = 1.7f;
        j[t][10][1] = j[t][11][1] = 0.0f;
        for (int k = 0; k < 22; k++) j[t][k][0] += 2.0f * t / (T - 1);
    }
    motion_stats s;
    assert_int_equal(motion_describe(&s, &j[0][0][0], T, 22, 20.0), 0);
    assert_true(fabs(s.travel_m - 2.0) < 1e-6 && fabs(s.sideways_m - 2.0) < 1e-6 && fabs(s.forward_m) < 1e-6);
    assert_true(fabs(s.speed_mps - 2.0 / 2.05) < 1e-6 && fabs(s.turn_deg) < 1e-9);
    char line[256];
    motion_stats_summary(line, sizeof line, &s);
    assert_non_null(strstr(line, "to the left"));
    assert_int_equal(motion_describe(&s, &j[0][0][0], T, 21, 20.0), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_families),
        cmocka_unit_test(test_families_v2),
        cmocka_unit_test(test_invariance),
        cmocka_unit_test(test_known),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
