/* link_gen_sections.ld — the sections of link_gen.ld for the memory maps with a separate
 * CODE region (cortexm/link_gen_an505.ld, cortexm/link_gen_an547.ld: the generation, the
 * pipeline and the fuzz programs on the Armv8-M boards of qemu, M33 and M55): the vector
 * table and code in CODE, constants (the model's arrays) and the .data image in FLASH,
 * .data, .bss, heap and stack in RAM. */
ENTRY(Reset_Handler)
__stack_top = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
    .text : {
        KEEP(*(.isr_vector))
        *(.text*)
        KEEP(*(.init)) KEEP(*(.fini))
    } > CODE
    .rodata : {
        . = ALIGN(4);
        *(.rodata*)
        . = ALIGN(4);
        __preinit_array_start = .; KEEP(*(.preinit_array*)) __preinit_array_end = .;
        __init_array_start = .; KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array*)) __init_array_end = .;
        __fini_array_start = .; KEEP(*(SORT(.fini_array.*))) KEEP(*(.fini_array*)) __fini_array_end = .;
    } > FLASH
    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx : { __exidx_start = .; *(.ARM.exidx* .gnu.linkonce.armexidx.*) __exidx_end = .; } > FLASH
    .data : ALIGN(8) {
        __data_start = .;
        *(.data*)
        . = ALIGN(8);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);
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
