/* test_render.c — SVG pictures (ref/draw/render.h): well-formed XML, the expected
 * number of figures and frames, control markers, errors for bad input. */
#include <ctype.h>
#include <unistd.h>

#include "testutil.h"
#include "draw/render.h"
#include "data/synth.h"

/* Minimal XML check: every element closed in order, attributes quoted, no
 * stray '<' or '&', one root <svg>.  Returns the number of elements named
 * `count_name` (or -1 when malformed). */
static int xml_check(const char *s, const char *count_name, int *animates)
{
    char stack[64][32];
    int depth = 0, count = 0, roots = 0;
    *animates = 0;
    const char *p = s;
    if (!strncmp(p, "<?xml", 5)) {
        p = strstr(p, "?>");
        if (!p) return -1;
        p += 2;
    }
    while (*p) {
        if (*p == '&') {
            if (strncmp(p, "&lt;", 4) && strncmp(p, "&gt;", 4) && strncmp(p, "&amp;", 5) && strncmp(p, "&quot;", 6)) return -1;
            p++;
            continue;
        }
        if (*p == '>') return -1;
        if (*p != '<') { p++; continue; }
        p++;
        int closing = *p == '/';
        if (closing) p++;
        char name[32];
        int n = 0;
        while (isalnum((unsigned char)*p) && n < 31) name[n++] = *p++;
        name[n] = 0;
        if (!n) return -1;
        if (closing) {
            if (depth == 0 || strcmp(stack[depth - 1], name)) return -1;
            depth--;
            if (*p != '>') return -1;
            p++;
            continue;
        }
        /* attributes: name="value" */
        for (;;) {
            while (*p == ' ' || *p == '\n') p++;
            if (*p == '/' && p[1] == '>') { p += 2; break; }
            if (*p == '>') {
                if (depth == 64) return -1;
                if (depth == 0) roots++;
                snprintf(stack[depth++], 32, "%s", name);
                p++;
                break;
            }
            while (isalnum((unsigned char)*p) || *p == '-' || *p == ':') p++;
            if (*p++ != '=' || *p++ != '"') return -1;
            const char *q = strchr(p, '"');
            if (!q) return -1;
            for (const char *c = p; c < q; c++)
                if (*c == '<' || *c == '>') return -1;
            for (const char *c = p; c + 3 <= q; c++)
                if (!strncmp(c, "nan", 3) || !strncmp(c, "inf", 3)) return -1;
            p = q + 1;
        }
        if (!strcmp(name, count_name)) count++;
        if (!strcmp(name, "animate")) (*animates)++;
        if (depth == 0 && roots == 0 && strcmp(name, "svg")) return -1;
    }
    if (depth != 0 || roots != 1) return -1;
    return count;
}

static __attribute__((noinline)) char *slurp(const char *path)
{
    uint8_t *b = NULL;
    size_t n;
    int rc = mola_read_file(path, 1 << 26, &b, &n);
    assert_int_equal(rc, 0);
    return (char *)b;
}

static void test_filmstrip_and_animation(void **state)
{
    (void)state;
    synth_clip *c = malloc(sizeof *c);
    synth_make_family(c, SYNTH_V1, SYN_WALK, 12);
    char path[] = "/tmp/mola-render-XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    render_opts o = { 10, 0, "a <walk> & \"test\"", NULL, 0, 20 };
    assert_int_equal(render_svg(path, &c->joints[0][0][0], c->T, 22, &o), 0);
    char *svg = slurp(path);
    int anim;
    int lines = xml_check(svg, "polyline", &anim);
    int cells = (c->T - 1) / 10 + 1;
    /* five chains per figure, plus the trajectory */
    assert_int_equal(lines, 5 * cells + 1);
    assert_int_equal(anim, 0);
    assert_non_null(strstr(svg, "a &lt;walk&gt; &amp; &quot;test&quot;"));
    /* left and right legs in different colours */
    assert_non_null(strstr(svg, "#1f5fb4"));
    assert_non_null(strstr(svg, "#d62728"));
    free(svg);
    /* control markers: one target on the right wrist in frame 0 and 20 */
    float *ctl = calloc((size_t)c->T * 66, sizeof(float));
    for (int t = 0; t <= 20; t += 20)
        for (int k = 0; k < 3; k++) ctl[(t * 22 + 21) * 3 + k] = c->joints[t][21][k];
    o.control = ctl, o.n_control = c->T;
    assert_int_equal(render_svg(path, &c->joints[0][0][0], c->T, 22, &o), 0);
    svg = slurp(path);
    int crosses = 0;
    for (char *q = svg; (q = strstr(q, "#9b00c8")); q++) crosses++;
    assert_int_equal(crosses, 2 + 2); /* in the filmstrip (frames 0, 20) and the top view */
    free(svg);
    /* animated: one animate per chain with T frames, looping, and the head's two */
    o.animate = 1;
    assert_int_equal(render_svg(path, &c->joints[0][0][0], c->T, 22, &o), 0);
    svg = slurp(path);
    assert_true(xml_check(svg, "polyline", &anim) == 5);
    assert_int_equal(anim, 5 + 2); /* one per chain, and the head circle's cx and cy */
    assert_non_null(strstr(svg, "repeatCount=\"indefinite\""));
    char *v = strstr(svg, "values=\"");
    assert_non_null(v);
    int semis = 0;
    for (char *q = v + 8; *q != '"'; q++) semis += *q == ';';
    assert_int_equal(semis, c->T - 1);
    free(svg);
    free(ctl);
    unlink(path);
    free(c);
}

static void test_bad_input(void **state)
{
    (void)state;
    float j[2 * 22 * 3] = { 0 };
    char path[] = "/tmp/mola-render-bad-XXXXXX";
    int fd = mkstemp(path);
    close(fd);
    unlink(path);
    assert_int_equal(render_svg(path, j, 2, 23, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "23 joints"));
    j[5] = NAN;
    assert_int_equal(render_svg(path, j, 2, 22, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "not a finite"));
    j[5] = 0;
    assert_false(tu_exists(path));
    assert_int_equal(render_svg("/nonexistent-dir/x.svg", j, 2, 22, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "/nonexistent-dir/x.svg"));
    /* one frame and KIT's 21 joints are fine */
    assert_int_equal(render_svg(path, j, 1, 21, NULL), 0);
    unlink(path);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_filmstrip_and_animation),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
