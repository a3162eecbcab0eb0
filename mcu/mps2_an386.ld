/* Memory layout for qemu's mps2-an386 (Cortex-M4F), cut to the size of the
 * microcontrollers sonarmap is meant for: the board has 4 MiB of code RAM
 * at 0x0 and 4 MiB of data RAM at 0x20000000, but we link into 512 KiB of
 * "flash" and 256 KiB of RAM so that outgrowing a real part fails the link.
 * No heap: nothing here gives malloc any memory. */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 512K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 256K
}

/* Main stack, at the top of RAM; the report says how much the library needs. */
STACK_BYTES = DEFINED(STACK_BYTES) ? STACK_BYTES : 4K;

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH

    .text : {
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .data : {
        . = ALIGN(4);
        __data_start__ = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end__ = .;
    } > RAM AT > FLASH
    __data_load__ = LOADADDR(.data);

    .bss (NOLOAD) : {
        . = ALIGN(4);
        __bss_start__ = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end__ = .;
    } > RAM

    .stack (NOLOAD) : {
        . = ALIGN(8);
        . += STACK_BYTES;
        __stack_top__ = .;
    } > RAM

    /DISCARD/ : { *(.ARM.attributes) }
}

ASSERT(__stack_top__ <= ORIGIN(RAM) + LENGTH(RAM), "RAM overflow: .data + .bss + stack exceed 256 KiB")
