/* cmd_render.c — `mola render --joints J.npy --out F.svg [--animate]
 * [--every k] [--title "..."] [--control C.npy]`: a filmstrip (or an
 * animated SVG) of a (T, J, 3) joint array (ref/draw/render.h). */
#include <stdint.h>
#include <stdio.h>

#include "io/io.h"
#include "draw/render.h"
#include "io/util.h"
#include "cli.h"

/* (T, J, 3) or (1, T, J, 3) -> T, J; anything else is an error naming path. */
static int joints_shape(const tensor *t, const char *path, const char *what, int *T, int *J)
{
    int off = t->ndim == 4 && t->shape[0] == 1 ? 1 : 0;
    if (t->ndim - off != 3 || t->shape[off + 2] != 3 || (t->shape[off + 1] != 22 && t->shape[off + 1] != 21) ||
        t->shape[off] < 1 || t->shape[off] > 100000) {
        char s[128] = "";
        int n = 0;
        for (int i = 0; i < t->ndim; i++) n += snprintf(s + n, sizeof s - n, "%s%lld", i ? ", " : "", (long long)t->shape[i]);
        mola_error("%s: %s has shape (%s), expected (T, 22, 3) or (T, 21, 3)", path, what, s);
        return -1;
    }
    *T = (int)t->shape[off];
    *J = (int)t->shape[off + 1];
    return 0;
}

int cmd_render(int argc, char **argv)
{
    const char *jpath = NULL, *out = NULL, *title = NULL, *cpath = NULL;
    int animate = 0;
    long every = 0;
    cli_opt opts[] = {
        { "--joints", OPT_STR, &jpath, 0, 0, 1, NULL },  { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--animate", OPT_FLAG, &animate, 0, 0, 0, NULL }, { "--every", OPT_INT, &every, 1, 10000, 0, NULL },
        { "--title", OPT_STR, &title, 0, 0, 0, NULL },   { "--control", OPT_STR, &cpath, 0, 0, 0, NULL },
    };
    if (cli_parse(argc, argv, opts, 6)) return 2;
    tensor j = { 0 }, c = { 0 };
    int T, J, rc = 2;
    if (npy_read_f32(jpath, &j, 3, 4)) return 2;
    if (joints_shape(&j, jpath, "joints", &T, &J)) goto done;
    render_opts o = { (int)every, animate, title, NULL, 0, 20 };
    if (cpath) {
        int N, Jc;
        if (npy_read_f32(cpath, &c, 3, 4)) goto done;
        if (joints_shape(&c, cpath, "control", &N, &Jc)) goto done;
        if (Jc != J) {
            mola_error("%s: control has %d joints, the motion %d", cpath, Jc, J);
            goto done;
        }
        o.control = c.data, o.n_control = N;
    }
    if (render_svg(out, j.data, T, J, &o)) goto done;
    rc = 0;
done:
    tensor_free(&j);
    tensor_free(&c);
    return rc;
}
