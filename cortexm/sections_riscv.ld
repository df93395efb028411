/* sections_riscv.ld — the sections of every RISC-V device program; the regions CODE,
 * FLASH and RAM as in cortexm/sections_arm.ld (cortexm/memory_ld.sh writes them from
 * cortexm/targets.tsv and INCLUDEs this file).  .text.start (cortexm/startup_rv.S)
 * comes first: qemu virt with -bios none starts at the start of DRAM.  The small data
 * (.sdata, .sbss) sits around __global_pointer$ for gp-relative addressing. */
OUTPUT_ARCH(riscv)
ENTRY(_start)
__stack_top = ORIGIN(RAM) + LENGTH(RAM);
PROVIDE(__stack_min = 4K);

SECTIONS
{
    .text : {
        KEEP(*(.text.start))
        *(.text .text.*)
    } > CODE
    .rodata : {
        . = ALIGN(8);
        *(.rodata .rodata.* .srodata .srodata.*)
    } > FLASH
    .data : ALIGN(8) {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(8);
        __global_pointer$ = . + 0x800;
        *(.sdata .sdata.*)
        . = ALIGN(8);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);
    .tdata : { *(.tdata .tdata.*) } > RAM AT > FLASH
    .tbss : { *(.tbss .tbss.*) } > RAM
    .bss (NOLOAD) : {
        __bss_start__ = .;
        *(.sbss .sbss.*) *(.bss .bss.*) *(COMMON)
        . = ALIGN(8);
        __bss_end__ = .;
    } > RAM
    ASSERT(SIZEOF(.tdata) + SIZEOF(.tbss) == 0, "thread-local data: cortexm/startup_rv.S sets up no tp")
    ASSERT(__stack_top - __bss_end__ >= __stack_min, "RAM: .data + .bss leave less than __stack_min bytes of stack (cortexm/targets.tsv)")
}
