/* mps2-an386 (Cortex-M4F on MPS2) as QEMU models it: 4 MB code SSRAM at 0, 4 MB data SSRAM at 0x20000000. */
ENTRY(hf_reset_handler)
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    DATA (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
_stack_top = ORIGIN(DATA) + LENGTH(DATA);
SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > CODE
    .ARM.exidx : { *(.ARM.exidx*) } > CODE
    _data_load = .;
    .data : AT(_data_load) {
        _data_start = .;
        *(.data*)
        . = ALIGN(4);
        _data_end = .;
    } > DATA
    .bss (NOLOAD) : {
        _bss_start = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        _bss_end = .;
    } > DATA
}
