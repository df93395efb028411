/* link_gen.ld — the memory map of the whole-generation program (cortexm/gen_main.c) on the
 * mps2 boards of qemu (an385 M3 running the v6-M build, an386 M4F, an500 M7): code and the
 * model's const arrays in the 4 MiB ZBT SSRAM1 at 0x00000000 (the "flash"), data, bss, heap
 * and stack in the 4 MiB SSRAM2&3 at 0x20000000.  The sections are those of link.ld; the
 * program's RAM use (its static pool, .data/.bss) is printed by the map file gen.map. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(Reset_Handler)
__stack_top = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
    .text : {
        KEEP(*(.isr_vector))
        *(.text*)
        KEEP(*(.init)) KEEP(*(.fini))
        *(.rodata*)
        . = ALIGN(4);
        __preinit_array_start = .; KEEP(*(.preinit_array*)) __preinit_array_end = .;
        __init_array_start = .; KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array*)) __init_array_end = .;
        __fini_array_start = .; KEEP(*(SORT(.fini_array.*))) KEEP(*(.fini_array*)) __fini_array_end = .;
    } > FLASH
    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx : { __exidx_start = .; *(.ARM.exidx* .gnu.linkonce.armexidx.*) __exidx_end = .; } > FLASH
    . = ALIGN(8);
    __data_load = .;
    .data : AT(__data_load) {
        __data_start = .;
        *(.data*)
        . = ALIGN(8);
        __data_end = .;
    } > RAM
    .bss (NOLOAD) : {
        __bss_start__ = .;
        *(.bss*) *(COMMON)
        . = ALIGN(8);
        __bss_end__ = .;
    } > RAM
    end = .;        /* newlib's heap starts here (_sbrk) */
    __end__ = .;
    __HeapLimit = __stack_top - 8K;
}
