/* mocap.c — ASF/AMC and BVH readers, forward kinematics, the 22-joint
 * mapping and resampling (see mocap.h). */
#include "mocap.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "io/util.h"

#define PI 3.14159265358979323846
#define MAX_VALUE 1e7 /* any number beyond this in a mocap file is an error */

/* ---- 3x3 helpers (row major, double) ---------------------------------- */

static void mat_mul(double *o, const double *a, const double *b)
{
    double r[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    memcpy(o, r, sizeof r);
}
static void mat_vec(double *o, const double *a, const double *v)
{
    double r[3];
    for (int i = 0; i < 3; i++) r[i] = a[3 * i] * v[0] + a[3 * i + 1] * v[1] + a[3 * i + 2] * v[2];
    memcpy(o, r, sizeof r);
}
static void mat_id(double *m)
{
    memset(m, 0, 9 * sizeof *m);
    m[0] = m[4] = m[8] = 1;
}
static void mat_t(double *o, const double *a)
{
    double r[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) r[3 * i + j] = a[3 * j + i];
    memcpy(o, r, sizeof r);
}
/* rotation about axis 0 x, 1 y, 2 z by a radians */
static void mat_axis(double *m, int axis, double a)
{
    double c = cos(a), s = sin(a);
    mat_id(m);
    int i = (axis + 1) % 3, j = (axis + 2) % 3;
    m[3 * i + i] = c, m[3 * i + j] = -s, m[3 * j + i] = s, m[3 * j + j] = c;
}
/* R = R_{o[2]} R_{o[1]} R_{o[0]} : fixed axes, the first in `order` applied first */
static void mat_euler(double *m, const int order[3], const double ang[3] /* by axis x,y,z, radians */)
{
    double r[9];
    mat_id(m);
    for (int k = 0; k < 3; k++) {
        mat_axis(r, order[k], ang[order[k]]);
        mat_mul(m, r, m);
    }
}

/* ---- line reading ----------------------------------------------------- */

typedef struct {
    const char *p, *end;
    int line;
    const char *name;
} reader;

/* Next line into buf (trimmed); 0 at end of text, -1 when too long. */
static int next_line(reader *r, char *buf, size_t n)
{
    if (r->p >= r->end) return 0;
    const char *e = memchr(r->p, '\n', (size_t)(r->end - r->p));
    if (!e) e = r->end;
    size_t len = (size_t)(e - r->p);
    r->line++;
    const char *s = r->p;
    r->p = e < r->end ? e + 1 : e;
    while (len && isspace((unsigned char)*s)) s++, len--;
    while (len && isspace((unsigned char)s[len - 1])) len--;
    if (len >= n) {
        mola_error("%s: line %d: longer than %zu bytes", r->name, r->line, n - 1);
        return -1;
    }
    memcpy(buf, s, len);
    buf[len] = 0;
    for (size_t i = 0; i < len; i++)
        if (buf[i] == 0 || (unsigned char)buf[i] < 9) {
            mola_error("%s: line %d: binary data", r->name, r->line);
            return -1;
        }
    return 1;
}

/* Split buf in place into at most max tokens; returns the count (max + 1 if more). */
static int split(char *buf, char **tok, int max)
{
    int n = 0;
    char *s = buf;
    while (*s) {
        while (*s && isspace((unsigned char)*s)) s++;
        if (!*s) break;
        if (n == max) return max + 1;
        tok[n++] = s;
        while (*s && !isspace((unsigned char)*s)) s++;
        if (*s) *s++ = 0;
    }
    return n;
}

static int parse_num(const char *s, double *out, const reader *r, const char *what)
{
    char *e;
    errno = 0;
    double v = strtod(s, &e);
    if (e == s || *e || !isfinite(v) || fabs(v) > MAX_VALUE) {
        mola_error("%s: line %d: %s '%.40s' is not a finite number of magnitude <= 1e7", r->name, r->line, what, s);
        return -1;
    }
    *out = v;
    return 0;
}

static int axis_order(const char *s, int order[3])
{
    if (strlen(s) != 3) return -1;
    int seen = 0;
    for (int k = 0; k < 3; k++) {
        int c = toupper((unsigned char)s[k]);
        if (c < 'X' || c > 'Z') return -1;
        order[k] = c - 'X';
        seen |= 1 << order[k];
    }
    return seen == 7 ? 0 : -1;
}

/* ---- ASF ---------------------------------------------------------------- */

static int find_bone(const asf_skeleton *s, const char *name)
{
    for (int i = 0; i < s->n_bones; i++)
        if (!strcmp(s->bones[i].name, name)) return i;
    return -1;
}

/* The parser's state between lines. */
typedef struct {
    asf_skeleton *s;
    reader r;
    const char *name;
    enum { SEC_NONE, SEC_UNITS, SEC_ROOT, SEC_BONEDATA, SEC_HIER, SEC_SKIP } sec;
    int in_bone, in_hier, got_bones, got_hier;
    double length_unit;
    int root_axis[3];
    double root_ori[3];
    asf_bone *b;        /* the bone of the open begin/end block */
    double axis_ang[3]; /* its axis angles, order and which fields it had */
    int axis_ord[3], has_dir, has_len;
} asf_state;

#define ASF_FAIL(...)                                                                                              \
    do {                                                                                                               \
        mola_error(__VA_ARGS__);                                                                                       \
        return -1;                                                                                                     \
    } while (0)

/* ":units": length (inches per unit) and angle (deg or rad). */
static int asf_units(asf_state *st, char **tok, int nt)
{
    if (nt < 2) return 0;
    if (!strcmp(tok[0], "length")) {
        if (parse_num(tok[1], &st->length_unit, &st->r, "length unit")) return -1;
        if (!(st->length_unit > 1e-6)) ASF_FAIL("%s: line %d: length unit must be positive", st->name, st->r.line);
    } else if (!strcmp(tok[0], "angle")) {
        if (!strcmp(tok[1], "deg")) st->s->degrees = 1;
        else if (!strcmp(tok[1], "rad")) st->s->degrees = 0;
        else ASF_FAIL("%s: line %d: angle unit '%.20s' (expected deg or rad)", st->name, st->r.line, tok[1]);
    }
    return 0;
}

/* ":root": the channel order, the axis order, position and orientation. */
static int asf_root(asf_state *st, char **tok, int nt)
{
    static const char *const root_names[6] = { "TX", "TY", "TZ", "RX", "RY", "RZ" };
    asf_skeleton *s = st->s;
    if (!strcmp(tok[0], "order")) {
        if (nt != 7) ASF_FAIL("%s: line %d: root order needs 6 channels", st->name, st->r.line);
        int seen = 0;
        for (int k = 0; k < 6; k++) {
            int c = -1;
            for (int q = 0; q < 6; q++)
                if (!strcasecmp(tok[1 + k], root_names[q])) c = q;
            if (c < 0 || (seen >> c & 1))
                ASF_FAIL("%s: line %d: bad root channel '%.20s'", st->name, st->r.line, tok[1 + k]);
            seen |= 1 << c;
            s->root_order[k] = c;
        }
    } else if (!strcmp(tok[0], "axis")) {
        if (nt != 2 || axis_order(tok[1], st->root_axis))
            ASF_FAIL("%s: line %d: root axis must be a permutation of XYZ", st->name, st->r.line);
    } else if (!strcmp(tok[0], "position") || !strcmp(tok[0], "orientation")) {
        if (nt != 4) ASF_FAIL("%s: line %d: root %s needs 3 numbers", st->name, st->r.line, tok[0]);
        double *dst = tok[0][0] == 'p' ? s->root_pos : st->root_ori;
        for (int k = 0; k < 3; k++)
            if (parse_num(tok[1 + k], &dst[k], &st->r, tok[0])) return -1;
    }
    return 0;
}

/* "begin" of a bone block. */
static int asf_bone_begin(asf_state *st)
{
    asf_skeleton *s = st->s;
    if (st->in_bone) ASF_FAIL("%s: line %d: 'begin' inside a bone block", st->name, st->r.line);
    if (s->n_bones == MOCAP_MAX_BONES)
        ASF_FAIL("%s: line %d: more than %d bones", st->name, st->r.line, MOCAP_MAX_BONES);
    st->b = &s->bones[s->n_bones];
    memset(st->b, 0, sizeof *st->b);
    st->b->parent = -2;
    st->in_bone = 1, st->has_dir = st->has_len = 0;
    memset(st->axis_ang, 0, sizeof st->axis_ang);
    st->axis_ord[0] = 0, st->axis_ord[1] = 1, st->axis_ord[2] = 2;
    return 0;
}

/* "end" of a bone block: a unit direction, the axis rotation C and its inverse. */
static int asf_bone_end(asf_state *st)
{
    asf_bone *b = st->b;
    if (!b->name[0] || !st->has_dir || !st->has_len)
        ASF_FAIL("%s: line %d: bone block without name, direction or length", st->name, st->r.line);
    double d = sqrt(b->dir[0] * b->dir[0] + b->dir[1] * b->dir[1] + b->dir[2] * b->dir[2]);
    if (d < 1e-9 && b->length > 0)
        ASF_FAIL("%s: line %d: bone '%s' has a zero direction", st->name, st->r.line, b->name);
    for (int k = 0; k < 3 && d >= 1e-9; k++) b->dir[k] /= d;
    for (int k = 0; k < 3; k++) st->axis_ang[k] *= st->s->degrees ? PI / 180 : 1;
    mat_euler(b->C, st->axis_ord, st->axis_ang);
    mat_t(b->Cinv, b->C);
    st->s->n_bones++;
    st->in_bone = 0;
    return 0;
}

/* "dof rx ry rz" (a subset, possibly over several lines; ndof stays <= 3). */
static int asf_bone_dof(asf_state *st, char **tok, int nt)
{
    asf_bone *b = st->b;
    if (nt < 2 || nt > 4) ASF_FAIL("%s: line %d: dof needs 1 to 3 of rx ry rz", st->name, st->r.line);
    int seen = 0;
    for (int k = 0; k < b->ndof; k++) seen |= 1 << b->dof[k];
    for (int k = 1; k < nt; k++) {
        int a = !strcmp(tok[k], "rx") ? 0 : !strcmp(tok[k], "ry") ? 1 : !strcmp(tok[k], "rz") ? 2 : -1;
        if (a < 0 || (seen >> a & 1))
            ASF_FAIL("%s: line %d: unsupported or repeated dof '%.20s' (rx, ry, rz only)", st->name, st->r.line,
                     tok[k]);
        seen |= 1 << a;
        b->dof[b->ndof++] = a;
    }
    return 0;
}

/* A field of the open bone block: name, direction, length, axis, dof; id,
 * limits and their continuation lines "(lo hi)" are ignored. */
static int asf_bone_field(asf_state *st, char **tok, int nt)
{
    asf_bone *b = st->b;
    if (!strcmp(tok[0], "name")) {
        if (nt != 2 || strlen(tok[1]) >= sizeof b->name || !strcmp(tok[1], "root"))
            ASF_FAIL("%s: line %d: bad bone name", st->name, st->r.line);
        if (find_bone(st->s, tok[1]) >= 0)
            ASF_FAIL("%s: line %d: bone '%s' defined twice", st->name, st->r.line, tok[1]);
        strcpy(b->name, tok[1]);
    } else if (!strcmp(tok[0], "direction")) {
        if (nt != 4) ASF_FAIL("%s: line %d: direction needs 3 numbers", st->name, st->r.line);
        for (int k = 0; k < 3; k++)
            if (parse_num(tok[1 + k], &b->dir[k], &st->r, "direction")) return -1;
        st->has_dir = 1;
    } else if (!strcmp(tok[0], "length")) {
        double L;
        if (nt != 2 || parse_num(tok[1], &L, &st->r, "length")) {
            if (nt != 2) mola_error("%s: line %d: length needs 1 number", st->name, st->r.line);
            return -1;
        }
        if (L < 0) ASF_FAIL("%s: line %d: negative bone length", st->name, st->r.line);
        b->length = L; /* scaled once the units are known */
        st->has_len = 1;
    } else if (!strcmp(tok[0], "axis")) {
        if (nt != 5 || axis_order(tok[4], st->axis_ord))
            ASF_FAIL("%s: line %d: axis needs 3 angles and an order like XYZ", st->name, st->r.line);
        for (int k = 0; k < 3; k++)
            if (parse_num(tok[1 + k], &st->axis_ang[k], &st->r, "axis angle")) return -1;
    } else if (!strcmp(tok[0], "dof")) {
        return asf_bone_dof(st, tok, nt);
    }
    return 0;
}

/* ":bonedata": begin / fields / end of each bone. */
static int asf_bonedata(asf_state *st, char **tok, int nt)
{
    if (!strcmp(tok[0], "begin")) return asf_bone_begin(st);
    if (!st->in_bone)
        ASF_FAIL("%s: line %d: '%.20s' outside a bone's begin/end block", st->name, st->r.line, tok[0]);
    if (!strcmp(tok[0], "end")) return asf_bone_end(st);
    return asf_bone_field(st, tok, nt);
}

/* ":hierarchy": "PARENT CHILD..." lines between begin and end. */
static int asf_hierarchy(asf_state *st, char **tok, int nt)
{
    asf_skeleton *s = st->s;
    if (!strcmp(tok[0], "begin") || !strcmp(tok[0], "end")) {
        st->in_hier = tok[0][0] == 'b';
        return 0;
    }
    if (!st->in_hier) return 0;
    int parent = -1;
    if (strcmp(tok[0], "root") != 0) {
        parent = find_bone(s, tok[0]);
        if (parent < 0)
            ASF_FAIL("%s: line %d: unknown bone '%.32s' in the hierarchy", st->name, st->r.line, tok[0]);
    }
    for (int k = 1; k < nt; k++) {
        int c = find_bone(s, tok[k]);
        if (c < 0) ASF_FAIL("%s: line %d: unknown bone '%.32s' in the hierarchy", st->name, st->r.line, tok[k]);
        if (s->bones[c].parent != -2 || c == parent)
            ASF_FAIL("%s: line %d: bone '%s' given a second parent", st->name, st->r.line, tok[k]);
        s->bones[c].parent = parent;
    }
    return 0;
}

/* One line: a section keyword, or a line of the current section. */
static int asf_line(asf_state *st, char **tok, int nt)
{
    if (tok[0][0] == ':') {
        if (st->in_bone)
            ASF_FAIL("%s: line %d: '%s' inside a bone's begin/end block", st->name, st->r.line, tok[0]);
        if (!strcmp(tok[0], ":units")) st->sec = SEC_UNITS;
        else if (!strcmp(tok[0], ":root")) st->sec = SEC_ROOT;
        else if (!strcmp(tok[0], ":bonedata")) st->sec = SEC_BONEDATA, st->got_bones = 1;
        else if (!strcmp(tok[0], ":hierarchy")) st->sec = SEC_HIER, st->got_hier = 1;
        else st->sec = SEC_SKIP; /* :version, :name, :documentation, ... */
        return 0;
    }
    switch (st->sec) {
    case SEC_UNITS: return asf_units(st, tok, nt);
    case SEC_ROOT: return asf_root(st, tok, nt);
    case SEC_BONEDATA: return asf_bonedata(st, tok, nt);
    case SEC_HIER: return asf_hierarchy(st, tok, nt);
    default: return 0;
    }
}

/* After the last line: the units applied (metres, radians), the root's
 * rotation, the parent-before-child order from the root (which also rejects
 * cycles and orphans), the bone lengths checked. */
static int asf_finish(asf_state *st)
{
    asf_skeleton *s = st->s;
    const char *name = st->name;
    if (st->in_bone) ASF_FAIL("%s: truncated inside a bone block", name);
    if (!st->got_bones || !st->got_hier || s->n_bones == 0)
        ASF_FAIL("%s: not an ASF skeleton (no :bonedata or :hierarchy)", name);
    s->scale = 0.0254 / st->length_unit;
    for (int k = 0; k < 3; k++) s->root_pos[k] *= s->scale, st->root_ori[k] *= s->degrees ? PI / 180 : 1;
    mat_euler(s->root_C, st->root_axis, st->root_ori);
    mat_t(s->root_Cinv, s->root_C);
    int placed[MOCAP_MAX_BONES] = { 0 };
    s->n_order = 0;
    for (int pass = 0; pass < s->n_bones && s->n_order < s->n_bones; pass++)
        for (int i = 0; i < s->n_bones; i++) {
            int p = s->bones[i].parent;
            if (!placed[i] && (p == -1 || (p >= 0 && placed[p]))) placed[i] = 1, s->order[s->n_order++] = i;
        }
    if (s->n_order != s->n_bones)
        for (int i = 0; i < s->n_bones; i++)
            if (!placed[i]) ASF_FAIL("%s: bone '%s' is not connected to the root", name, s->bones[i].name);
    for (int i = 0; i < s->n_bones; i++) {
        s->bones[i].length *= s->scale;
        if (s->bones[i].length > 10)
            ASF_FAIL("%s: bone '%s' is %.1f m long", name, s->bones[i].name, s->bones[i].length);
    }
    return 0;
}

int asf_parse(asf_skeleton *s, const char *text, size_t n, const char *name)
{
    memset(s, 0, sizeof *s);
    asf_state st;
    memset(&st, 0, sizeof st);
    st.s = s;
    st.r = (reader){ text, text + n, 0, name };
    st.name = name;
    st.length_unit = 0.45;
    st.root_axis[1] = 1, st.root_axis[2] = 2;
    st.axis_ord[1] = 1, st.axis_ord[2] = 2;
    s->degrees = 1;
    for (int k = 0; k < 6; k++) s->root_order[k] = k;
    for (int k = 0; k < MOCAP_MAX_BONES; k++) s->bones[k].parent = -2; /* -2: no parent seen yet */
    char buf[1024], *tok[16];
    int rc;
    while ((rc = next_line(&st.r, buf, sizeof buf)) > 0) {
        if (!buf[0] || buf[0] == '#') continue;
        int nt = split(buf, tok, 15);
        if (nt > 15) {
            mola_error("%s: line %d: too many fields", name, st.r.line);
            return -1;
        }
        if (asf_line(&st, tok, nt)) return -1;
    }
    if (rc < 0) return -1;
    return asf_finish(&st);
}
#undef ASF_FAIL

/* ---- AMC + forward kinematics -------------------------------------- */

/* Where each of the 22 joints sits: bone b's start (= its parent's end), or
 * the middle of bone b when mid is set. */
typedef struct {
    const char *bone;
    int mid;
} joint_src;
static const joint_src cmu_map[MOCAP_J] = {
    { "root", 0 },      { "lfemur", 0 },    { "rfemur", 0 },    { "upperback", 0 }, { "ltibia", 0 },
    { "rtibia", 0 },    { "thorax", 0 },    { "lfoot", 0 },     { "rfoot", 0 },     { "lowerneck", 0 },
    { "ltoes", 0 },     { "rtoes", 0 },     { "upperneck", 0 }, { "lclavicle", 1 }, { "rclavicle", 1 },
    { "head", 0 },      { "lhumerus", 0 },  { "rhumerus", 0 },  { "lradius", 0 },   { "rradius", 0 },
    { "lwrist", 0 },    { "rwrist", 0 },
};

static void fk_frame(const asf_skeleton *s, const double root[6], double vals[][3], double ends[][3],
                     double starts[][3], double rootpos[3])
{
    double R[MOCAP_MAX_BONES][9], Rroot[9], M[9], ang[3];
    int xyz[3] = { 0, 1, 2 };
    double k = s->degrees ? PI / 180 : 1;
    for (int a = 0; a < 3; a++) rootpos[a] = s->root_pos[a] + root[a] * s->scale;
    for (int a = 0; a < 3; a++) ang[a] = root[3 + a] * k;
    mat_euler(M, xyz, ang);
    mat_mul(Rroot, s->root_C, M);
    mat_mul(Rroot, Rroot, s->root_Cinv);
    for (int q = 0; q < s->n_order; q++) {
        int i = s->order[q];
        const asf_bone *b = &s->bones[i];
        for (int a = 0; a < 3; a++) ang[a] = vals[i][a] * k;
        mat_euler(M, xyz, ang); /* M = Rz Ry Rx, missing dofs zero */
        double L[9], d[3], v[3] = { b->dir[0] * b->length, b->dir[1] * b->length, b->dir[2] * b->length };
        mat_mul(L, b->C, M);
        mat_mul(L, L, b->Cinv);
        const double *P = b->parent < 0 ? Rroot : R[b->parent];
        const double *st = b->parent < 0 ? rootpos : ends[b->parent];
        mat_mul(R[i], P, L);
        mat_vec(d, R[i], v);
        for (int a = 0; a < 3; a++) starts[i][a] = st[a], ends[i][a] = st[a] + d[a];
    }
}

int amc_parse(float **joints_out, float **ends_out, int *T_out, const asf_skeleton *s, const char *text, size_t n,
              const char *name)
{
    *joints_out = NULL;
    if (ends_out) *ends_out = NULL;
    *T_out = 0;
    int src[MOCAP_J];
    for (int j = 0; j < MOCAP_J; j++) {
        src[j] = !strcmp(cmu_map[j].bone, "root") ? -1 : find_bone(s, cmu_map[j].bone);
        if (j > 0 && src[j] < 0) {
            mola_error("%s: the skeleton has no bone '%s' (needed for the 22-joint mapping)", name, cmu_map[j].bone);
            return -1;
        }
    }
    reader r = { text, text + n, 0, name };
    char buf[4096], *tok[16];
    double vals[MOCAP_MAX_BONES][3], root[6];
    int have[MOCAP_MAX_BONES + 1];
    int frame = -1, frame_no = 0, cap = 0, T = 0, rc, nb = s->n_bones;
    float *J = NULL, *E = NULL;
    for (;;) {
        rc = next_line(&r, buf, sizeof buf);
        if (rc < 0) goto fail;
        int nt = 0;
        if (rc > 0) {
            if (!buf[0] || buf[0] == '#' || buf[0] == ':') continue;
            nt = split(buf, tok, 15);
            if (nt > 15) {
                mola_error("%s: line %d: too many values", name, r.line);
                goto fail;
            }
        }
        int is_frame = rc > 0 && nt == 1 && isdigit((unsigned char)tok[0][0]);
        if (rc == 0 || is_frame) {
            if (frame >= 0) { /* close the previous frame */
                if (!have[nb]) {
                    mola_error("%s: frame %d has no root line (truncated file?)", name, frame_no);
                    goto fail;
                }
                for (int i = 0; i < nb; i++)
                    if (s->bones[i].ndof && !have[i]) {
                        mola_error("%s: frame %d is missing bone '%s' (truncated file?)", name, frame_no, s->bones[i].name);
                        goto fail;
                    }
                if (T == cap) {
                    if (cap >= MOCAP_MAX_FRAMES) {
                        mola_error("%s: more than %d frames", name, MOCAP_MAX_FRAMES);
                        goto fail;
                    }
                    cap = cap ? cap * 2 : 1024;
                    float *nj = realloc(J, sizeof(float) * (size_t)cap * MOCAP_J * 3);
                    if (!nj) goto oom;
                    J = nj;
                    if (ends_out) {
                        float *ne = realloc(E, sizeof(float) * (size_t)cap * (nb + 1) * 3);
                        if (!ne) goto oom;
                        E = ne;
                    }
                }
                double ends[MOCAP_MAX_BONES][3], starts[MOCAP_MAX_BONES][3], rp[3];
                fk_frame(s, root, vals, ends, starts, rp);
                for (int j = 0; j < MOCAP_J; j++) {
                    float *o = J + ((size_t)T * MOCAP_J + j) * 3;
                    for (int a = 0; a < 3; a++) {
                        double v = src[j] < 0 ? rp[a]
                                   : cmu_map[j].mid ? 0.5 * (starts[src[j]][a] + ends[src[j]][a])
                                                    : starts[src[j]][a];
                        o[a] = (float)v;
                    }
                }
                if (E) {
                    float *o = E + (size_t)T * (nb + 1) * 3;
                    for (int a = 0; a < 3; a++) o[a] = (float)rp[a];
                    for (int i = 0; i < nb; i++)
                        for (int a = 0; a < 3; a++) o[3 * (i + 1) + a] = (float)ends[i][a];
                }
                T++;
            }
            if (rc == 0) break;
            char *e;
            long fn = strtol(tok[0], &e, 10);
            if (*e || fn < 0 || fn > 100000000) {
                mola_error("%s: line %d: bad frame number '%.20s'", name, r.line, tok[0]);
                goto fail;
            }
            frame_no = (int)fn;
            frame++;
            memset(vals, 0, sizeof vals);
            memset(root, 0, sizeof root);
            memset(have, 0, sizeof have);
            continue;
        }
        if (frame < 0) {
            mola_error("%s: line %d: bone values before the first frame number", name, r.line);
            goto fail;
        }
        if (!strcmp(tok[0], "root")) {
            if (have[nb] || nt != 7) {
                mola_error("%s: line %d: %s", name, r.line, have[nb] ? "root given twice in a frame" : "root needs 6 values");
                goto fail;
            }
            for (int k = 0; k < 6; k++) {
                double v;
                if (parse_num(tok[1 + k], &v, &r, "value")) goto fail;
                root[s->root_order[k]] = v;
            }
            have[nb] = 1;
            continue;
        }
        int b = find_bone(s, tok[0]);
        if (b < 0) {
            mola_error("%s: line %d: unknown bone '%.32s'", name, r.line, tok[0]);
            goto fail;
        }
        if (have[b]) {
            mola_error("%s: line %d: bone '%s' given twice in frame %d", name, r.line, tok[0], frame_no);
            goto fail;
        }
        if (nt - 1 != s->bones[b].ndof) {
            mola_error("%s: line %d: bone '%s' has %d values, expected %d", name, r.line, tok[0], nt - 1, s->bones[b].ndof);
            goto fail;
        }
        for (int k = 0; k < s->bones[b].ndof; k++)
            if (parse_num(tok[1 + k], &vals[b][s->bones[b].dof[k]], &r, "value")) goto fail;
        have[b] = 1;
    }
    if (T == 0) {
        mola_error("%s: no frames", name);
        goto fail;
    }
    *joints_out = J;
    if (ends_out) *ends_out = E;
    *T_out = T;
    return 0;
oom:
    mola_error("%s: out of memory", name);
fail:
    free(J);
    free(E);
    return -1;
}

int mocap_read_asf_amc(const char *asf_path, const char *amc_path, float **joints, float **bone_ends, int *T,
                       asf_skeleton *skel_out)
{
    uint8_t *a = NULL, *m = NULL;
    size_t na, nm;
    asf_skeleton *s = malloc(sizeof *s);
    int rc = -1;
    *joints = NULL;
    if (!s) {
        mola_error("out of memory");
        return -1;
    }
    if (mola_read_file(asf_path, 1 << 24, &a, &na)) goto done;
    if (asf_parse(s, (const char *)a, na, asf_path)) goto done;
    if (mola_read_file(amc_path, (size_t)1 << 31, &m, &nm)) goto done;
    if (amc_parse(joints, bone_ends, T, s, (const char *)m, nm, amc_path)) goto done;
    if (skel_out) *skel_out = *s;
    rc = 0;
done:
    free(a);
    free(m);
    free(s);
    return rc;
}

/* ---- BVH ------------------------------------------------------------- */

#define BVH_MAX_JOINTS 512
#define BVH_MAX_DEPTH 64

typedef struct {
    char name[64];
    int parent;
    double offset[3];
    int nch, ch0;     /* channels: count, index of the first in a frame */
    int ch[6];        /* 0..2 X/Y/Z position, 3..5 X/Y/Z rotation */
    int first_child;
} bvh_joint;

typedef struct {
    const char *p, *end;
    int line;
    const char *name;
    char tok[128];
    bvh_joint *j;
    int n, nch;
} bvh_reader;

/* Next whitespace-separated token into br->tok; 0 at end, -1 if too long. */
static int bvh_tok(bvh_reader *br)
{
    while (br->p < br->end && isspace((unsigned char)*br->p)) {
        if (*br->p == '\n') br->line++;
        br->p++;
    }
    if (br->p >= br->end) {
        br->tok[0] = 0;
        return 0;
    }
    size_t n = 0;
    while (br->p < br->end && !isspace((unsigned char)*br->p)) {
        if (n + 1 >= sizeof br->tok) {
            mola_error("%s: line %d: token longer than %zu bytes", br->name, br->line + 1, sizeof br->tok - 1);
            return -1;
        }
        br->tok[n++] = *br->p++;
    }
    br->tok[n] = 0;
    return 1;
}

static int bvh_expect(bvh_reader *br, const char *want)
{
    int rc = bvh_tok(br);
    if (rc < 0) return -1;
    if (rc == 0 || strcmp(br->tok, want) != 0) {
        mola_error("%s: line %d: expected '%s', found '%.40s'", br->name, br->line + 1, want, rc ? br->tok : "end of file");
        return -1;
    }
    return 0;
}

static int bvh_number(bvh_reader *br, double *v)
{
    int rc = bvh_tok(br);
    if (rc <= 0) {
        if (rc == 0) mola_error("%s: line %d: unexpected end of file (truncated?)", br->name, br->line + 1);
        return -1;
    }
    reader r = { 0, 0, br->line + 1, br->name };
    return parse_num(br->tok, v, &r, "value");
}

/* JOINT/ROOT body after its name; or End Site body when name is NULL. */
static int bvh_block(bvh_reader *br, int parent, int depth, int end_site)
{
    if (depth > BVH_MAX_DEPTH) {
        mola_error("%s: line %d: hierarchy deeper than %d", br->name, br->line + 1, BVH_MAX_DEPTH);
        return -1;
    }
    int me = -1;
    if (!end_site) {
        if (br->n == BVH_MAX_JOINTS) {
            mola_error("%s: line %d: more than %d joints", br->name, br->line + 1, BVH_MAX_JOINTS);
            return -1;
        }
        me = br->n++;
        bvh_joint *j = &br->j[me];
        memset(j, 0, sizeof *j);
        j->parent = parent;
        j->first_child = -1;
        if (bvh_tok(br) <= 0) {
            mola_error("%s: line %d: joint without a name", br->name, br->line + 1);
            return -1;
        }
        snprintf(j->name, sizeof j->name, "%.63s", br->tok);
        if (parent >= 0 && br->j[parent].first_child < 0) br->j[parent].first_child = me;
    }
    if (bvh_expect(br, "{") || bvh_expect(br, "OFFSET")) return -1;
    double off[3];
    for (int k = 0; k < 3; k++)
        if (bvh_number(br, &off[k])) return -1;
    if (end_site) return bvh_expect(br, "}");
    memcpy(br->j[me].offset, off, sizeof off);
    if (bvh_expect(br, "CHANNELS")) return -1;
    double nc;
    if (bvh_number(br, &nc)) return -1;
    if (nc < 0 || nc > 6 || nc != floor(nc)) {
        mola_error("%s: line %d: CHANNELS count must be 0..6", br->name, br->line + 1);
        return -1;
    }
    bvh_joint *j = &br->j[me];
    j->nch = (int)nc;
    j->ch0 = br->nch;
    br->nch += j->nch;
    int seen = 0;
    for (int k = 0; k < j->nch; k++) {
        int rc = bvh_tok(br);
        if (rc <= 0) {
            if (rc == 0) mola_error("%s: truncated CHANNELS list of joint '%s'", br->name, j->name);
            return -1;
        }
        const char *t = br->tok;
        int axis = (t[0] == 'X' || t[0] == 'x') ? 0 : (t[0] == 'Y' || t[0] == 'y') ? 1 : (t[0] == 'Z' || t[0] == 'z') ? 2 : -1;
        int kind = !strcasecmp(t + 1, "position") ? 0 : !strcasecmp(t + 1, "rotation") ? 3 : -1;
        if (axis < 0 || kind < 0 || (seen >> (kind + axis) & 1)) {
            mola_error("%s: line %d: bad or repeated channel '%.40s'", br->name, br->line + 1, t);
            return -1;
        }
        seen |= 1 << (kind + axis);
        j->ch[k] = kind + axis;
    }
    for (;;) {
        int rc = bvh_tok(br);
        if (rc <= 0) {
            if (rc == 0) mola_error("%s: truncated hierarchy (missing '}')", br->name);
            return -1;
        }
        if (!strcmp(br->tok, "}")) return 0;
        if (!strcmp(br->tok, "JOINT")) {
            if (bvh_block(br, me, depth + 1, 0)) return -1;
        } else if (!strcmp(br->tok, "End")) {
            if (bvh_expect(br, "Site") || bvh_block(br, me, depth + 1, 1)) return -1;
        } else {
            mola_error("%s: line %d: unexpected '%.40s' in joint '%s'", br->name, br->line + 1, br->tok, br->j[me].name);
            return -1;
        }
    }
}

/* lower-case name without separators and a namespace prefix ("mixamorig:") */
static void norm_name(char *out, size_t n, const char *s)
{
    const char *c = strrchr(s, ':');
    if (c) s = c + 1;
    size_t k = 0;
    for (; *s && k + 1 < n; s++)
        if (isalnum((unsigned char)*s)) out[k++] = (char)tolower((unsigned char)*s);
    out[k] = 0;
}

/* side of a normalised name: +1 left, -1 right, 0 none; *rest = the name without the side */
static int name_side(const char *nm, const char **rest)
{
    if (!strncmp(nm, "left", 4)) return *rest = nm + 4, 1;
    if (!strncmp(nm, "right", 5)) return *rest = nm + 5, -1;
    if (nm[0] == 'l') return *rest = nm + 1, 1;
    if (nm[0] == 'r') return *rest = nm + 1, -1;
    *rest = nm;
    return 0;
}

/* first joint (in file order) on `side` whose base name is one of the list (tried in list order) */
static int bvh_find(const bvh_reader *br, int side, const char *const *bases, int nb)
{
    for (int q = 0; q < nb; q++)
        for (int i = 0; i < br->n; i++) {
            char nm[64];
            const char *rest;
            norm_name(nm, sizeof nm, br->j[i].name);
            int sd = name_side(nm, &rest);
            if (side == 0 ? !strcmp(nm, bases[q]) : (sd == side && !strcmp(rest, bases[q]))) return i;
        }
    return -1;
}

static int bvh_map(int map[MOCAP_J], const bvh_reader *br, const char *name)
{
    static const char *const hips[] = { "upleg", "upperleg", "thigh", "femur", "hip" };
    static const char *const wrists[] = { "wrist", "hand" };
    static const char *const heads[] = { "head" };
    static const char *const what[2] = { "left", "right" };
    map[0] = 0;
    for (int s = 0; s < 2; s++) {
        int side = s == 0 ? 1 : -1;
        int h = bvh_find(br, side, hips, 5);
        if (h < 0) {
            mola_error("%s: no %s hip joint (a joint named like %sUpLeg or %s_Hip)", name, what[s], s ? "Right" : "Left",
                       s ? "R" : "L");
            return -1;
        }
        int chain[4] = { h, -1, -1, -1 };
        for (int k = 1; k < 4; k++) {
            chain[k] = br->j[chain[k - 1]].first_child;
            if (chain[k] < 0) {
                static const char *const part[4] = { "hip", "knee", "ankle", "foot" };
                mola_error("%s: no %s %s below joint '%s'", name, what[s], part[k], br->j[chain[k - 1]].name);
                return -1;
            }
        }
        map[1 + s] = chain[0], map[4 + s] = chain[1], map[7 + s] = chain[2], map[10 + s] = chain[3];
        int w = bvh_find(br, side, wrists, 2);
        if (w < 0) {
            mola_error("%s: no %s wrist joint (a joint named like %sHand or %s_Wrist)", name, what[s], s ? "Right" : "Left",
                       s ? "R" : "L");
            return -1;
        }
        int e = br->j[w].parent, sh = e >= 0 ? br->j[e].parent : -1, co = sh >= 0 ? br->j[sh].parent : -1;
        if (co < 0) {
            mola_error("%s: the %s arm above '%s' needs elbow, shoulder and collar joints", name, what[s], br->j[w].name);
            return -1;
        }
        map[20 + s] = w, map[18 + s] = e, map[16 + s] = sh, map[13 + s] = co;
    }
    int hd = bvh_find(br, 0, heads, 1);
    if (hd < 0) {
        mola_error("%s: no joint named Head", name);
        return -1;
    }
    int nk = br->j[hd].parent;
    if (nk <= 0) {
        mola_error("%s: the head needs a neck joint above it", name);
        return -1;
    }
    map[15] = hd, map[12] = nk;
    int path[BVH_MAX_DEPTH + 2], np = 0;
    for (int q = br->j[nk].parent; q > 0 && np < BVH_MAX_DEPTH; q = br->j[q].parent) path[np++] = q;
    if (np < 3) {
        mola_error("%s: %d joints between the pelvis and the neck, need at least 3 for spine1..3", name, np);
        return -1;
    }
    /* path runs neck -> pelvis; spine1 is nearest the pelvis */
    for (int k = 0; k < 3; k++) map[3 + 3 * k] = path[np - 1 - (int)lround(k * (np - 1) / 2.0)];
    return 0;
}

int bvh_parse(float **joints_out, int *T_out, double *fps, const char *text, size_t n, const char *name, double scale)
{
    *joints_out = NULL;
    *T_out = 0;
    bvh_reader br = { text, text + n, 0, name, "", NULL, 0, 0 };
    br.j = calloc(BVH_MAX_JOINTS, sizeof *br.j);
    float *J = NULL;
    double *frame = NULL, (*G)[9] = NULL, (*P)[3] = NULL;
    if (!br.j) goto oom;
    if (bvh_expect(&br, "HIERARCHY") || bvh_expect(&br, "ROOT") || bvh_block(&br, -1, 0, 0)) goto fail;
    if (bvh_expect(&br, "MOTION") || bvh_expect(&br, "Frames:")) goto fail;
    double nf, ft;
    if (bvh_number(&br, &nf)) goto fail;
    if (nf < 1 || nf > MOCAP_MAX_FRAMES || nf != floor(nf)) {
        mola_error("%s: Frames: %.0f is outside 1 .. %d", name, nf, MOCAP_MAX_FRAMES);
        goto fail;
    }
    if (bvh_expect(&br, "Frame") || bvh_expect(&br, "Time:") || bvh_number(&br, &ft)) goto fail;
    if (!(ft >= 1e-4 && ft <= 10)) {
        mola_error("%s: Frame Time %g s is outside 0.0001 .. 10", name, ft);
        goto fail;
    }
    int map[MOCAP_J];
    if (bvh_map(map, &br, name)) goto fail;
    int T = (int)nf, nj = br.n;
    /* units: from the rest pose's height unless given */
    if (scale <= 0) {
        double y[BVH_MAX_JOINTS], lo = 0, hi = 0;
        for (int i = 0; i < nj; i++) {
            y[i] = (br.j[i].parent >= 0 ? y[br.j[i].parent] : 0) + br.j[i].offset[1];
            lo = fmin(lo, y[i]), hi = fmax(hi, y[i]);
        }
        double h = hi - lo;
        if (h >= 0.5 && h <= 3) scale = 1;
        else if (h >= 50 && h <= 300) scale = 0.01;
        else if (h >= 20 && h < 50) scale = 0.0254 * 1.0;
        else {
            mola_error("%s: cannot tell the units from a rest pose %.3g units tall (pass --scale)", name, h);
            goto fail;
        }
    }
    J = malloc(sizeof(float) * (size_t)T * MOCAP_J * 3);
    frame = malloc(sizeof(double) * (size_t)(br.nch ? br.nch : 1));
    G = malloc(sizeof(*G) * (size_t)nj);
    P = malloc(sizeof(*P) * (size_t)nj);
    if (!J || !frame || !G || !P) goto oom;
    for (int t = 0; t < T; t++) {
        for (int c = 0; c < br.nch; c++)
            if (bvh_number(&br, &frame[c])) {
                if (!strstr(mola_last_error(), "not a finite"))
                    mola_error("%s: frame %d of %d is incomplete (truncated file?)", name, t + 1, T);
                goto fail;
            }
        for (int i = 0; i < nj; i++) {
            const bvh_joint *j = &br.j[i];
            double R[9], r[9], tr[3] = { j->offset[0], j->offset[1], j->offset[2] };
            mat_id(R);
            for (int k = 0; k < j->nch; k++) {
                double v = frame[j->ch0 + k];
                if (j->ch[k] < 3) tr[j->ch[k]] += v;
                else {
                    mat_axis(r, j->ch[k] - 3, v * PI / 180);
                    mat_mul(R, R, r); /* listed order: R = R_1 R_2 R_3 */
                }
            }
            if (j->parent < 0) {
                memcpy(G[i], R, sizeof R);
                memcpy(P[i], tr, sizeof tr);
            } else {
                double d[3];
                mat_vec(d, G[j->parent], tr);
                for (int a = 0; a < 3; a++) P[i][a] = P[j->parent][a] + d[a];
                mat_mul(G[i], G[j->parent], R);
            }
        }
        for (int q = 0; q < MOCAP_J; q++)
            for (int a = 0; a < 3; a++) J[((size_t)t * MOCAP_J + q) * 3 + a] = (float)(P[map[q]][a] * scale);
    }
    if (bvh_tok(&br) != 0) {
        mola_error("%s: line %d: more values than %d frames x %d channels", name, br.line + 1, T, br.nch);
        goto fail;
    }
    *joints_out = J;
    *T_out = T;
    *fps = 1.0 / ft;
    free(br.j), free(frame), free(G), free(P);
    return 0;
oom:
    mola_error("%s: out of memory", name);
fail:
    free(br.j), free(frame), free(G), free(P), free(J);
    return -1;
}

int mocap_read_bvh(const char *path, float **joints, int *T, double *fps, double scale)
{
    uint8_t *b;
    size_t n;
    *joints = NULL;
    if (mola_read_file(path, (size_t)1 << 31, &b, &n)) return -1;
    int rc = bvh_parse(joints, T, fps, (const char *)b, n, path, scale);
    free(b);
    return rc;
}

/* ---- resampling ------------------------------------------------------ */

int mocap_resample(float **out, int *T_out, const float *in, int T_in, int J, double fps_in, double fps_out)
{
    *out = NULL;
    if (!(fps_in > 0 && fps_out > 0 && fps_in <= 10000 && fps_out <= 10000) || T_in < 1 || J < 1) {
        mola_error("resample: bad rates %g -> %g or sizes", fps_in, fps_out);
        return -1;
    }
    double ratio = fps_in / fps_out;
    long k = lround(ratio);
    int T;
    if (k >= 1 && fabs(ratio - k) < 1e-6) T = (int)((T_in - 1) / k + 1);
    else T = (int)floor((T_in - 1) / ratio) + 1;
    float *o = malloc(sizeof(float) * (size_t)T * J * 3);
    if (!o) {
        mola_error("resample: out of memory");
        return -1;
    }
    for (int t = 0; t < T; t++) {
        if (k >= 1 && fabs(ratio - k) < 1e-6) {
            memcpy(o + (size_t)t * J * 3, in + (size_t)t * k * J * 3, sizeof(float) * J * 3);
            continue;
        }
        double x = t * ratio;
        int i = (int)floor(x);
        if (i >= T_in - 1) i = T_in - 1;
        double f = x - i;
        const float *a = in + (size_t)i * J * 3, *b = in + (size_t)(i + 1 < T_in ? i + 1 : i) * J * 3;
        for (int q = 0; q < J * 3; q++) o[(size_t)t * J * 3 + q] = (float)(a[q] + (b[q] - a[q]) * f);
    }
    *out = o;
    *T_out = T;
    return 0;
}
