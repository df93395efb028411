/* link_gen_an547.ld — the whole-generation / fuzz memory map on qemu's mps3-an547 (Cortex-M55,
 * booting in the secure state): the vector table and code in the secure alias of the 512 KiB
 * ITCM (0x10000000), constants (the 1.1 MiB model image) in the 8 MiB QSPI flash
 * (0x38000000), RAM in the 4 MiB SRAM at 0x31000000.  Sections: cortexm/link_gen_sections.ld. */
MEMORY
{
    CODE  (rx)  : ORIGIN = 0x10000000, LENGTH = 512K
    FLASH (rx)  : ORIGIN = 0x38000000, LENGTH = 8M
    RAM   (rwx) : ORIGIN = 0x31000000, LENGTH = 4M
}
INCLUDE cortexm/link_gen_sections.ld
