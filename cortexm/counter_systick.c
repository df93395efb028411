/* counter_systick.c — the counter "systick" of cortexm/targets.tsv: SysTick, which every
 * Cortex-M of the table has (the CMSDK APB timer of the mps2 boards is not at the same
 * address on every board: 0x40000000 BusFaults on mps3-an547), made 64-bit by counting
 * its wraps in SysTick_Handler (cortexm/startup.c's vector table names it).
 * It counts the processor clock; under `qemu -icount shift=0` virtual time advances 1 ns
 * per instruction, so ticks x (instructions per tick) is an instruction count.  The
 * instructions per tick are calibrated on a loop of known length.  C99. */
#include <stdint.h>

#include "platform.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SCB_ICSR (*(volatile uint32_t *)0xE000ED04u)
#define ICSR_PENDSTSET (1u << 26)
#define ICSR_PENDSTCLR (1u << 25)

static volatile uint32_t wraps;
static uint32_t ipt_x1000; /* instructions per tick x 1000 */

void SysTick_Handler(void);
void SysTick_Handler(void) { wraps = wraps + 1u; }

uint64_t plat_now(void)
{
    uint32_t primask;
    __asm__ volatile("mrs %0, primask" : "=r"(primask));
    __asm__ volatile("cpsid i" ::: "memory");
    uint32_t hi = wraps, v = SYST_CVR;
    if (SCB_ICSR & ICSR_PENDSTSET) { /* wrapped, not yet counted: v may be either side */
        v = SYST_CVR;
        hi++;
    }
    if (!(primask & 1u)) __asm__ volatile("cpsie i" ::: "memory");
    /* one period is RVR + 1 = 2^24 ticks: 0xFFFFFF (just reloaded) is tick 1 of it, 1 is
     * tick 0xFFFFFF, 0 (the wrap pended, counted in hi) tick 2^24 = tick 0 of the next */
    return ((uint64_t)hi << 24) + ((0x1000000u - (v & 0xFFFFFFu)) & 0xFFFFFFu);
}

static void spin(uint32_t n) /* 2 n instructions */
{
#if defined(__ARM_ARCH_6M__)
    __asm__ volatile("1: sub %0, #1\n bne 1b\n" : "+l"(n) : : "cc"); /* divided syntax: 16-bit SUBS */
#else
    __asm__ volatile("1: subs %0, %0, #1\n bne 1b\n" : "+l"(n) : : "cc");
#endif
}

int plat_counter_start(void)
{
    SYST_CSR = 0;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0;  /* any write clears it: reloads at the next tick */
    SYST_CSR = 7u; /* enable, wrap interrupt, processor clock */
    for (int i = 0; i < 1000000 && SYST_CVR == 0; i++) {
    }
    SCB_ICSR = ICSR_PENDSTCLR;
    wraps = 0;
    const uint64_t t0 = plat_now();
    spin(4000000u); /* 8 000 000 instructions (+ a few) */
    const uint64_t ticks = plat_now() - t0;
    if (ticks == 0) return -1;
    ipt_x1000 = (uint32_t)((8000000ull * 1000u + ticks / 2u) / ticks);
    return 0;
}

uint64_t plat_instructions(uint64_t t0) { return (plat_now() - t0) * ipt_x1000 / 1000u; }
