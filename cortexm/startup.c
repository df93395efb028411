/* startup.c — vector table and reset handler of the Arm device programs (the startup
 * of the Arm rows of cortexm/targets.tsv).  It is the whole C runtime: the stack is
 * the linker script's (__stack_top, the top of RAM: cortexm/sections_arm.ld), .data is
 * copied from flash, .bss cleared, then main runs and its status goes to plat_exit.
 * No crt0 of the C library (-nostartfiles): rdimon's _start would replace the stack
 * and heap with the debugger's SYS_HEAPINFO answer, which on mps3-an547 puts the heap
 * limit below the end of .bss (doc/porting.md "The platform layer").  No heap.
 *
 * On cores with an FPU or MVE the coprocessors are enabled (CPACR), so code built
 * without -mgeneral-regs-only (the vector kernels, fixed/*_mve.c) may use them; on
 * Armv8-M the main stack limit (MSPLIM) is the end of .bss, so an overflowing stack
 * faults instead of overwriting data; on Armv6-M builds unaligned accesses trap
 * (CCR.UNALIGN_TRP; a no-op on a real M0/M0+, where they always do) so the v6-M build
 * behaves as on an M0+ when it runs on qemu's Cortex-M3 (mps2-an385).
 * Faults end the run through plat_fault.  C99. */
#include <stdint.h>

#include "platform.h"

extern uint32_t __data_load, __data_start, __data_end, __bss_start__, __bss_end__, __stack_top;
int main(void);

#define SCB_CCR (*(volatile uint32_t *)0xE000ED14u)
#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)

void Reset_Handler(void);
void Fault_Handler(void);
void Ignore_Handler(void);
void SysTick_Handler(void) __attribute__((weak, alias("Ignore_Handler")));

void Reset_Handler(void)
{
#if defined(__ARM_ARCH_8M_MAIN__) || defined(__ARM_ARCH_8M_BASE__) || defined(__ARM_ARCH_8_1M_MAIN__)
    __asm__ volatile("msr msplim, %0" : : "r"(&__bss_end__));
#endif
#if defined(__ARM_FP) || defined(__ARM_FEATURE_MVE)
    SCB_CPACR |= 0xFu << 20; /* CP10, CP11: full access */
    __asm__ volatile("dsb\n isb" ::: "memory");
#endif
#if defined(__ARM_ARCH_6M__)
    SCB_CCR |= 1u << 3; /* UNALIGN_TRP */
#endif
    uint32_t *src = &__data_load, *dst = &__data_start;
    while (dst < &__data_end) *dst++ = *src++;
    for (dst = &__bss_start__; dst < &__bss_end__; dst++) *dst = 0;
    plat_exit(main());
}

void Fault_Handler(void)
{
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    plat_fault(ipsr & 0x1FFu);
}

void Ignore_Handler(void) {}

__attribute__((section(".isr_vector"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&__stack_top), Reset_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, 0, 0, 0, Fault_Handler, Fault_Handler, 0, Fault_Handler, SysTick_Handler,
};
