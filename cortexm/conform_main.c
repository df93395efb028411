/* conform_main.c — `make conform-cortexm`, `make targets`: the fixed-point vectors of the
 * golden suite on a device of cortexm/targets.tsv (qemu, cortexm/platform.h), with the
 * report of the host's `mola conform --engine fixed` (conform/conform.c): one
 * "ok   fixed.kernel.ID  KERNEL  exact (out)" or "FAIL ..." line per vector (fast and
 * reference kernel both run), then "N passed, N failed".
 * The vectors are compiled in by tools/fixed_vectors_to_c.py, which checks every file
 * against its SHA-256 first; the host runner checks the same files against
 * vectors/MANIFEST.tsv.  Exit status 0 only when every vector matches. */
#include <stdint.h>
#include <stdio.h>

#include "fx_vectors.h"
#include "platform.h"

extern const fx_case fx_cases[];
extern const int fx_n_cases;

#ifndef WORK_BYTES
#define WORK_BYTES 24576
#endif
static uint64_t work[WORK_BYTES / 8];

int main(void)
{
    int pass = 0, fail = 0;
    for (int i = 0; i < fx_n_cases; i++) {
        const fx_case *c = &fx_cases[i];
        char id[160];
        snprintf(id, sizeof id, "fixed.kernel.%s", c->id);
        int ok = 1;
        for (int variant = 0; variant < 2 && ok; variant++) {
            fx_result r;
            const int st = fx_vector_run(c, variant, work, sizeof work, &r);
            const char *vn = variant ? "reference" : "fast";
            if (st == FX_DIFFER) {
                plat_printf("FAIL %-40s %-18s exact: first differing element out[%ld] = %ld, want %ld (%s kernel)\n", id,
                            c->kernel, (long)r.index, (long)r.got, (long)r.want, vn);
                ok = 0;
            } else if (st != FX_OK) {
                plat_printf("FAIL %-40s %-18s malformed vector: %s\n", id, c->kernel, r.why ? r.why : "no work memory");
                ok = 0;
            }
        }
        if (ok) plat_printf("ok   %-40s %-18s exact (out)\n", id, c->kernel);
        if (ok) pass++;
        else fail++;
    }
    plat_printf("%d passed, %d failed\n", pass, fail);
    return fail ? 1 : 0;
}
