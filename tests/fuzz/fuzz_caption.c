/* fuzz_caption.c — libFuzzer target for HumanML3D caption lines, ds_parse_caption
 * (ref/data/dataset.c): "caption#word/TAG word/TAG ...#start#end".  The input is one
 * line (it may hold any bytes, NUL included: the parser gets the bytes up to the
 * first NUL, as it would from a file read line by line).
 * Properties checked beyond "no crash, no leak, no UB" (ASan/UBSan):
 *  - a rejection records a one-line message naming the input;
 *  - an accepted caption has 0 <= start <= end (finite), a caption string and
 *    tokens that are all within bounds.
 * fuzz-sources: ref/io/util.c ref/data/dataset.c ref/text/text.c ref/io/npy.c ref/infer/motion.c ref/kernels/kernels.c arch/mola_text.c arch/mola_arch.c -lopenblas */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "data/dataset.h"
#include "io/util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char *line = malloc(size + 1);
    if (!line) return 0;
    memcpy(line, data, size);
    line[size] = 0;
    ds_caption cap;
    memset(&cap, 0, sizeof cap);
    mola_clear_error();
    if (ds_parse_caption(&cap, line, "fuzz.txt") != 0) {
        if (!strstr(mola_last_error(), "fuzz.txt")) abort();
        if (strchr(mola_last_error(), '\n')) abort();
        free(line);
        return 0;
    }
    free(line);
    if (!cap.text) abort();
    if (!isfinite(cap.start) || !isfinite(cap.end) || cap.start < 0 || cap.start > cap.end) abort();
    if (cap.n_tokens < 0 || (cap.n_tokens > 0 && !cap.tokens)) abort();
    for (int i = 0; i < cap.n_tokens; i++)
        if (!memchr(cap.tokens[i].word, 0, sizeof cap.tokens[i].word)) abort();
    ds_caption_free(&cap);
    return 0;
}
