/* test_main.c — the fixed-point kernel vectors on a Cortex-M, under qemu with semihosting.
 * The vectors are compiled in (tools/fixed_vectors_to_c.py); the report is the
 * host test's (tests/test_fixed_kernels.c): one "ok fixed/ID" / "FAIL fixed/ID"
 * line per vector, then "fixed kernels: N passed, N failed (V vectors x
 * fast/ref), checksum H".  Exit status 0 only when every vector matches. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fx_vectors.h"

extern const fx_case fx_cases[];
extern const int fx_n_cases;

#ifndef WORK_BYTES
#define WORK_BYTES 24576
#endif
static uint64_t work[WORK_BYTES / 8];

int main(void)
{
    int pass = 0, fail = 0;
    uint32_t checksum = 2166136261u;
    for (int i = 0; i < fx_n_cases; i++) {
        const fx_case *c = &fx_cases[i];
        for (int variant = 0; variant < 2; variant++) {
            fx_result r;
            const int st = fx_vector_run(c, variant, work, sizeof work, &r);
            if (variant == 0)
                for (int b = 0; b < 32; b += 8) checksum = (checksum ^ ((r.hash >> b) & 0xffu)) * 16777619u;
            if (st == FX_OK) {
                pass++;
                if (variant == 0) printf("ok fixed/%s (%d integers)\n", c->id, (int)r.n_out);
            } else if (st == FX_DIFFER) {
                fail++;
                printf("FAIL fixed/%s (%s): element %d is %ld, want %ld\n", c->id, variant ? "ref" : "fast",
                       (int)r.index, (long)r.got, (long)r.want);
            } else {
                fail++;
                printf("FAIL fixed/%s (%s): %s\n", c->id, variant ? "ref" : "fast", r.why);
            }
        }
    }
    printf("fixed kernels: %d passed, %d failed (%d vectors x fast/ref), checksum %08x\n", pass, fail, fx_n_cases,
           (unsigned)checksum);
    return fail ? 1 : 0;
}
