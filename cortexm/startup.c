/* startup.c — vector table and reset handler of the Cortex-M test program.
 * Copies .data from flash, clears .bss, then enters newlib's rdimon crt0
 * (_start: semihosting setup, constructors, main, exit).  Faults end the run
 * through semihosting with a failure status instead of locking qemu up. */
#include <stdint.h>

extern uint32_t __data_load, __data_start, __data_end, __bss_start__, __bss_end__, __stack_top;
extern void _start(void);

static void semihost_exit_failure(void)
{
    /* SYS_EXIT (0x18) with ADP_Stopped_RunTimeErrorUnknown (0x20023): qemu exits with status 1 */
    __asm__ volatile("movs r0, #0x18\n ldr r1, =0x20023\n bkpt 0xab\n" ::: "r0", "r1", "memory");
    for (;;) {
    }
}

void Reset_Handler(void);
void Fault_Handler(void);
void Ignore_Handler(void);
/* a program that counts SysTick wraps defines it (cortexm/gen_main.c on the Armv8-M boards) */
void SysTick_Handler(void) __attribute__((weak, alias("Ignore_Handler")));
void Ignore_Handler(void) {}

void Reset_Handler(void)
{
#if defined(__ARM_FEATURE_MVE)
    /* M55: Helium shares the FPU's coprocessor access (CP10, CP11); fixed/kernels_mve.c uses it */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm__ volatile("dsb\n isb" ::: "memory");
#endif
    uint32_t *src = &__data_load, *dst = &__data_start;
    while (dst < &__data_end) *dst++ = *src++;
    for (dst = &__bss_start__; dst < &__bss_end__; dst++) *dst = 0;
    _start();
    semihost_exit_failure();
}

void Fault_Handler(void) { semihost_exit_failure(); }

__attribute__((section(".isr_vector"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&__stack_top), Reset_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, 0, 0, 0, 0, Fault_Handler, Fault_Handler, 0, Fault_Handler, SysTick_Handler,
};
