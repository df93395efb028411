/* cli.c — option parsing shared by every subcommand (see cli.h). */
#include "cli.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "io/util.h"

static int parse_value(const cli_opt *o, const char *v)
{
    char *end;
    if (o->kind == OPT_STR || o->kind == OPT_POS) {
        *(const char **)o->dst = v;
        return 0;
    }
    if (o->kind == OPT_INT) {
        errno = 0;
        long x = strtol(v, &end, 10);
        if (errno || end == v || *end || (double)x < o->lo || (double)x > o->hi) {
            mola_error("%s: '%s' is not an integer in [%.0f, %.0f]", o->name, v, o->lo, o->hi);
            return -1;
        }
        *(long *)o->dst = x;
        return 0;
    }
    errno = 0;
    double x = strtod(v, &end);
    if (errno || end == v || *end || !isfinite(x) || x < o->lo || x > o->hi) {
        mola_error("%s: '%s' is not a number in [%g, %g]", o->name, v, o->lo, o->hi);
        return -1;
    }
    *(double *)o->dst = x;
    return 0;
}

int cli_parse(int argc, char **argv, const cli_opt *opts, int nopts)
{
    char seen[64] = { 0 };
    int pos = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int found = -1;
        if (a[0] == '-' && a[1] == '-') {
            for (int k = 0; k < nopts; k++)
                if (opts[k].kind != OPT_POS && !strcmp(opts[k].name, a)) found = k;
            if (found < 0) {
                mola_error("unknown option %s", a);
                return -1;
            }
        } else {
            int p = 0;
            for (int k = 0; k < nopts; k++)
                if (opts[k].kind == OPT_POS && p++ == pos) found = k;
            if (found < 0) {
                mola_error("unexpected argument '%s'", a);
                return -1;
            }
            pos++;
            seen[found] = 1;
            if (parse_value(&opts[found], a)) return -1;
            continue;
        }
        if (found < 64 && seen[found]) {
            mola_error("%s given twice", a);
            return -1;
        }
        if (found < 64) seen[found] = 1;
        if (opts[found].kind == OPT_FLAG) {
            *(int *)opts[found].dst = 1;
            continue;
        }
        if (i + 1 >= argc) {
            mola_error("%s needs a value", a);
            return -1;
        }
        if (parse_value(&opts[found], argv[++i])) return -1;
    }
    for (int k = 0; k < nopts && k < 64; k++) {
        if (opts[k].required && !seen[k]) {
            mola_error("missing %s", opts[k].name);
            return -1;
        }
    }
    return 0;
}

const char *cli_default_model(void)
{
    static char path[4096 + 64];
    const char *env = getenv("MOLA_MODEL");
    if (env && *env) return env;
    char exe[4096];
    ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
    if (n <= 0) return "models/mola-small.safetensors";
    exe[n] = 0;
    char *slash = strrchr(exe, '/');
    if (slash) *slash = 0;
    snprintf(path, sizeof path, "%s/../models/mola-small.safetensors", exe);
    return path;
}
