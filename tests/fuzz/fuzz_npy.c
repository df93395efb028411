/* fuzz_npy.c — libFuzzer target for npy_parse (ref/io/npy.c).
 * Properties checked beyond "no crash, no leak, no UB" (ASan/UBSan):
 *  - a rejection records a message naming the input (error convention);
 *  - an accepted image re-serialises (npy_serialize) to a file that parses
 *    back to the same dtype, shape and bytes.
 * fuzz-sources: ref/io/util.c ref/io/npy.c */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "io/util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    tensor t, back;
    mola_clear_error();
    if (npy_parse(data, size, "fuzz.npy", &t) != 0) {
        if (!strstr(mola_last_error(), "fuzz.npy")) abort();
        if (t.data) abort();
        return 0;
    }
    uint8_t *buf;
    size_t n;
    if (npy_serialize(t.dtype, t.data, t.ndim, t.shape, &buf, &n) != 0) abort();
    if (npy_parse(buf, n, "again.npy", &back) != 0) abort();
    size_t bytes = (size_t)t.size * (size_t)npy_itemsize(t.dtype);
    if (back.dtype != t.dtype || back.ndim != t.ndim || back.size != t.size) abort();
    for (int i = 0; i < t.ndim; i++)
        if (back.shape[i] != t.shape[i]) abort();
    if (bytes && memcmp(back.data, t.data, bytes)) abort();
    free(buf);
    tensor_free(&back);
    tensor_free(&t);
    return 0;
}
