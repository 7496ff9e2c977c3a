/* m4.ld -- linker script of the Cortex-M4F image for QEMU's mps2-an386
 * (code memory at 0x00000000, SRAM at 0x20000000; shared/spec/ENVIRONMENT.md).
 * FLASH stands for the MCU's flash: code, constants, the table and the initial
 * values of .data. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 256K
}

ENTRY(vsa_m4_reset)
vsa_m4_stack_size = 16K;

SECTIONS
{
    .text :
    {
        KEEP(*(.vsa_m4_vectors))
        KEEP(*(.text.vsa_m4_marks))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx*) } > FLASH

    .data :
    {
        vsa_m4_data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        vsa_m4_data_end = .;
    } > RAM AT > FLASH
    vsa_m4_data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        vsa_m4_bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        vsa_m4_bss_end = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        vsa_m4_stack_bottom = .;
        . += vsa_m4_stack_size;
        vsa_m4_stack_top = .;
    } > RAM
}
