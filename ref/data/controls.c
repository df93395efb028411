/* controls.c — control builders and control files for editing (controls.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "controls.h"
#include "synth.h"
#include "io/util.h"

const int ctrl_lower_body[CTRL_N_LOWER] = { 0, 1, 2, 4, 5, 7, 8, 10, 11 };

/* x, z of a path at fraction u in [0, 1] of the way. */
static void path_xz(double *x, double *z, int shape, double u, int N, double dist)
{
    const double pi = 3.14159265358979323846;
    switch (shape) {
    case CTRL_PATH_ZIGZAG: {
        /* triangle wave: 0 at u = 0, +A at a quarter period, -A at three quarters */
        const double A = 0.4, periods = 2.5;
        double ph = u * periods, f = ph - floor(ph); /* phase in [0, 1) */
        double tri = f < 0.25 ? 4.0 * f : f < 0.75 ? 2.0 - 4.0 * f : 4.0 * f - 4.0;
        *x = A * tri;
        *z = dist * u;
        break;
    }
    case CTRL_PATH_CIRCLE: {
        /* centre (R, 0): starts at the origin heading +z, turns towards +x */
        double R = dist / (2.0 * pi), th = 2.0 * pi * u;
        *x = R * (1.0 - cos(th));
        *z = R * sin(th);
        break;
    }
    default:
        *x = 0.0;
        *z = dist * u;
    }
    (void)N;
}

int ctrl_path(float *control, int N, int J, int shape, double dist, double height)
{
    if (shape < CTRL_PATH_STRAIGHT || shape > CTRL_PATH_CIRCLE) {
        mola_error("control: unknown path shape %d", shape);
        return -1;
    }
    if (N < 2 || J < 1 || !(dist > 0.0) || !(height > 0.0)) {
        mola_error("control: path needs N >= 2 frames and a positive distance and height");
        return -1;
    }
    memset(control, 0, sizeof(float) * (size_t)N * J * 3);
    for (int n = 0; n < N; n++) {
        double x, z;
        path_xz(&x, &z, shape, (double)n / (double)(N - 1), N, dist);
        float *p = control + (size_t)n * J * 3; /* joint 0 */
        p[0] = n == 0 ? 0.0f : (float)x;
        p[1] = (float)height;
        p[2] = n == 0 ? 0.0f : (float)z;
    }
    return 0;
}

int ctrl_path_from(float *control, const float *path, int N, int J, int stride)
{
    if (N < 1 || J < 1 || stride < 3) {
        mola_error("control: bad path sizes");
        return -1;
    }
    memset(control, 0, sizeof(float) * (size_t)N * J * 3);
    for (int n = 0; n < N; n++) memcpy(control + (size_t)n * J * 3, path + (size_t)n * stride, sizeof(float) * 3);
    return 0;
}

int ctrl_inbetween(float *control, const float *start, const float *end, int k, int N, int J)
{
    if (k < 1 || 2 * k > N || J < 1) {
        mola_error("control: in-betweening needs 1 <= k and 2 k <= N (k = %d, N = %d)", k, N);
        return -1;
    }
    const size_t fr = (size_t)J * 3;
    memset(control, 0, sizeof(float) * (size_t)N * fr);
    memcpy(control, start, sizeof(float) * k * fr);
    memcpy(control + (size_t)(N - k) * fr, end, sizeof(float) * k * fr);
    return 0;
}

void ctrl_rest_pose(float *pose, double dx, double dz)
{
    synth_body b;
    synth_body_make(&b, 1.75, 0);
    double p[SYNTH_J][3], miny = 0.0;
    for (int j = 0; j < SYNTH_J; j++) {
        int par = synth_parent[j];
        for (int k = 0; k < 3; k++) p[j][k] = (par < 0 ? 0.0 : p[par][k]) + (par < 0 ? 0.0 : b.offset[j][k]);
        if (p[j][1] < miny) miny = p[j][1];
    }
    for (int j = 0; j < SYNTH_J; j++) {
        pose[j * 3 + 0] = (float)(p[j][0] + dx);
        pose[j * 3 + 1] = (float)(p[j][1] - miny);
        pose[j * 3 + 2] = (float)(p[j][2] + dz);
    }
}

int ctrl_upper_body(float *control, const float *ref, int N, int J)
{
    if (J != 22 || N < 1) {
        mola_error("control: upper-body editing needs the 22-joint T2M skeleton");
        return -1;
    }
    memset(control, 0, sizeof(float) * (size_t)N * J * 3);
    for (int n = 0; n < N; n++)
        for (int i = 0; i < CTRL_N_LOWER; i++) {
            size_t o = ((size_t)n * J + ctrl_lower_body[i]) * 3;
            memcpy(control + o, ref + o, sizeof(float) * 3);
        }
    return 0;
}

long ctrl_count(const float *control, int N, int J)
{
    long c = 0;
    for (long i = 0; i < (long)N * J; i++) {
        const float *y = control + i * 3;
        c += y[0] != 0.0f || y[1] != 0.0f || y[2] != 0.0f;
    }
    return c;
}

int ctrl_read(const char *path, tensor *t, int J, int min_frames, int max_frames)
{
    memset(t, 0, sizeof *t);
    if (npy_read_f32(path, t, 3, 3)) return -1;
    if (t->shape[1] != J || t->shape[2] != 3) {
        mola_error("%s: shape (%lld, %lld, %lld), expected (N, %d, 3)", path, (long long)t->shape[0],
                   (long long)t->shape[1], (long long)t->shape[2], J);
        tensor_free(t);
        return -1;
    }
    if (t->shape[0] < min_frames || t->shape[0] > max_frames) {
        mola_error("%s: %lld frames, out of the model's range [%d, %d]", path, (long long)t->shape[0], min_frames,
                   max_frames);
        tensor_free(t);
        return -1;
    }
    if (ctrl_count(t->data, (int)t->shape[0], J) == 0) {
        mola_error("%s: all zeros (no joint constrained; zeros mean free)", path);
        tensor_free(t);
        return -1;
    }
    return 0;
}

/* A joints file (M, J, 3) or (M, 3) for path input. */
static int read_joints(const char *path, tensor *t, int J, int allow_path)
{
    memset(t, 0, sizeof *t);
    if (npy_read_f32(path, t, allow_path ? 2 : 3, 3)) return -1;
    int ok = t->ndim == 3 ? t->shape[2] == 3 && (allow_path || t->shape[1] == J) : t->shape[1] == 3;
    if (!ok || t->shape[0] < 1) {
        mola_error("%s: expected %s", path, allow_path ? "(M, 3) pelvis positions or (M, J, 3) joints" : "(M, 22, 3) joints");
        tensor_free(t);
        return -1;
    }
    return 0;
}

int ctrl_build(float **out, int *N, int J, const char *spec, double dist)
{
    *out = NULL;
    tensor t = { 0 };
    int n = *N, rc = -1;
    const char *arg = strchr(spec, ':');
    const char *file = arg ? arg + 1 : NULL;
    size_t kind_len = arg ? (size_t)(arg - spec) : strlen(spec);
    int is_path = kind_len == 4 && !strncmp(spec, "path", 4);
    int is_inb = kind_len == 9 && !strncmp(spec, "inbetween", 9);
    int is_upper = kind_len == 5 && !strncmp(spec, "upper", 5);
    int shape = -1;
    if (is_path && file) {
        if (!strcmp(file, "straight")) shape = CTRL_PATH_STRAIGHT;
        else if (!strcmp(file, "zigzag")) shape = CTRL_PATH_ZIGZAG;
        else if (!strcmp(file, "circle")) shape = CTRL_PATH_CIRCLE;
    }
    if (!(is_path && file && *file) && !is_inb && !(is_upper && file && *file)) {
        mola_error("--control: '%s' is neither a .npy file nor one of path:straight|zigzag|circle|FILE.npy, "
                   "inbetween[:FILE.npy], upper:FILE.npy", spec);
        return -1;
    }
    if (is_path && file && shape < 0) {
        size_t fl = strlen(file);
        if (fl < 4 || strcmp(file + fl - 4, ".npy")) {
            mola_error("--control: unknown path '%s' (straight, zigzag, circle or a .npy file)", file);
            return -1;
        }
    }
    if ((is_upper || is_inb) && J != 22) {
        mola_error("--control: %s needs the 22-joint T2M skeleton", spec);
        return -1;
    }
    if (file && *file && shape < 0) {
        if (read_joints(file, &t, J, is_path)) return -1;
        if (n == 0) n = (int)t.shape[0];
        if (!is_inb && n > t.shape[0]) {
            mola_error("%s: %lld frames, fewer than the %d asked for", file, (long long)t.shape[0], n);
            goto done;
        }
    }
    if (n == 0) n = 100;
    if (n < 8) {
        mola_error("--control %s: %d frames, too short (at least 8)", spec, n);
        goto done;
    }
    *out = mola_calloc((size_t)n * J * 3, sizeof(float));
    if (!*out) goto done;
    if (is_path && shape >= 0) {
        rc = ctrl_path(*out, n, J, shape, dist, 0.95);
    } else if (is_path) {
        rc = ctrl_path_from(*out, t.data, n, J, t.ndim == 3 ? (int)(t.shape[1] * 3) : 3);
    } else if (is_upper) {
        rc = ctrl_upper_body(*out, t.data, n, J);
    } else { /* in-betweening: the first and last 4 frames */
        const int k = 4;
        float *a = mola_calloc((size_t)2 * k * J * 3, sizeof(float));
        if (!a) goto done;
        if (t.data) {
            const int M = (int)t.shape[0];
            if (M < 2 * k) {
                mola_error("%s: %d frames, in-betweening needs at least %d", file, M, 2 * k);
                free(a);
                goto done;
            }
            memcpy(a, t.data, sizeof(float) * k * J * 3);
            memcpy(a + (size_t)k * J * 3, (float *)t.data + (size_t)(M - k) * J * 3, sizeof(float) * k * J * 3);
        } else {
            for (int i = 0; i < k; i++) {
                ctrl_rest_pose(a + (size_t)i * J * 3, 0.0, 0.0);
                ctrl_rest_pose(a + (size_t)(k + i) * J * 3, 0.0, dist);
            }
        }
        rc = ctrl_inbetween(*out, a, a + (size_t)k * J * 3, k, n, J);
        free(a);
    }
done:
    if (rc) {
        free(*out);
        *out = NULL;
    } else {
        *N = n;
    }
    tensor_free(&t);
    return rc;
}
