/* fuzz_control.c — libFuzzer target for control files as `mola edit` reads
 * them (ref/data/controls.c): ctrl_read (float32 (N, 22, 3), N within the model's
 * frame range, finite, not all zeros) and ctrl_build's file specs
 * (path:FILE, inbetween:FILE, upper:FILE).  The first byte picks the reader
 * (byte % 4), the rest is the file, written to a private temporary file
 * because these readers take a path.
 * Properties checked beyond "no crash, no leak, no UB" (ASan/UBSan):
 *  - a rejection records a one-line message naming the file (or the spec)
 *    and returns no data;
 *  - an accepted control has the asked shape, is finite and ctrl_count > 0
 *    (ctrl_read), or N in [1, frames asked] (ctrl_build).
 * fuzz-sources: ref/io/util.c ref/io/npy.c ref/data/controls.c ref/data/synth.c ref/data/features.c ref/infer/motion.c ref/kernels/kernels.c ref/text/text.c arch/mola_text.c arch/mola_arch.c -lopenblas */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "data/controls.h"
#include "io/io.h"
#include "io/util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char path[64];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!path[0]) snprintf(path, sizeof path, "/tmp/fuzz_control-%ld.npy", (long)getpid());
    if (size < 1) return 0;
    FILE *f = fopen(path, "wb");
    if (!f) abort();
    if (size > 1 && fwrite(data + 1, 1, size - 1, f) != size - 1) abort();
    if (fclose(f)) abort();
    const int mode = data[0] % 4;
    const int J = 22, min_frames = 2, max_frames = 196; /* small files fit fuzz.sh -max_len */
    mola_clear_error();
    if (mode == 0) {
        tensor t;
        if (ctrl_read(path, &t, J, min_frames, max_frames) != 0) {
            if (!strstr(mola_last_error(), path) || strchr(mola_last_error(), '\n') || t.data) abort();
            return 0;
        }
        if (t.ndim != 3 || t.shape[0] < min_frames || t.shape[0] > max_frames || t.shape[1] != J || t.shape[2] != 3)
            abort();
        for (int64_t i = 0; i < t.size; i++)
            if (!isfinite(((const float *)t.data)[i])) abort();
        if (ctrl_count((const float *)t.data, (int)t.shape[0], J) <= 0) abort();
        tensor_free(&t);
        return 0;
    }
    static const char *const kind[3] = { "path:", "inbetween:", "upper:" };
    char spec[128];
    snprintf(spec, sizeof spec, "%s%s", kind[mode - 1], path);
    float *out = NULL;
    int N = mode == 2 ? 0 : 60;
    if (ctrl_build(&out, &N, J, spec, 2.0) != 0) {
        if (!strstr(mola_last_error(), path) || strchr(mola_last_error(), '\n') || out) abort();
        return 0;
    }
    if (N < 1 || (mode != 2 && N > 60)) abort();
    for (long i = 0; i < (long)N * J * 3; i++)
        if (!isfinite(out[i])) abort();
    free(out);
    return 0;
}
