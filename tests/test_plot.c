/* test_plot.c — the SVG plotter: well-formed output, the data where it should
 * be, and a clean failure (no file) when there is nothing to draw. */
#include <unistd.h>

#include "testutil.h"
#include "draw/plot.h"

static int count(const char *hay, const char *needle)
{
    int n = 0;
    for (const char *p = hay; (p = strstr(p, needle)); p++) n++;
    return n;
}

static void draws_series(void **state)
{
    char path[] = "/tmp/mola-plot-XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    float x[5] = { 0, 1, 2, 3, 4 }, y[5] = { 1, 2, NAN, 4, 5 }, y2[5] = { 5, 4, 3, 2, 1 };
    plot_series s[2] = { { "rising <a&b>", x, y, 5, NULL, 0 }, { "falling", x, y2, 5, "#123456", 2 } };
    plot_opts o = { "t", "x", "y", 0, 0, 0, 0, 0, 0, 0 };
    assert_int_equal(plot_svg(path, s, 2, &o), 0);
    uint8_t *buf;
    size_t n;
    assert_int_equal(mola_read_file(path, 1 << 20, &buf, &n), 0);
    const char *svg = (const char *)buf;
    assert_non_null(strstr(svg, "<svg"));
    assert_non_null(strstr(svg, "</svg>"));
    assert_int_equal(count(svg, "<polyline"), 1);       /* series 2 is dots only */
    assert_int_equal(count(svg, "fill=\"#123456\""), 5 + 1); /* 5 dots + the legend dot */
    assert_non_null(strstr(svg, "rising &lt;a&amp;b&gt;")); /* labels are escaped */
    /* the NaN point is skipped: the polyline has 4 points */
    const char *pl = strstr(svg, "points=\"");
    assert_non_null(pl);
    const char *end = strchr(pl + 8, '"');
    int commas = 0;
    for (const char *p = pl; p < end; p++) commas += *p == ',';
    assert_int_equal(commas, 4);
    free(buf);
    unlink(path);
}

static void nothing_to_plot(void **state)
{
    const char *path = "/tmp/mola-plot-empty.svg";
    unlink(path);
    float x[2] = { 0, 1 }, y[2] = { NAN, INFINITY };
    plot_series s[1] = { { "bad", x, y, 2, NULL, 0 } };
    plot_opts o = { 0 };
    assert_int_equal(plot_svg(path, s, 1, &o), -1);
    assert_non_null(strstr(mola_last_error(), path));
    assert_false(tu_exists(path));
    o.logy = 1;
    float yneg[2] = { -1, 0 };
    s[0].y = yneg;
    assert_int_equal(plot_svg(path, s, 1, &o), -1); /* log axis: no positive value */
}

int main(void)
{
    const struct CMUnitTest tests[] = { cmocka_unit_test(draws_series), cmocka_unit_test(nothing_to_plot) };
    return cmocka_run_group_tests_name("plot", tests, NULL, NULL);
}
