/* bench_clip.c — the C side of bench/clip_bench.py: loads a CLIP text file
 * once (ref/text/clip.h), then answers lines on stdin:
 *   "run N CAPTION"  -> N times clip_encode_text(CAPTION) (tokenizer + the
 *                       transformer up to the end-of-text row); prints the
 *                       seconds taken and the first float, one line
 *   "quit"
 * so that the Python driver can alternate C and PyTorch blocks without
 * re-reading the 242 MiB file each time. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "text/clip.h"
#include "io/util.h"

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: bench_clip CLIP.safetensors\n");
        return 2;
    }
    clip_model m;
    if (clip_load(&m, argv[1])) {
        fprintf(stderr, "bench_clip: %s\n", mola_last_error());
        return 2;
    }
    float *out = malloc((size_t)m.cfg.embed * sizeof *out);
    char line[8192];
    printf("ready\n");
    fflush(stdout);
    while (out && fgets(line, sizeof line, stdin)) {
        int n = 0, used = 0;
        if (sscanf(line, "run %d %n", &n, &used) != 1 || n < 1) break;
        line[strcspn(line, "\n")] = 0;
        const double t0 = mola_now();
        for (int i = 0; i < n; i++)
            if (clip_encode_text(&m, out, NULL, line + used, "caption")) {
                fprintf(stderr, "bench_clip: %s\n", mola_last_error());
                return 2;
            }
        printf("%.9f %.9g\n", mola_now() - t0, out[0]);
        fflush(stdout);
    }
    free(out);
    clip_free(&m);
    return 0;
}
