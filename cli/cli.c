/* cli.c — option parsing shared by every subcommand (see cli.h). */
#include "cli.h"

#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "io/util.h"

const cli_command *cli_current;
static const char *cli_notes;

void cli_set_notes(const char *notes) { cli_notes = notes; }

static const char *kind_value(const cli_opt *o)
{
    switch (o->kind) {
    case OPT_INT: return " N";
    case OPT_FLOAT: return " X";
    case OPT_STR: return " V";
    default: return "";
    }
}

/* One option's line: name, value kind, range and the default (the variable's value before parsing). */
static void print_opt(FILE *f, const cli_opt *o)
{
    char head[64], tail[256] = "";
    snprintf(head, sizeof head, "%s%s", o->name, o->kind == OPT_POS ? "" : kind_value(o));
    size_t n = 0;
    if (o->kind == OPT_INT)
        n += (size_t)snprintf(tail, sizeof tail, "integer in [%.0f, %.0f], default %ld", o->lo, o->hi, *(long *)o->dst);
    else if (o->kind == OPT_FLOAT)
        n += (size_t)snprintf(tail, sizeof tail, "number in [%g, %g], default %g", o->lo, o->hi, *(double *)o->dst);
    else if (o->kind == OPT_FLAG)
        n += (size_t)snprintf(tail, sizeof tail, "flag, default off");
    else if (*(const char **)o->dst)
        n += (size_t)snprintf(tail, sizeof tail, "default %s", *(const char **)o->dst);
    else
        n += (size_t)snprintf(tail, sizeof tail, o->kind == OPT_POS ? "positional" : "no default");
    if (o->required && n < sizeof tail) n += (size_t)snprintf(tail + n, sizeof tail - n, ", required");
    fprintf(f, "  %-18s %s%s%s\n", head, tail, o->help ? ": " : "", o->help ? o->help : "");
}

void cli_print_help(FILE *f, const cli_opt *opts, int nopts)
{
    const char *name = cli_current ? cli_current->name : "COMMAND";
    fprintf(f, "usage: mola %s", name);
    for (int k = 0; k < nopts; k++) {
        const cli_opt *o = &opts[k];
        const int pos = o->kind == OPT_POS;
        fprintf(f, " %s%s%s%s", o->required ? "" : "[", o->name, pos ? "" : kind_value(o), o->required ? "" : "]");
    }
    fprintf(f, "\n");
    if (cli_current && cli_current->summary) fprintf(f, "  %s\n", cli_current->summary);
    fprintf(f, "\noptions:\n");
    for (int k = 0; k < nopts; k++) print_opt(f, &opts[k]);
    fprintf(f, "  %-18s flag: no progress on stderr (warnings and errors still print)\n", "--quiet");
    fprintf(f, "  %-18s this text\n", "--help, -h");
    if (cli_notes) fprintf(f, "\n%s", cli_notes);
    if (cli_current && cli_current->example) fprintf(f, "\nexample:\n  %s\n", cli_current->example);
}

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
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            cli_print_help(stdout, opts, nopts);
            fflush(stdout);
            exit(0);
        }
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

/* The folders cli_mkdir_out made, in the order made (main removes them when the command fails). */
#define CLI_MAX_MADE 32
static char *made_dirs[CLI_MAX_MADE];
static int n_made;

int cli_mkdir_out(const char *dir)
{
    char buf[4096];
    struct stat st;
    if (strlen(dir) >= sizeof buf) {
        mola_error("%s: path too long", dir);
        return -1;
    }
    snprintf(buf, sizeof buf, "%s", dir);
    for (char *p = buf + 1;; p++) {
        if (*p != '/' && *p != 0) continue;
        const char c = *p;
        *p = 0;
        if (stat(buf, &st) != 0 && n_made < CLI_MAX_MADE && mkdir(buf, 0777) == 0) made_dirs[n_made++] = strdup(buf);
        *p = c;
        if (c == 0) break;
    }
    return mola_mkdir_p(dir); /* the checks and messages of the shared helper */
}

void cli_remove_made_dirs(void)
{
    while (n_made > 0) { /* deepest first; rmdir removes a folder only when it is empty */
        char *d = made_dirs[--n_made];
        if (d) rmdir(d);
        free(d);
    }
}

int cli_check_caption(const char *text)
{
    if (!text) return 0;
    for (const char *p = text; *p; p++)
        if (!isspace((unsigned char)*p)) return 0;
    mola_error("--text: the caption is blank; give the words of the motion, e.g. --text \"a person walks forward\"");
    return -1;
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
