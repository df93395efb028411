/* startup_rv.S — the startup of the RISC-V rows of cortexm/targets.tsv (machine mode,
 * qemu virt with -bios none: execution starts at the start of DRAM, 0x80000000, where
 * cortexm/sections_riscv.ld puts .text.start).  The stack is the linker script's
 * (__stack_top, the top of RAM), gp its __global_pointer$; .data is copied from flash,
 * .bss cleared, every trap goes to plat_fault(mcause), main's status to plat_exit.
 * No crt0 of the C library (-nostartfiles), no heap, no thread-local storage
 * (sections_riscv.ld asserts there is none). */
    /* the CSR instructions are the Zicsr extension: -march=rv32imac (which selects the
     * C library's rv32imac multilib) does not name it for gcc 12 */
    .option arch, +zicsr
    .section .text.start, "ax"
    .globl _start
_start:
    .option push
    .option norelax
    la gp, __global_pointer$
    .option pop
    la sp, __stack_top
    la t0, trap
    csrw mtvec, t0
    la a0, __data_start
    la a1, __data_end
    la a2, __data_load
1:  bgeu a0, a1, 2f
    lw t0, 0(a2)
    sw t0, 0(a0)
    addi a0, a0, 4
    addi a2, a2, 4
    j 1b
2:  la a0, __bss_start__
    la a1, __bss_end__
3:  bgeu a0, a1, 4f
    sw zero, 0(a0)
    addi a0, a0, 4
    j 3b
4:  call main
    call plat_exit

    .balign 4
trap:
    csrr a0, mcause
    la sp, __stack_top
    call plat_fault
