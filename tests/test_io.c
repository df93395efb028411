/* test_io.c — .npy, JSON and safetensors against numpy-made golden files
 * (tests/data/io/, tools/make_io_vectors.py), round trips, and the hostile-input
 * battery (doc/reliability.md): every malformed input fails with one message
 * naming the file and the problem.  Also replays tests/fuzz/regress/. */
#include "testutil.h"

#include <dirent.h>
#include <inttypes.h>
#include <stdint.h>
#include <unistd.h>

static char tmpdir[256];

/* Fail unless rc is -1 and the last error names `file` and contains `what`. */
#define assert_fails(rc, file, what)                                                               \
    do {                                                                                           \
        int rc_ = (rc);                                                                            \
        const char *m_ = mola_last_error();                                                        \
        if (rc_ != -1) fail_msg("expected failure (%s), got %d", (what), rc_);                     \
        if (!strstr(m_, (file))) fail_msg("message \"%s\" does not name \"%s\"", m_, (file));      \
        if (!strstr(m_, (what))) fail_msg("message \"%s\" lacks \"%s\"", m_, (what));              \
    } while (0)

static int setup_tmp(void **state)
{
    snprintf(tmpdir, sizeof tmpdir, "/tmp/mola_test_io.XXXXXX");
    if (!mkdtemp(tmpdir)) return -1;
    return 0;
}

static int teardown_tmp(void **state)
{
    DIR *d = opendir(tmpdir);
    if (d) {
        struct dirent *e;
        char p[512];
        while ((e = readdir(d)))
            if (e->d_name[0] != '.') {
                snprintf(p, sizeof p, "%s/%s", tmpdir, e->d_name);
                remove(p);
            }
        closedir(d);
    }
    rmdir(tmpdir);
    return 0;
}

static void tmp_path(char *out, size_t n, const char *name) { snprintf(out, n, "%s/%s", tmpdir, name); }

static uint8_t *slurp(const char *path, size_t *n)
{
    uint8_t *b;
    if (mola_read_file(path, (size_t)1 << 30, &b, n)) fail_msg("%s", mola_last_error());
    return b;
}

/* Files in tmpdir other than the expected ones (a leftover .tmp means non-atomic output). */
static int count_tmp_files(void)
{
    DIR *d = opendir(tmpdir);
    int k = 0;
    struct dirent *e;
    while (d && (e = readdir(d)))
        if (strstr(e->d_name, ".tmp.")) k++;
    if (d) closedir(d);
    return k;
}

/* The C recomputation of tools/make_io_vectors.py's f32_seq. */
static float seq(int i, double scale) { return (float)((double)i / scale - 1.0); }

/* ---- .npy: golden files ---------------------------------------------- */

static void check_seq(const tensor *t, int n)
{
    assert_int_equal(t->dtype, NPY_F32);
    assert_int_equal(t->size, n);
    const float *x = t->data;
    for (int i = 0; i < n; i++)
        if (x[i] != seq(i, 7.0)) fail_msg("element %d: %.9g != %.9g", i, x[i], seq(i, 7.0));
}

static void npy_golden_read(void **state)
{
    tensor t;
    assert_int_equal(npy_read_f32("tests/data/io/f32_1d.npy", &t, 1, 1), 0);
    assert_int_equal(t.ndim, 1);
    assert_int_equal(t.shape[0], 3);
    check_seq(&t, 3);
    tensor_free(&t);

    const char *v[] = {"tests/data/io/f32_2d.npy", "tests/data/io/f32_v2.npy", "tests/data/io/f32_v3.npy"};
    for (int k = 0; k < 3; k++) {
        assert_int_equal(npy_read(v[k], &t), 0);
        assert_int_equal(t.ndim, 2);
        assert_int_equal(t.shape[0], 2);
        assert_int_equal(t.shape[1], 3);
        check_seq(&t, 6);
        tensor_free(&t);
    }
    assert_int_equal(npy_read("tests/data/io/f32_3d.npy", &t), 0);
    assert_int_equal(t.ndim, 3);
    assert_int_equal(t.shape[2], 4);
    check_seq(&t, 24);
    tensor_free(&t);
    assert_int_equal(npy_read("tests/data/io/f32_col.npy", &t), 0);
    assert_int_equal(t.shape[0], 1000);
    assert_int_equal(t.shape[1], 1);
    check_seq(&t, 1000);
    tensor_free(&t);

    assert_int_equal(npy_read_f32("tests/data/io/f32_scalar.npy", &t, 0, 0), 0);
    assert_int_equal(t.ndim, 0);
    assert_int_equal(t.size, 1);
    assert_true(((float *)t.data)[0] == -2.5f);
    tensor_free(&t);

    assert_int_equal(npy_read("tests/data/io/f32_empty.npy", &t), 0);
    assert_int_equal(t.ndim, 2);
    assert_int_equal(t.shape[0], 0);
    assert_int_equal(t.shape[1], 4);
    assert_int_equal(t.size, 0);
    tensor_free(&t);

    assert_int_equal(npy_read("tests/data/io/f64_1d.npy", &t), 0);
    assert_int_equal(t.dtype, NPY_F64);
    for (int i = 0; i < 5; i++) assert_true(((double *)t.data)[i] == i / 3.0);
    tensor_free(&t);

    assert_int_equal(npy_read("tests/data/io/i8_2d.npy", &t), 0);
    assert_int_equal(t.dtype, NPY_I8);
    assert_int_equal(t.shape[0], 3);
    assert_int_equal(t.shape[1], 2);
    for (int i = 0; i < 6; i++) assert_int_equal(((int8_t *)t.data)[i], (int8_t)(i * 50 - 128));
    tensor_free(&t);

    assert_int_equal(npy_read("tests/data/io/u8_1d.npy", &t), 0);
    assert_int_equal(t.dtype, NPY_U8);
    for (int i = 0; i < 7; i++) assert_int_equal(((uint8_t *)t.data)[i], i * 40);
    tensor_free(&t);

    assert_int_equal(npy_read("tests/data/io/i16_1d.npy", &t), 0);
    assert_int_equal(t.dtype, NPY_I16);
    for (int i = 0; i < 4; i++) assert_int_equal(((int16_t *)t.data)[i], i * 20000 - 30000);
    tensor_free(&t);

    assert_int_equal(npy_read("tests/data/io/i32_1d.npy", &t), 0);
    assert_int_equal(t.dtype, NPY_I32);
    for (int i = 0; i < 4; i++) assert_int_equal(((int32_t *)t.data)[i], (int32_t)(i * 1000000007LL - 2000000000LL));
    tensor_free(&t);

    assert_int_equal(npy_read("tests/data/io/i64_1d.npy", &t), 0);
    assert_int_equal(t.dtype, NPY_I64);
    const int64_t *q = t.data;
    assert_true(q[0] == -(INT64_C(1) << 62) && q[1] == -1 && q[2] == 0 && q[3] == (INT64_C(1) << 62) + 12345);
    tensor_free(&t);
}

/* C writes the same bytes as numpy's np.save for every version-1.0 golden file. */
static void npy_golden_write(void **state)
{
    const char *files[] = {"f32_1d", "f32_2d", "f32_3d", "f32_col", "f32_scalar", "f32_empty", "f64_1d",
                           "i8_2d",  "u8_1d",  "i16_1d", "i32_1d",  "i64_1d"};
    for (size_t k = 0; k < sizeof files / sizeof files[0]; k++) {
        char path[256], out[512];
        snprintf(path, sizeof path, "tests/data/io/%s.npy", files[k]);
        tensor t;
        assert_int_equal(npy_read(path, &t), 0);
        size_t gn, n;
        uint8_t *golden = slurp(path, &gn), *buf;
        assert_int_equal(npy_serialize(t.dtype, t.data, t.ndim, t.shape, &buf, &n), 0);
        if (n != gn || memcmp(buf, golden, n)) fail_msg("%s: npy_serialize differs from numpy", path);
        free(buf);
        tmp_path(out, sizeof out, "w.npy");
        assert_int_equal(npy_write(out, t.dtype, t.data, t.ndim, t.shape), 0);
        uint8_t *written = slurp(out, &n);
        if (n != gn || memcmp(written, golden, n)) fail_msg("%s: npy_write differs from numpy", path);
        free(written);
        free(golden);
        tensor_free(&t);
    }
    assert_int_equal(count_tmp_files(), 0);
}

static void npy_roundtrip(void **state)
{
    char out[512];
    tmp_path(out, sizeof out, "rt.npy");
    const npy_dtype types[] = {NPY_F32, NPY_F64, NPY_I8, NPY_U8, NPY_I16, NPY_I32, NPY_I64};
    const int64_t shapes[][MOLA_MAX_DIMS] = {{0}, {7}, {3, 5}, {2, 1, 3, 1, 2, 1, 2, 2}, {0, 3}, {123456, 1}};
    const int ranks[] = {0, 1, 2, 8, 2, 2};
    for (size_t a = 0; a < sizeof types / sizeof types[0]; a++)
        for (size_t b = 0; b < sizeof ranks / sizeof ranks[0]; b++) {
            tensor src, back;
            assert_int_equal(tensor_alloc(&src, types[a], ranks[b], shapes[b]), 0);
            uint8_t *p = src.data;
            size_t bytes = (size_t)src.size * (size_t)npy_itemsize(types[a]);
            for (size_t i = 0; i < bytes; i++) p[i] = (uint8_t)(i * 2654435761u >> 13);
            if (types[a] == NPY_F32) /* finite floats only, so npy_read_f32 accepts them */
                for (int64_t i = 0; i < src.size; i++) ((float *)src.data)[i] = (float)i * 0.37f - 11.0f;
            if (types[a] == NPY_F64)
                for (int64_t i = 0; i < src.size; i++) ((double *)src.data)[i] = (double)i / 3.0;
            assert_int_equal(npy_write(out, types[a], src.data, src.ndim, src.shape), 0);
            if (types[a] == NPY_F32)
                assert_int_equal(npy_read_f32(out, &back, 0, 8), 0);
            else
                assert_int_equal(npy_read(out, &back), 0);
            assert_int_equal(back.dtype, types[a]);
            assert_int_equal(back.ndim, ranks[b]);
            assert_int_equal(back.size, src.size);
            for (int i = 0; i < ranks[b]; i++) assert_int_equal(back.shape[i], shapes[b][i]);
            if (bytes) assert_memory_equal(back.data, src.data, bytes);
            /* the file is exactly header + data, data 64-byte aligned */
            size_t n;
            uint8_t *f = slurp(out, &n);
            assert_int_equal((n - bytes) % 64, 0);
            free(f);
            tensor_free(&src);
            tensor_free(&back);
        }
    assert_int_equal(count_tmp_files(), 0);
}

/* ---- .npy: hostile inputs -------------------------------------------- */

static void npy_golden_rejections(void **state)
{
    tensor t;
    assert_fails(npy_read("tests/data/io/bad_fortran.npy", &t), "bad_fortran.npy", "fortran_order True");
    assert_fails(npy_read("tests/data/io/bad_bigendian.npy", &t), "bad_bigendian.npy",
                 "big-endian data not supported");
    assert_fails(npy_read("tests/data/io/bad_f16.npy", &t), "bad_f16.npy", "unsupported dtype");
    assert_fails(npy_read("tests/data/io/bad_object.npy", &t), "bad_object.npy", "structured");
    assert_fails(npy_read_f32("tests/data/io/bad_nan.npy", &t, 1, 1), "bad_nan.npy", "NaN or Inf at element 1");
    assert_fails(npy_read_f32("tests/data/io/bad_inf.npy", &t, 1, 1), "bad_inf.npy", "NaN or Inf at element 2");
    /* npy_read does not judge values */
    assert_int_equal(npy_read("tests/data/io/bad_nan.npy", &t), 0);
    assert_true(isnan(((float *)t.data)[1]));
    tensor_free(&t);
    assert_fails(npy_read_f32("tests/data/io/i8_2d.npy", &t, 0, 8), "i8_2d.npy", "expected float32");
    assert_fails(npy_read_f32("tests/data/io/f32_2d.npy", &t, 3, 3), "f32_2d.npy", "rank 2, expected 3");
    assert_fails(npy_read_f32("tests/data/io/f32_2d.npy", &t, 0, 1), "f32_2d.npy", "rank 2, expected 0..1");
    assert_null(t.data);
    assert_fails(npy_read("tests/data/io", &t), "tests/data/io", "is a directory");
    assert_fails(npy_read("tests/data/io/no_such.npy", &t), "no_such.npy", "No such file");
    char empty[512];
    tmp_path(empty, sizeof empty, "empty.npy");
    assert_int_equal(mola_write_file(empty, "", 0), 0);
    assert_fails(npy_read(empty, &t), "empty.npy", "empty file");
    /* devices and FIFOs would never end or would block: refused up front */
    assert_fails(npy_read("/dev/zero", &t), "/dev/zero", "not a regular file");
    char fifo[512];
    tmp_path(fifo, sizeof fifo, "fifo.npy");
    assert_int_equal(mkfifo(fifo, 0600), 0);
    assert_fails(npy_read(fifo, &t), "fifo.npy", "not a regular file");
    safetensors st;
    assert_fails(st_open(&st, fifo), "fifo.npy", "not a regular file");
    assert_fails(st_open(&st, "/dev/zero"), "/dev/zero", "not a regular file");
    remove(fifo);
}

/* Build a .npy image: magic, version, header (padded to 64 like numpy), data. */
static uint8_t *make_npy(int major, const char *hdr, const void *data, size_t dn, size_t *n)
{
    size_t hl = strlen(hdr), lb = major == 1 ? 2 : 4;
    uint8_t *b = calloc(8 + lb + hl + dn + 1, 1);
    memcpy(b, "\x93NUMPY", 6);
    b[6] = (uint8_t)major;
    b[7] = 0;
    for (size_t i = 0; i < lb; i++) b[8 + i] = (uint8_t)(hl >> (8 * i));
    memcpy(b + 8 + lb, hdr, hl);
    if (dn) memcpy(b + 8 + lb + hl, data, dn);
    *n = 8 + lb + hl + dn;
    return b;
}

static void expect_npy_reject(const char *hdr, size_t dn, const char *what)
{
    uint8_t data[64] = {0};
    size_t n;
    uint8_t *b = make_npy(1, hdr, data, dn, &n);
    tensor t;
    mola_clear_error();
    int rc = npy_parse(b, n, "hostile.npy", &t);
    free(b);
    if (rc == 0) fail_msg("accepted header %s", hdr);
    assert_fails(rc, "hostile.npy", what);
    assert_null(t.data);
}

static void npy_hostile_headers(void **state)
{
    /* a valid one first, so the rejections below are about the one change each makes */
    uint8_t data[24] = {0};
    size_t n;
    tensor t;
    uint8_t *b = make_npy(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }\n", data, 24, &n);
    assert_int_equal(npy_parse(b, n, "ok.npy", &t), 0);
    tensor_free(&t);
    free(b);
    b = make_npy(1, "{'shape':(6,),'fortran_order':False,'descr':'<i4'}", data, 24, &n);
    assert_int_equal(npy_parse(b, n, "ok.npy", &t), 0);
    assert_int_equal(t.dtype, NPY_I32);
    tensor_free(&t);
    free(b);
    b = make_npy(1, "{'descr': '<i1', 'fortran_order': False, 'shape': (24,), }", data, 24, &n);
    assert_int_equal(npy_parse(b, n, "ok.npy", &t), 0);
    assert_int_equal(t.dtype, NPY_I8);
    tensor_free(&t);
    free(b);

    expect_npy_reject("{'descr': '>f4', 'fortran_order': False, 'shape': (2, 3), }", 24,
                      "big-endian data not supported");
    expect_npy_reject("{'descr': '>i4', 'fortran_order': False, 'shape': (2, 3), }", 24, "big-endian");
    expect_npy_reject("{'descr': '<u4', 'fortran_order': False, 'shape': (2, 3), }", 24, "unsupported dtype");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }", 24, "fortran_order True");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", 23, "shorter");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", 25, "longer");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (2, -3), }", 24, "negative");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999,), }", 24,
                      "too large");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (4611686018427387904, 4), }", 24,
                      "overflows");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (9223372036854775807, "
                      "9223372036854775807), }",
                      24, "overflows");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (4611686018427387904,), }", 24,
                      "overflows");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (1,1,1,1,1,1,1,1,1), }", 4,
                      "too many dimensions");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, }", 4, "lacks 'shape'");
    expect_npy_reject("{'fortran_order': False, 'shape': (1,), }", 4, "lacks 'descr'");
    expect_npy_reject("{'descr': '<f4', 'shape': (1,), }", 4, "lacks 'fortran_order'");
    expect_npy_reject("{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (1,), }", 4,
                      "repeated key");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), 'x': 1}", 4, "unexpected");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), } junk", 4, "trailing");
    expect_npy_reject("['descr', '<f4']", 4, "bad .npy header");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': 0, 'shape': (1,), }", 4, "bad .npy header");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': [1], }", 4, "bad .npy header");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (1,,), }", 4, "bad .npy header");
    expect_npy_reject("{'descr': '<f4', 'fortran_order': False, 'shape': (1,", 4, "bad .npy header");
    expect_npy_reject("{'descr': '<f4\\x', 'fortran_order': False, 'shape': (1,), }", 4, "bad .npy header");
    expect_npy_reject("", 4, "bad .npy header");

    /* magic and version */
    b = make_npy(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (), }", data, 4, &n);
    b[1] = 'n';
    assert_fails(npy_parse(b, n, "hostile.npy", &t), "hostile.npy", "bad magic");
    b[1] = 'N';
    b[6] = 4;
    assert_fails(npy_parse(b, n, "hostile.npy", &t), "hostile.npy", "version 4.0");
    b[6] = 1;
    b[7] = 1;
    assert_fails(npy_parse(b, n, "hostile.npy", &t), "hostile.npy", "version 1.1");
    b[7] = 0;
    /* header length beyond the file: 65535 for 1.0, 2^32 - 1 for 2.0 */
    b[8] = b[9] = 0xff;
    assert_fails(npy_parse(b, n, "hostile.npy", &t), "hostile.npy", "beyond file size");
    free(b);
    b = make_npy(2, "{'descr': '<f4', 'fortran_order': False, 'shape': (), }", data, 4, &n);
    assert_int_equal(npy_parse(b, n, "v2.npy", &t), 0);
    tensor_free(&t);
    b[8] = b[9] = b[10] = b[11] = 0xff;
    assert_fails(npy_parse(b, n, "hostile.npy", &t), "hostile.npy", "beyond file size");
    free(b);
}

/* Every prefix of a valid file fails (magic, version, header length, header, data). */
static void npy_truncated_everywhere(void **state)
{
    const char *files[] = {"tests/data/io/f32_2d.npy", "tests/data/io/f32_v2.npy", "tests/data/io/f32_scalar.npy"};
    for (int k = 0; k < 3; k++) {
        size_t n;
        uint8_t *full = slurp(files[k], &n);
        for (size_t cut = 0; cut < n; cut++) {
            uint8_t *b = malloc(cut + 1); /* exact-size copy so ASan sees any over-read */
            memcpy(b, full, cut);
            tensor t;
            mola_clear_error();
            int rc = npy_parse(b, cut, "cut.npy", &t);
            if (rc != -1) fail_msg("%s cut at %zu accepted", files[k], cut);
            assert_fails(rc, "cut.npy", "");
            assert_null(t.data);
            free(b);
        }
        free(full);
    }
    /* the classes have their own messages */
    size_t n;
    uint8_t *full = slurp("tests/data/io/f32_2d.npy", &n);
    tensor t;
    assert_fails(npy_parse(full, 0, "cut.npy", &t), "cut.npy", "empty file");
    assert_fails(npy_parse(full, 5, "cut.npy", &t), "cut.npy", "bad magic");
    assert_fails(npy_parse(full, 9, "cut.npy", &t), "cut.npy", "header length cut off");
    assert_fails(npy_parse(full, 40, "cut.npy", &t), "cut.npy", "beyond file size");
    assert_fails(npy_parse(full, n - 1, "cut.npy", &t), "cut.npy", "shorter");
    free(full);
}

static void npy_writer_errors(void **state)
{
    float x[4] = {1, 2, 3, 4};
    int64_t shape[2] = {2, 2}, bad[2] = {2, -1};
    char out[512];
    tmp_path(out, sizeof out, "no_dir/x.npy");
    assert_fails(npy_write_f32(out, x, 2, shape), "no_dir/x.npy", "cannot write");
    assert_fails(npy_write_f32(tmpdir, x, 2, shape), tmpdir, "is a directory");
    tmp_path(out, sizeof out, "bad.npy");
    assert_fails(npy_write_f32(out, x, 2, bad), "bad.npy", "invalid shape");
    assert_fails(npy_write_f32(out, x, 9, shape), "bad.npy", "invalid shape");
    assert_false(tu_exists(out));
    assert_int_equal(count_tmp_files(), 0);
    tensor t;
    int64_t huge[2] = {INT64_MAX, 2};
    assert_int_equal(tensor_alloc(&t, NPY_F32, 2, huge), -1);
    assert_null(t.data);
    /* a failed write keeps the previous file */
    assert_int_equal(npy_write_f32(out, x, 2, shape), 0);
    assert_int_equal(npy_write_f32(out, x, 2, bad), -1);
    assert_int_equal(npy_read_f32(out, &t, 2, 2), 0);
    assert_memory_equal(t.data, x, sizeof x);
    tensor_free(&t);
    assert_string_equal(npy_descr(NPY_I8), "|i1");
    assert_string_equal(npy_descr(NPY_F32), "<f4");
    assert_int_equal(npy_itemsize(NPY_I64), 8);
}

/* ---- JSON ------------------------------------------------------------- */

static int jparse(const char *s, json *j) { return json_parse(s, strlen(s), "t.json", j); }

static void json_valid(void **state)
{
    json j;
    const char *s = " {\"a\": 1, \"b\": [true, false, null, -0.5e2, 1E+2, 0], \"c\": \"x\\\"\\\\\\/\\b\\f\\n\\r\\t"
                    "\\u00e9\\u20ac\\ud83d\\ude00\", \"d\": {}, \"e\": [], \"big\": 9007199254740993, "
                    "\"neg\": -42} ";
    assert_int_equal(jparse(s, &j), 0);
    assert_int_equal(j.type, JSON_OBJECT);
    assert_int_equal(j.n, 7);
    long v;
    assert_int_equal(json_get_int(&j, "a", "t.json", 0, 10, &v), 0);
    assert_int_equal(v, 1);
    assert_int_equal(json_get_int(&j, "neg", "t.json", -100, 0, &v), 0);
    assert_int_equal(v, -42);
    const json *b = json_get(&j, "b");
    assert_non_null(b);
    assert_int_equal(b->type, JSON_ARRAY);
    assert_int_equal(b->n, 6);
    assert_int_equal(b->items[0].type, JSON_BOOL);
    assert_true(b->items[0].number == 1);
    assert_true(b->items[1].number == 0);
    assert_int_equal(b->items[2].type, JSON_NULL);
    assert_true(b->items[3].number == -50.0);
    assert_true(b->items[4].number == 100.0);
    const char *c;
    assert_int_equal(json_get_string(&j, "c", "t.json", &c), 0);
    assert_string_equal(c, "x\"\\/\b\f\n\r\t\xc3\xa9\xe2\x82\xac\xf0\x9f\x98\x80");
    assert_int_equal(json_get(&j, "d")->type, JSON_OBJECT);
    assert_int_equal(json_get(&j, "d")->n, 0);
    assert_null(json_get(&j, "zz"));
    assert_null(json_get(b, "a"));
    assert_fails(json_get_int(&j, "a", "t.json", 2, 10, &v), "t.json", "out of range");
    assert_fails(json_get_int(&j, "b", "t.json", 0, 10, &v), "t.json", "must be an integer");
    assert_fails(json_get_int(&j, "zz", "t.json", 0, 10, &v), "t.json", "missing key \"zz\"");
    assert_fails(json_get_string(&j, "a", "t.json", &c), "t.json", "must be a string");
    assert_fails(json_get_string(&j, "zz", "t.json", &c), "t.json", "missing key");
    json_free(&j);
    /* not NUL-terminated: the parser must stop at n */
    assert_int_equal(json_parse("[1,2]xyz", 5, "t.json", &j), 0);
    assert_int_equal(j.n, 2);
    json_free(&j);
    assert_int_equal(json_parse("12345", 3, "t.json", &j), 0);
    assert_true(j.number == 123);
    json_free(&j);
    assert_int_equal(jparse("[1.5]", &j), 0);
    assert_fails(json_get_int(&j.items[0], "x", "t.json", 0, 1, &v), "t.json", "missing");
    json_free(&j);
    assert_int_equal(jparse("{\"f\": 1.5}", &j), 0);
    assert_fails(json_get_int(&j, "f", "t.json", 0, 9, &v), "t.json", "integer");
    json_free(&j);
}

static void json_hostile(void **state)
{
    const char *bad[][2] = {
        {"", "unexpected end"},
        {"   ", "unexpected end"},
        {"{\"a\":1,\"a\":2}", "duplicate key \"a\""},
        {"{\"b\":1,\"a\":{},\"c\":3,\"a\":[]}", "duplicate key"},
        {"[1,]", "unexpected character"},
        {"{\"a\":1,}", "object key"},
        {"{\"a\" 1}", "':' expected"},
        {"[1 2]", "',' or ']'"},
        {"{'a':1}", "object key"},
        {"[01]", "',' or ']'"},
        {"[1.]", "digit expected"},
        {"[1e]", "exponent"},
        {"[-]", "bad number"},
        {"[+1]", "unexpected character"},
        {"[1e999]", "out of range"},
        {"[NaN]", "unexpected character"},
        {"[Infinity]", "unexpected character"},
        {"[tru]", "unexpected character"},
        {"\"abc", "unterminated string"},
        {"\"ab\\", "unterminated string"},
        {"\"a\tb\"", "control character"},
        {"\"\\x\"", "bad escape"},
        {"\"\\u12\"", "\\u escape"},
        {"\"\\u12", "unterminated"},
        {"\"\\u0000\"", "\\u0000"},
        {"\"\\ud800\"", "unpaired surrogate"},
        {"\"\\ud800\\u0041\"", "unpaired surrogate"},
        {"\"\\udc00\"", "unpaired surrogate"},
        {"[1] [2]", "trailing characters"},
        {"{\"a\":[1,{\"b\":}]}", "unexpected character"},
        {"[[[[", "unexpected end"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        json j;
        mola_clear_error();
        int rc = jparse(bad[i][0], &j);
        if (rc == 0) fail_msg("accepted %s", bad[i][0]);
        assert_fails(rc, "t.json", bad[i][1]);
        assert_fails(rc, "t.json", "at byte");
        assert_int_equal(j.type, JSON_NULL);
        assert_null(j.items);
    }
    /* depth: 64 levels pass, 65 fail, a million fail fast without recursion blow-up */
    char deep[200];
    json j;
    memset(deep, '[', 64);
    memset(deep + 64, ']', 64);
    assert_int_equal(json_parse(deep, 128, "t.json", &j), 0);
    json_free(&j);
    memset(deep, '[', 65);
    memset(deep + 65, ']', 65);
    assert_fails(json_parse(deep, 130, "t.json", &j), "t.json", "nesting deeper than 64");
    size_t bn = 1 << 20;
    char *bomb = malloc(bn);
    memset(bomb, '[', bn);
    assert_fails(json_parse(bomb, bn, "t.json", &j), "t.json", "nesting deeper than 64");
    memset(bomb, ' ', bn);
    for (size_t i = 0; i + 5 <= bn; i += 5) memcpy(bomb + i, "{\"a\":", 5);
    assert_fails(json_parse(bomb, bn, "t.json", &j), "t.json", "nesting deeper than 64");
    free(bomb);
    /* many keys, all distinct: accepted quickly; one repeat far apart: rejected */
    strbuf sb = {0};
    sb_printf(&sb, "{");
    for (int i = 0; i < 200000; i++) sb_printf(&sb, "%s\"k%d\":%d", i ? "," : "", i, i);
    sb_printf(&sb, "}");
    assert_false(sb.failed);
    double t0 = mola_now();
    assert_int_equal(json_parse(sb.buf, sb.len, "t.json", &j), 0);
    assert_int_equal(j.n, 200000);
    json_free(&j);
    sb.len--;
    sb_printf(&sb, ",\"k7\":0}");
    assert_fails(json_parse(sb.buf, sb.len, "t.json", &j), "t.json", "duplicate key \"k7\"");
    assert_true(mola_now() - t0 < 10.0);
    sb_free(&sb);
    /* value count bomb: 3 million tiny values in 6 MB */
    size_t vn = 6000001;
    char *many = malloc(vn);
    many[0] = '[';
    for (size_t i = 1; i + 1 < vn; i += 2) memcpy(many + i, "0,", 2);
    many[vn - 2] = '0';
    many[vn - 1] = ']';
    assert_fails(json_parse(many, vn, "t.json", &j), "t.json", "more than 2097152 values");
    many[1999998] = ']';
    assert_int_equal(json_parse(many, 1999999, "t.json", &j), 0);
    assert_int_equal(j.n, 999999);
    json_free(&j);
    free(many);
}

/* Every prefix of a valid document fails, with the name and an offset. */
static void json_truncated_everywhere(void **state)
{
    const char *s = "{\"w\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[0,24]},\"s\":\"\\u00e9\\n\",\"x\":-1.5e-3}";
    size_t n = strlen(s);
    json j;
    assert_int_equal(json_parse(s, n, "t.json", &j), 0);
    json_free(&j);
    for (size_t cut = 0; cut < n; cut++) {
        char *b = malloc(cut + 1);
        memcpy(b, s, cut);
        int rc = json_parse(b, cut, "t.json", &j);
        /* a prefix ending right after a complete number inside is still incomplete */
        if (rc == 0) fail_msg("prefix of length %zu accepted", cut);
        assert_fails(rc, "t.json", "at byte");
        free(b);
    }
}

static void json_strbuf(void **state)
{
    strbuf sb = {0};
    const char *nasty = "q\"b\\s/\n\r\t\b\f\x01\x1f end \xc3\xa9";
    sb_json_string(&sb, nasty);
    sb_printf(&sb, "%s", "");
    assert_false(sb.failed);
    assert_string_equal(sb.buf, "\"q\\\"b\\\\s/\\n\\r\\t\\b\\f\\u0001\\u001f end \xc3\xa9\"");
    json j;
    assert_int_equal(json_parse(sb.buf, sb.len, "t.json", &j), 0);
    assert_int_equal(j.type, JSON_STRING);
    assert_string_equal(j.string, nasty);
    json_free(&j);
    sb_free(&sb);
    for (int i = 0; i < 1000; i++) sb_printf(&sb, "%d,", i);
    assert_int_equal(sb.len, 3890);
    assert_int_equal(strlen(sb.buf), 3890);
    sb_free(&sb);
}

/* ---- safetensors ------------------------------------------------------ */

static void check_small(const safetensors *st)
{
    assert_int_equal(st->n, 5);
    assert_string_equal(st_meta(st, "format"), "mola");
    assert_string_equal(st_meta(st, "note"), "tab\there \"quoted\"");
    assert_null(st_meta(st, "nope"));
    const st_tensor *t = st_find(st, "w");
    assert_non_null(t);
    assert_int_equal(t->dtype, NPY_F32);
    assert_int_equal(t->ndim, 2);
    assert_int_equal(t->size, 6);
    assert_int_equal(t->nbytes, 24);
    float *w;
    const int64_t shape[2] = {2, 3}, wrong[2] = {3, 2};
    assert_int_equal(st_get_f32(st, "w", 2, shape, &w), 0);
    for (int i = 0; i < 6; i++) assert_true(w[i] == seq(i, 7.0));
    free(w);
    assert_fails(st_get_f32(st, "w", 2, wrong, &w), st->path, "tensor w has shape (2, 3), expected (3, 2)");
    assert_null(w);
    assert_fails(st_get_f32(st, "w", 1, wrong, &w), st->path, "expected (3,)");
    assert_fails(st_get_f32(st, "missing", 2, shape, &w), st->path, "missing tensor missing");
    assert_fails(st_get_f32(st, "q", 1, shape, &w), st->path, "dtype I8, expected F32");
    t = st_find(st, "q");
    assert_int_equal(t->dtype, NPY_I8);
    for (int i = 0; i < 4; i++) assert_int_equal(((const int8_t *)t->data)[i], i * 60 - 100);
    t = st_find(st, "step");
    assert_int_equal(t->dtype, NPY_I64);
    assert_int_equal(t->ndim, 0);
    assert_int_equal(t->size, 1);
    int64_t step;
    memcpy(&step, t->data, 8);
    assert_true(step == INT64_C(123456789012));
    t = st_find(st, "empty");
    assert_int_equal(t->size, 0);
    assert_int_equal(t->shape[0], 0);
    assert_int_equal(t->shape[1], 2);
    t = st_find(st, "b");
    assert_int_equal(t->dtype, NPY_F64);
    for (int i = 0; i < 3; i++) {
        double d;
        memcpy(&d, t->data + 8 * i, 8);
        assert_true(d == i / 3.0);
    }
}

static void st_golden(void **state)
{
    safetensors st;
    assert_int_equal(st_open(&st, "tests/data/io/small.safetensors"), 0);
    check_small(&st);
    st_close(&st);
    /* the same image parsed from memory */
    size_t n;
    uint8_t *b = slurp("tests/data/io/small.safetensors", &n);
    assert_int_equal(st_parse(&st, b, n, "mem.safetensors"), 0);
    check_small(&st);
    st_close(&st);
    free(b);
}

/* st_writer reproduces the golden file byte for byte, and reads back. */
static void st_writer_roundtrip(void **state)
{
    float w[6];
    int8_t q[4];
    int64_t step = INT64_C(123456789012);
    double bd[3];
    for (int i = 0; i < 6; i++) w[i] = seq(i, 7.0);
    for (int i = 0; i < 4; i++) q[i] = (int8_t)(i * 60 - 100);
    for (int i = 0; i < 3; i++) bd[i] = i / 3.0;
    const int64_t sw[2] = {2, 3}, sq[1] = {4}, se[2] = {0, 2}, sb3[1] = {3};
    st_writer *wr = st_writer_new();
    assert_non_null(wr);
    assert_int_equal(st_writer_meta(wr, "format", "wrong, replaced below"), 0);
    assert_int_equal(st_writer_meta(wr, "note", "tab\there \"quoted\""), 0);
    assert_int_equal(st_writer_meta(wr, "format", "mola"), 0);
    assert_int_equal(st_writer_add(wr, "w", NPY_F32, 2, sw, w), 0);
    w[0] = 99; /* data is copied at add time */
    assert_int_equal(st_writer_add(wr, "q", NPY_I8, 1, sq, q), 0);
    assert_int_equal(st_writer_add(wr, "step", NPY_I64, 0, NULL, &step), 0);
    assert_int_equal(st_writer_add(wr, "empty", NPY_F32, 2, se, NULL), 0);
    assert_int_equal(st_writer_add(wr, "b", NPY_F64, 1, sb3, bd), 0);
    assert_fails(st_writer_add(wr, "w", NPY_F32, 2, sw, w), "w", "duplicate tensor name");
    assert_fails(st_writer_add(wr, "__metadata__", NPY_F32, 2, sw, w), "__metadata__", "reserved");
    char out[512];
    tmp_path(out, sizeof out, "rt.safetensors");
    assert_int_equal(st_writer_save(wr, out), 0);
    tmp_path(out, sizeof out, "no_dir/rt.safetensors");
    assert_fails(st_writer_save(wr, out), "no_dir/rt.safetensors", "cannot write");
    assert_fails(st_writer_save(wr, tmpdir), tmpdir, "is a directory");
    const int64_t huge[2] = {INT64_MAX, 4}, neg[1] = {-1};
    assert_fails(st_writer_add(wr, "h", NPY_F32, 2, huge, w), "tensor h", "invalid shape");
    assert_fails(st_writer_add(wr, "n", NPY_F32, 1, neg, w), "tensor n", "invalid shape");
    assert_fails(st_writer_add(wr, "r", NPY_F32, 9, huge, w), "tensor r", "rank 9");
    assert_fails(st_writer_add(wr, "d", (npy_dtype)99, 1, sq, w), "tensor d", "unknown dtype");
    assert_fails(st_writer_add(wr, "z", NPY_F32, 1, sq, NULL), "tensor z", "no data");
    st_writer_free(wr);
    tmp_path(out, sizeof out, "rt.safetensors");
    size_t gn, n;
    uint8_t *golden = slurp("tests/data/io/small.safetensors", &gn), *mine = slurp(out, &n);
    if (n != gn || memcmp(golden, mine, n)) fail_msg("st_writer output differs from the golden layout");
    free(golden);
    free(mine);
    safetensors st;
    assert_int_equal(st_open(&st, out), 0);
    check_small(&st);
    st_close(&st);

    /* names and metadata needing escapes, every dtype, rank 8, no metadata */
    wr = st_writer_new();
    const npy_dtype types[] = {NPY_F32, NPY_F64, NPY_I8, NPY_U8, NPY_I16, NPY_I32, NPY_I64};
    const int64_t s8[8] = {1, 2, 1, 2, 1, 2, 1, 3};
    uint8_t raw[24 * 8];
    for (size_t i = 0; i < sizeof raw; i++) raw[i] = (uint8_t)(i * 37 + 1);
    char name[64];
    for (int k = 0; k < 7; k++) {
        snprintf(name, sizeof name, "t\"%d\\\n.x", k);
        assert_int_equal(st_writer_add(wr, name, types[k], 8, s8, raw), 0);
    }
    tmp_path(out, sizeof out, "rt2.safetensors");
    assert_int_equal(st_writer_save(wr, out), 0);
    st_writer_free(wr);
    assert_int_equal(st_open(&st, out), 0);
    assert_int_equal(st.n, 7);
    assert_int_equal(st.n_meta, 1); /* no metadata but the integrity entry */
    assert_non_null(st_meta(&st, ST_CRC_KEY));
    for (int k = 0; k < 7; k++) {
        snprintf(name, sizeof name, "t\"%d\\\n.x", k);
        const st_tensor *t = st_find(&st, name);
        assert_non_null(t);
        assert_int_equal(t->dtype, types[k]);
        assert_int_equal(t->ndim, 8);
        assert_int_equal(t->size, 24);
        assert_int_equal(t->nbytes, 24 * (size_t)npy_itemsize(types[k]));
        assert_memory_equal(t->data, raw, t->nbytes);
    }
    /* data section 8-byte aligned */
    uint64_t hl = 0;
    for (int i = 7; i >= 0; i--) hl = hl << 8 | st.file[i];
    assert_int_equal(hl % 8, 0);
    /* the integrity entry (ST_CRC_KEY): every byte of the data section flipped, one at a
     * time, is refused by name; the same file without the entry loads (older files) */
    size_t fn;
    uint8_t *f = slurp(out, &fn);
    const size_t d0 = 8 + (size_t)hl;
    st_close(&st);
    for (size_t i = d0; i < fn; i++) {
        f[i] ^= (uint8_t)(1u << (i % 8));
        safetensors bad;
        assert_int_equal(st_parse(&bad, f, fn, "flip.safetensors"), -1);
        if (!strstr(mola_last_error(), "flip.safetensors: tensor data: CRC mismatch"))
            fail_msg("byte %zu: '%s'", i, mola_last_error());
        f[i] ^= (uint8_t)(1u << (i % 8));
    }
    const char *pat = "\"" ST_CRC_KEY "\":\"";
    size_t key = 0;
    for (size_t i = 8; !key && i + strlen(pat) <= d0; i++)
        if (!memcmp(f + i, pat, strlen(pat))) key = i;
    assert_true(key > 0);
    for (int k = 0; k < 8; k++) f[key + strlen(pat) + (size_t)k] = (uint8_t)"0000000g"[k]; /* not hex: refused */
    safetensors bad;
    assert_int_equal(st_parse(&bad, f, fn, "hex.safetensors"), -1);
    assert_non_null(strstr(mola_last_error(), "not 8 lowercase hex digits"));
    f[key + 1] = 'x'; /* another key name: no integrity entry, the file loads */
    assert_int_equal(st_parse(&bad, f, fn, "old.safetensors"), 0);
    assert_null(st_meta(&bad, ST_CRC_KEY));
    st_close(&bad);
    free(f);
    assert_int_equal(count_tmp_files(), 0);
}

/* A safetensors image from a header string and data bytes; hlen overrides the length field. */
static uint8_t *make_st(const char *hdr, size_t dn, size_t *n)
{
    size_t hl = strlen(hdr);
    uint8_t *b = calloc(8 + hl + dn + 1, 1);
    for (int i = 0; i < 8; i++) b[i] = (uint8_t)((uint64_t)hl >> (8 * i));
    memcpy(b + 8, hdr, hl);
    for (size_t i = 0; i < dn; i++) b[8 + hl + i] = (uint8_t)i;
    *n = 8 + hl + dn;
    return b;
}

static void expect_st_reject(const char *hdr, size_t dn, const char *what)
{
    size_t n;
    uint8_t *b = make_st(hdr, dn, &n);
    safetensors st;
    mola_clear_error();
    int rc = st_parse(&st, b, n, "hostile.safetensors");
    if (rc == 0) fail_msg("accepted %s", hdr);
    assert_fails(rc, "hostile.safetensors", what);
    assert_null(st.tensors);
    assert_int_equal(st.n, 0);
    free(b);
}

static void st_hostile(void **state)
{
    size_t n;
    safetensors st;
    /* baseline: accepted (gaps between tensors and trailing bytes are allowed) */
    uint8_t *b = make_st("{\"a\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[0,8]},"
                         "\"b\":{\"dtype\":\"U8\",\"shape\":[3],\"data_offsets\":[10,13]}}  ",
                         16, &n);
    assert_int_equal(st_parse(&st, b, n, "ok.safetensors"), 0);
    assert_int_equal(st.n, 2);
    assert_int_equal(st_find(&st, "b")->data[0], 10);
    st_close(&st);
    free(b);

#define T(dt, shape, off) "{\"x\":{\"dtype\":\"" dt "\",\"shape\":" shape ",\"data_offsets\":" off "}}"
    expect_st_reject(T("F16", "[2]", "[0,4]"), 8, "unsupported dtype \"F16\"");
    expect_st_reject(T("BF16", "[2]", "[0,4]"), 8, "unsupported dtype");
    expect_st_reject(T("f32", "[2]", "[0,8]"), 8, "unsupported dtype");
    expect_st_reject(T("F32", "[2]", "[0,12]"), 8, "outside the data section");
    expect_st_reject(T("F32", "[2]", "[4,2]"), 8, "outside the data section");
    expect_st_reject(T("F32", "[2]", "[0,4]"), 8, "span 4 bytes, shape and dtype need 8");
    expect_st_reject(T("F32", "[2]", "[18446744073709551615,18446744073709551623]"), 8, "data_offsets");
    expect_st_reject(T("F32", "[2]", "[9223372036854775808,9223372036854775816]"), 8, "outside");
    expect_st_reject(T("F32", "[2]", "[0]"), 8, "data_offsets");
    expect_st_reject(T("F32", "[2]", "[0,8,9]"), 8, "data_offsets");
    expect_st_reject(T("F32", "[2]", "[-8,0]"), 8, "data_offsets");
    expect_st_reject(T("F32", "[2]", "[0.5,8.5]"), 8, "data_offsets");
    expect_st_reject(T("F32", "[2]", "\"0,8\""), 8, "data_offsets");
    expect_st_reject(T("F32", "[-2]", "[0,8]"), 8, "shape[0]");
    expect_st_reject(T("F32", "[2.5]", "[0,8]"), 8, "shape[0]");
    expect_st_reject(T("F32", "[\"2\"]", "[0,8]"), 8, "shape[0]");
    expect_st_reject(T("F32", "2", "[0,8]"), 8, "\"shape\"");
    expect_st_reject(T("F32", "[1,1,1,1,1,1,1,1,1]", "[0,4]"), 8, "rank 9");
    expect_st_reject(T("F32", "[4294967296,4294967296]", "[0,8]"), 8, "overflows");
    expect_st_reject(T("F32", "[9007199254740992,9007199254740992]", "[0,8]"), 8, "overflows");
    expect_st_reject(T("F32", "[4611686018427387904]", "[0,8]"), 8, "shape[0]");
    expect_st_reject(T("F32", "[2305843009213693952]", "[0,8]"), 8, "shape[0]");
    expect_st_reject(T("F32", "[4503599627370496]", "[0,8]"), 8, "span 8 bytes");
    expect_st_reject("{\"x\":{\"shape\":[2],\"data_offsets\":[0,8]}}", 8, "\"dtype\"");
    expect_st_reject("{\"x\":{\"dtype\":\"F32\",\"data_offsets\":[0,8]}}", 8, "\"shape\"");
    expect_st_reject("{\"x\":{\"dtype\":\"F32\",\"shape\":[2]}}", 8, "data_offsets");
    expect_st_reject("{\"x\":[1,2]}", 8, "not an object");
    expect_st_reject("{\"x\":{\"dtype\":1,\"shape\":[2],\"data_offsets\":[0,8]}}", 8, "dtype");
    expect_st_reject("{\"a\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[0,8]},"
                     "\"b\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[4,12]}}",
                     16, "overlap");
    expect_st_reject("{\"a\":{\"dtype\":\"F32\",\"shape\":[4],\"data_offsets\":[0,16]},"
                     "\"z\":{\"dtype\":\"U8\",\"shape\":[0],\"data_offsets\":[3,3]},"
                     "\"b\":{\"dtype\":\"U8\",\"shape\":[1],\"data_offsets\":[8,9]}}",
                     16, "overlap");
    expect_st_reject("{\"a\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[0,8]},"
                     "\"b\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[0,8]}}",
                     16, "overlap");
    expect_st_reject("{\"a\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[0,8]},"
                     "\"a\":{\"dtype\":\"F32\",\"shape\":[2],\"data_offsets\":[8,16]}}",
                     16, "duplicate key \"a\"");
    expect_st_reject("{\"__metadata__\":{\"k\":1}}", 0, "metadata \"k\" is not a string");
    expect_st_reject("{\"__metadata__\":[]}", 0, "\"__metadata__\" is not an object");
    expect_st_reject("[1,2,3]", 0, "does not start with '{'");
    expect_st_reject("{\"a\":1", 0, "JSON error");
    expect_st_reject("{}x", 0, "trailing characters");
    expect_st_reject(" {}", 0, "does not start with '{'");
#undef T
    /* empty metadata and empty tables are fine; zero-size tensors may share offsets */
    b = make_st("{\"__metadata__\":{},\"e\":{\"dtype\":\"I32\",\"shape\":[0,5],\"data_offsets\":[0,0]},"
                "\"f\":{\"dtype\":\"I32\",\"shape\":[0],\"data_offsets\":[0,0]}}",
                0, &n);
    assert_int_equal(st_parse(&st, b, n, "ok.safetensors"), 0);
    assert_int_equal(st.n, 2);
    st_close(&st);
    free(b);

    /* header length field: beyond the file, 2^63, 2^64 - 1, above 100 MB */
    b = make_st("{}", 0, &n);
    assert_int_equal(st_parse(&st, b, n, "ok.safetensors"), 0);
    st_close(&st);
    const uint64_t lens[] = {3, 1000, UINT64_C(1) << 63, UINT64_MAX, (UINT64_C(1) << 32) + 2};
    for (int k = 0; k < 5; k++) {
        for (int i = 0; i < 8; i++) b[i] = (uint8_t)(lens[k] >> (8 * i));
        assert_fails(st_parse(&st, b, n, "hostile.safetensors"), "hostile.safetensors", "beyond file size");
    }
    free(b);
    b = calloc(1, 8 + 2);
    b[8] = '{';
    b[9] = '}';
    assert_fails(st_parse(&st, b, 8, "hostile.safetensors"), "hostile.safetensors", "header length 0");
    free(b);
    char empty[512];
    tmp_path(empty, sizeof empty, "empty.safetensors");
    assert_int_equal(mola_write_file(empty, "", 0), 0);
    assert_fails(st_open(&st, empty), "empty.safetensors", "empty file");
    assert_null(st.file);
    assert_fails(st_open(&st, "tests/data/io"), "tests/data/io", "is a directory");
    assert_fails(st_open(&st, "tests/data/io/none.safetensors"), "none.safetensors", "No such file");
    assert_fails(st_open(&st, "tests/data/io/f32_1d.npy"), "f32_1d.npy", "beyond file size");
}

static void st_truncated_everywhere(void **state)
{
    size_t n;
    uint8_t *full = slurp("tests/data/io/small.safetensors", &n);
    for (size_t cut = 0; cut < n; cut++) {
        uint8_t *b = malloc(cut + 1);
        memcpy(b, full, cut);
        safetensors st;
        mola_clear_error();
        int rc = st_parse(&st, b, cut, "cut.safetensors");
        if (rc != -1) fail_msg("cut at %zu accepted", cut);
        assert_fails(rc, "cut.safetensors", "");
        free(b);
    }
    safetensors st;
    assert_fails(st_parse(&st, full, 0, "cut.safetensors"), "cut.safetensors", "empty file");
    assert_fails(st_parse(&st, full, 5, "cut.safetensors"), "cut.safetensors", "header length cut off");
    assert_fails(st_parse(&st, full, 100, "cut.safetensors"), "cut.safetensors", "beyond file size");
    assert_fails(st_parse(&st, full, n - 1, "cut.safetensors"), "cut.safetensors", "outside the data section");
    free(full);
}

/* ---- fuzz regressions ------------------------------------------------- */

/* Replay tests/fuzz/regress/<target>-*: each must be handled (accepted or
 * rejected with a message), never crash; under SANITIZE=1 also no leak. */
static void fuzz_regressions(void **state)
{
    DIR *d = opendir("tests/fuzz/regress");
    if (!d) skip();
    struct dirent *e;
    int count = 0;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') continue;
        /* the text and control parsers' findings: tests/test_fuzz_regress.c */
        if (!strncmp(e->d_name, "mocap-", 6) || !strncmp(e->d_name, "caption-", 8) ||
            !strncmp(e->d_name, "control-", 8) || !strncmp(e->d_name, "vocab-", 6) ||
            !strncmp(e->d_name, "q8-", 3) || /* tests/test_fuzz_q8.c */
            !strncmp(e->d_name, "clip_", 5)) /* tests/test_clip.c */
            continue;
        char path[512];
        snprintf(path, sizeof path, "tests/fuzz/regress/%s", e->d_name);
        size_t n;
        uint8_t *b = slurp(path, &n);
        mola_clear_error();
        int rc = 0;
        if (!strncmp(e->d_name, "npy", 3)) {
            tensor t;
            rc = npy_parse(b, n, path, &t);
            tensor_free(&t);
        } else if (!strncmp(e->d_name, "safetensors", 11)) {
            safetensors st;
            rc = st_parse(&st, b, n, path);
            if (rc == 0) st_close(&st);
        } else if (!strncmp(e->d_name, "json", 4)) {
            json j;
            rc = json_parse((const char *)b, n, path, &j);
            if (rc == 0) json_free(&j);
        } else {
            fail_msg("%s: unknown regression target (want npy-*, safetensors-*, json-*)", path);
        }
        if (rc != 0) assert_non_null(strstr(mola_last_error(), path));
        free(b);
        count++;
    }
    closedir(d);
    print_message("replayed %d fuzz regression inputs\n", count);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(npy_golden_read),         cmocka_unit_test(npy_golden_write),
        cmocka_unit_test(npy_roundtrip),           cmocka_unit_test(npy_golden_rejections),
        cmocka_unit_test(npy_hostile_headers),     cmocka_unit_test(npy_truncated_everywhere),
        cmocka_unit_test(npy_writer_errors),       cmocka_unit_test(json_valid),
        cmocka_unit_test(json_hostile),            cmocka_unit_test(json_truncated_everywhere),
        cmocka_unit_test(json_strbuf),             cmocka_unit_test(st_golden),
        cmocka_unit_test(st_writer_roundtrip),     cmocka_unit_test(st_hostile),
        cmocka_unit_test(st_truncated_everywhere), cmocka_unit_test(fuzz_regressions),
    };
    return cmocka_run_group_tests(tests, setup_tmp, teardown_tmp);
}
