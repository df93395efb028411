/* link_gen_an505.ld — the whole-generation / fuzz memory map on qemu's mps2-an505 (Cortex-M33,
 * booting in the secure state): code and constants in the secure alias of the 4 MiB ZBT
 * SSRAM1 (0x10000000, where the reset vector table is), RAM in the secure alias of the
 * 4 MiB SSRAM2&3 (0x38000000).  Sections: cortexm/link_gen_sections.ld. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x10000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x38000000, LENGTH = 4M
}
REGION_ALIAS("CODE", FLASH);
INCLUDE cortexm/link_gen_sections.ld
