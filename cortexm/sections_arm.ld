/* sections_arm.ld — the sections of every Arm device program; the MEMORY regions come
 * from the target's row of cortexm/targets.tsv (cortexm/memory_ld.sh writes them, then
 * INCLUDEs this file):
 *   CODE   the vector table and the code (defaults to FLASH);
 *   FLASH  constants (the model's and the vectors' const arrays stay here: no RAM)
 *          and the load image of .data;
 *   RAM    .data, .bss, then the stack down from the top (__stack_top).
 * The link fails, naming the reason, when the stack would get less than __stack_min
 * bytes (4 KiB unless the Makefile passes --defsym __stack_min=...).  No heap. */
ENTRY(Reset_Handler)
__stack_top = ORIGIN(RAM) + LENGTH(RAM);
PROVIDE(__stack_min = 4K);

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
    end = .;
    __end__ = .;
    ASSERT(__stack_top - __bss_end__ >= __stack_min, "RAM: .data + .bss leave less than __stack_min bytes of stack (cortexm/targets.tsv)")
}
