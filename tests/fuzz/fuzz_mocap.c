/* fuzz_mocap.c — libFuzzer target for the motion-capture parsers (ref/data/mocap.c):
 * asf_parse, amc_parse and bvh_parse.  The first input byte picks the mode
 * (byte % 5), the rest is the text:
 *   0  ASF alone;
 *   1  AMC against a fixed, valid 24-bone CMU-style skeleton built at start-up;
 *   2  ASF, a NUL byte, AMC: the AMC is parsed against the fuzzed skeleton when it parses;
 *   3  BVH, scale guessed from the rest pose (scale 0, what `mola import` does by default);
 *   4  BVH, scale 0.01 (centimetres).
 * Properties checked beyond "no crash, no leak, no UB" (ASan/UBSan):
 *  - a rejection records a one-line message naming the input (error convention)
 *    and returns no joints;
 *  - accepted motion has T >= 1 frames and every joint coordinate is finite.
 * fuzz-sources: ref/io/util.c ref/data/mocap.c */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "data/mocap.h"
#include "io/util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static const char *const tree[][2] = {
    { "root", "lhipjoint" }, { "lhipjoint", "lfemur" }, { "lfemur", "ltibia" }, { "ltibia", "lfoot" },
    { "lfoot", "ltoes" }, { "root", "rhipjoint" }, { "rhipjoint", "rfemur" }, { "rfemur", "rtibia" },
    { "rtibia", "rfoot" }, { "rfoot", "rtoes" }, { "root", "lowerback" }, { "lowerback", "upperback" },
    { "upperback", "thorax" }, { "thorax", "lowerneck" }, { "lowerneck", "upperneck" }, { "upperneck", "head" },
    { "thorax", "lclavicle" }, { "lclavicle", "lhumerus" }, { "lhumerus", "lradius" }, { "lradius", "lwrist" },
    { "thorax", "rclavicle" }, { "rclavicle", "rhumerus" }, { "rhumerus", "rradius" }, { "rradius", "rwrist" },
};
#define NTREE 24

static asf_skeleton fixed_skel;
static int fixed_ok;

/* the skeleton of mode 1: every bone with three rotational dofs */
static void build_fixed(void)
{
    static char buf[16384];
    size_t m = (size_t)snprintf(buf, sizeof buf, ":version 1.10\n:units\n  length 0.45\n  angle deg\n:root\n"
                                "  order TX TY TZ RX RY RZ\n  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n:bonedata\n");
    for (int i = 0; i < NTREE; i++)
        m += (size_t)snprintf(buf + m, sizeof buf - m,
                              "  begin\n    id %d\n    name %s\n    direction 0 %d 0\n    length 3\n"
                              "    axis 0 0 %d XYZ\n    dof rx ry rz\n  end\n",
                              i + 1, tree[i][1], i < 10 ? -1 : 1, i % 3 ? 20 : 0);
    m += (size_t)snprintf(buf + m, sizeof buf - m, ":hierarchy\n  begin\n");
    for (int i = 0; i < NTREE; i++) m += (size_t)snprintf(buf + m, sizeof buf - m, "    %s %s\n", tree[i][0], tree[i][1]);
    snprintf(buf + m, sizeof buf - m, "  end\n");
    fixed_ok = asf_parse(&fixed_skel, buf, strlen(buf), "fixed.asf") == 0;
    if (!fixed_ok) abort();
}

static void check_rejection(const char *name, const float *joints)
{
    const char *e = mola_last_error();
    if (!strstr(e, name)) abort();
    if (strchr(e, '\n')) abort();
    if (joints) abort();
}

static void check_motion(const float *j, int T)
{
    if (T < 1 || T > MOCAP_MAX_FRAMES) abort();
    for (long i = 0; i < (long)T * MOCAP_J * 3; i++)
        if (!isfinite(j[i])) abort();
}

static void run_amc(const asf_skeleton *s, const char *text, size_t n)
{
    float *j = NULL, *ends = NULL;
    int T = 0;
    mola_clear_error();
    if (amc_parse(&j, &ends, &T, s, text, n, "fuzz.amc") != 0) {
        check_rejection("fuzz.amc", j);
        free(ends);
        return;
    }
    check_motion(j, T);
    for (long i = 0; i < (long)T * (s->n_bones + 1) * 3; i++)
        if (!isfinite(ends[i])) abort();
    free(j), free(ends);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!fixed_ok) build_fixed();
    if (size < 1) return 0;
    const int mode = data[0] % 5;
    const char *text = (const char *)data + 1;
    const size_t n = size - 1;
    if (mode == 0 || mode == 2) {
        size_t na = n;
        const char *nul = memchr(text, 0, n);
        if (mode == 2 && nul) na = (size_t)(nul - text);
        asf_skeleton *s = malloc(sizeof *s);
        if (!s) return 0;
        mola_clear_error();
        if (asf_parse(s, text, na, "fuzz.asf") != 0) {
            check_rejection("fuzz.asf", NULL);
        } else if (mode == 2 && nul) {
            run_amc(s, nul + 1, n - na - 1);
        }
        free(s);
    } else if (mode == 1) {
        run_amc(&fixed_skel, text, n);
    } else {
        float *j = NULL;
        int T = 0;
        double fps = 0;
        mola_clear_error();
        if (bvh_parse(&j, &T, &fps, text, n, "fuzz.bvh", mode == 3 ? 0 : 0.01) != 0) {
            check_rejection("fuzz.bvh", j);
            return 0;
        }
        check_motion(j, T);
        if (!(fps > 0) || !isfinite(fps)) abort();
        free(j);
    }
    return 0;
}
