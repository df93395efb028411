/* fuzz_clip_file.c — libFuzzer target for clip_parse (ref/text/clip.c): the CLIP
 * text file of tools/convert_clip.py (safetensors header, metadata format and
 * clip_config, every tensor name and shape, the merges tensor), then one
 * caption through the model when the file is accepted.
 * Properties beyond "no crash, no leak, no UB":
 *  - a rejection records a message naming the input;
 *  - an accepted file encodes a caption or refuses it by name (huge finite
 *    weights may overflow to Inf and NaN: arithmetic, not a defect of the reader).
 * Seeds: tests/fuzz/corpus/clip_file/ (small files made by tools/convert_clip.py).
 * fuzz-max-len: 400000
 * fuzz-sources: ref/io/util.c ref/io/npy.c ref/io/json.c ref/io/safetensors.c ref/text/clip.c ref/text/clip_tokenizer.c ref/text/clip_unicode.c ref/text/clip_entities.c ref/kernels/kernels.c arch/mola_arch.c -lopenblas */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "text/clip.h"
#include "io/io.h"
#include "io/util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    clip_model m;
    mola_clear_error();
    if (clip_parse(&m, data, size, "fuzz.safetensors")) {
        if (!strstr(mola_last_error(), "fuzz.safetensors")) abort();
        return 0;
    }
    float *out = malloc((size_t)m.cfg.embed * sizeof *out);
    if (!out) abort();
    if (clip_encode_text(&m, out, NULL, "a person walks", "--text") != 0 && !strstr(mola_last_error(), "--text"))
        abort();
    free(out);
    clip_free(&m);
    return 0;
}
