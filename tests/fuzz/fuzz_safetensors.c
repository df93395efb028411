/* fuzz_safetensors.c — libFuzzer target for st_parse (ref/io/safetensors.c):
 * the u64 header length, the JSON header and the tensor table.
 * Properties beyond "no crash, no leak, no UB":
 *  - a rejection records a message naming the input;
 *  - every accepted tensor lies inside the buffer (each byte is read, so
 *    ASan catches an out-of-range data pointer), nbytes = size * itemsize,
 *    and st_find / st_get_f32 agree with the table.
 * fuzz-sources: ref/io/util.c ref/io/npy.c ref/io/json.c ref/io/safetensors.c arch/mola_arch.c */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "io/util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    safetensors st;
    mola_clear_error();
    if (st_parse(&st, data, size, "fuzz.safetensors") != 0) {
        if (!strstr(mola_last_error(), "fuzz.safetensors")) abort();
        if (st.tensors || st.n) abort();
        return 0;
    }
    volatile unsigned sum = 0;
    for (int i = 0; i < st.n; i++) {
        const st_tensor *t = &st.tensors[i];
        if (t->data < data || t->nbytes > size || t->data + t->nbytes > data + size) abort();
        if ((size_t)t->size * (size_t)npy_itemsize(t->dtype) != t->nbytes) abort();
        for (size_t k = 0; k < t->nbytes; k++) sum += t->data[k];
        if (st_find(&st, t->name) != t) abort(); /* names are unique */
        if (t->dtype == NPY_F32) {
            float *f;
            if (st_get_f32(&st, t->name, t->ndim, t->shape, &f) != 0) abort();
            if (t->nbytes && memcmp(f, t->data, t->nbytes)) abort();
            free(f);
        }
    }
    for (int i = 0; i < st.n_meta; i++)
        if (!st_meta(&st, st.meta_keys[i])) abort();
    st_close(&st);
    return 0;
}
