/* QEMU's mps2-an386 (ARM AN386: Cortex-M4 on the MPS2 board): 4 MiB ZBT SSRAM1 at 0x00000000
 * (code, read-only data, the vector table at the reset VTOR of 0) and 4 MiB ZBT SSRAM2/3 at
 * 0x20000000 (data, bss, the heap, then the stack at the top).  QEMU's hw/arm/mps2.c maps both as
 * RAM; the image is loaded with -kernel, which takes the initial SP and PC from the vectors. */
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

STACK_BYTES = 64K;
ENTRY(fw_reset)

SECTIONS
{
    .text :
    {
        LONG(__stack_top)        /* vector 0: the initial main stack pointer */
        KEEP(*(.vectors))        /* vectors 1..: reset, faults, SysTick (startup.c) */
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(8);
    } > CODE

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > CODE

    .data : ALIGN(8)
    {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(8);
        __data_end = .;
    } > RAM AT > CODE
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(8)
    {
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(8);
        __bss_end = .;
    } > RAM

    /* the heap: from the end of bss to the stack (_sbrk in syscalls.c) */
    __heap_start = ALIGN(__bss_end, 8);
    __stack_top = ORIGIN(RAM) + LENGTH(RAM);
    __stack_limit = __stack_top - STACK_BYTES;
    __heap_end = __stack_limit;
    ASSERT(__heap_start < __heap_end, "RAM overflow: data and bss reach the stack")
}
