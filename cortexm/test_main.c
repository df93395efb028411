/* test_main.c — the fixed-point kernel vectors on a Cortex-M, under qemu with semihosting.
 * The vectors are compiled in (tools/fixed_vectors_to_c.py); the report is the
 * host test's (tests/test_fixed_kernels.c): one "ok fixed/ID" / "FAIL fixed/ID"
 * line per vector, then "fixed kernels: N passed, N failed (V vectors x
 * fast/ref), checksum H".  Exit status 0 only when every vector matches. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fixed_kernels.h"
#include "fx_vectors.h"

extern const fx_case fx_cases[];
extern const int fx_n_cases;

#ifndef WORK_BYTES
#define WORK_BYTES 24576
#endif
static uint64_t work[WORK_BYTES / 8];

/* ---- cost: instructions per multiply-accumulate --------------------------
 * Under qemu -icount shift=0 every guest instruction advances virtual time by
 * 1 ns, and SysTick (processor clock) follows virtual time; the tick length in
 * instructions is calibrated on a loop of known length (2 instructions per
 * iteration).  A deterministic count, not a cycle count of real silicon. */
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static uint32_t ticks_since(uint32_t start) { return (start - SYST_CVR) & 0xFFFFFFu; }

static void spin(uint32_t n)
{
#if defined(__ARM_ARCH_6M__)
    __asm__ volatile("1: sub %0, #1\n bne 1b\n" : "+l"(n) : : "cc"); /* divided syntax: 16-bit SUBS */
#else
    __asm__ volatile("1: subs %0, %0, #1\n bne 1b\n" : "+l"(n) : : "cc");
#endif
}

static uint32_t lcg_state = 12345u;
static int8_t rnd8(void)
{
    lcg_state = lcg_state * 1664525u + 1013904223u;
    return (int8_t)(lcg_state >> 24);
}

static void report(const char *name, uint32_t ticks, uint32_t inst_per_tick_x1000, uint32_t macs)
{
    /* instructions per MAC, times 100, in integers */
    const uint64_t inst_x1000 = (uint64_t)ticks * inst_per_tick_x1000;
    const uint32_t per_mac_x100 = (uint32_t)((inst_x1000 / 10u + macs / 2u) / macs);
    printf("bench %s: %lu MACs, %lu.%02lu instructions/MAC\n", name, (unsigned long)macs,
           (unsigned long)(per_mac_x100 / 100u), (unsigned long)(per_mac_x100 % 100u));
}

static void bench(void)
{
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5u; /* enable, processor clock, no interrupt */
    uint32_t t0 = SYST_CVR;
    spin(2000000u);
    const uint32_t cal = ticks_since(t0);
    if (cal == 0) {
        printf("bench: SysTick does not count here (run qemu with -icount shift=0)\n");
        return;
    }
    const uint32_t ipt_x1000 = (uint32_t)((4000000ull * 1000u + cal / 2u) / cal); /* instructions per tick x1000 */
    uint8_t *base = (uint8_t *)work;
    /* conv1d_s16 (Cin 64, T 32, K 3, Cout 48, pad 1): the VAE's k3 conv at the bundled width */
    {
        const int Cin = 64, T = 32, K = 3, Cout = 48;
        int16_t *x = (int16_t *)(void *)base, *o = x + Cin * T; // (Cin, T), (Cout, T)
        int8_t *w = (int8_t *)(o + Cout * T);                    // (Cout, Cin, K)
        int32_t *m = (int32_t *)(void *)(w + Cout * Cin * K), *e = m + Cout;
        void *scr = e + Cout + (Cout & 1); /* 8-aligned */
        for (int i = 0; i < Cin * T; i++) x[i] = (int16_t)(rnd8() * 256);
        for (int i = 0; i < Cout * Cin * K; i++) w[i] = rnd8();
        for (int i = 0; i < Cout; i++) m[i] = 1518500250, e[i] = -18;
        fx_conv1d_params p = {w, NULL, m, e, -32768, 32767, K, 1, 1, 1, FX_ACT_RELU, 0, 0, 0, 0};
        const uint32_t macs = (uint32_t)(Cin * K * T * Cout);
        t0 = SYST_CVR;
        conv1d_s16(o, x, &p, Cin, T, Cout, scr);
        report("conv1d_s16 64x32 k3 -> 48", ticks_since(t0), ipt_x1000, macs);
        t0 = SYST_CVR;
        conv1d_s16_ref(o, x, &p, Cin, T, Cout);
        report("conv1d_s16_ref 64x32 k3 -> 48", ticks_since(t0), ipt_x1000, macs);
    }
    /* linear_s16 (N 8, Din 256, Dout 32): a DiT projection at a small width */
    {
        const int N = 8, Din = 256, Dout = 32;
        int16_t *x = (int16_t *)(void *)base, *o = x + N * Din; // (N, Din), (N, Dout)
        int8_t *w = (int8_t *)(o + N * Dout);                    // (Dout, Din)
        int32_t *m = (int32_t *)(void *)(w + Dout * Din), *e = m + Dout;
        void *scr = e + Dout + (Dout & 1); /* linear_s16_buffer_size: 0 for the portable version */
        for (int i = 0; i < N * Din; i++) x[i] = (int16_t)(rnd8() * 256);
        for (int i = 0; i < Dout * Din; i++) w[i] = rnd8();
        for (int i = 0; i < Dout; i++) m[i] = 1518500250, e[i] = -18;
        const fx_linear_params p = {w, NULL, m, e, -32768, 32767};
        const uint32_t macs = (uint32_t)(N * Din * Dout);
        t0 = SYST_CVR;
        linear_s16(o, x, &p, N, Din, Dout, scr);
        report("linear_s16 8x256 -> 32", ticks_since(t0), ipt_x1000, macs);
        t0 = SYST_CVR;
        linear_s16_ref(o, x, &p, N, Din, Dout);
        report("linear_s16_ref 8x256 -> 32", ticks_since(t0), ipt_x1000, macs);
    }
}

int main(void)
{
#if defined(__ARM_FP)
    /* this program (not fixed/) is built with the FPU allowed, and gcc copies 8-byte
     * values (the kernel parameter structs) through d registers: enable CP10/CP11 */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm__ volatile("dsb\n isb" ::: "memory");
#endif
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
    bench();
    return fail ? 1 : 0;
}
