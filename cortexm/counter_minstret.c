/* counter_minstret.c — the counter "minstret" of cortexm/targets.tsv: the RISC-V
 * machine-mode instructions-retired CSR (minstret / minstreth on RV32), read without
 * a tear between its halves.  An exact instruction count on silicon; qemu derives it
 * from virtual time, so it counts instructions only under `-icount shift=0` (its
 * default is host time).  C99. */
#include <stdint.h>

#include "platform.h"

/* csrr is Zicsr, which -march=rv32imac does not name for gcc 12 (adding _zicsr to -march
 * would miss the C library's rv32imac multilib) */
#define CSRR(v, csr) __asm__ volatile(".option push\n .option arch, +zicsr\n csrr %0, " csr "\n .option pop" : "=r"(v))

uint64_t plat_now(void)
{
#if __riscv_xlen == 32
    uint32_t hi, lo, again;
    do {
        CSRR(hi, "minstreth");
        CSRR(lo, "minstret");
        CSRR(again, "minstreth");
    } while (hi != again);
    return ((uint64_t)hi << 32) | lo;
#else
    uint64_t v;
    CSRR(v, "minstret");
    return v;
#endif
}

int plat_counter_start(void)
{
    const uint64_t t0 = plat_now();
    for (volatile int i = 0; i < 100; i++) {
    }
    return plat_now() > t0 ? 0 : -1;
}

uint64_t plat_instructions(uint64_t t0) { return plat_now() - t0; }
