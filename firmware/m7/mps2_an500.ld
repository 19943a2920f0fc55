/* Memory map of the Arm MPS2+ FPGA board with the AN500 image (Cortex-M7), as QEMU's
 * mps2-an500 models it: ZBT SSRAM1 at 0x00000000 holds code and the vector table (the
 * boot address), ZBT SSRAM2/3 at 0x20000000 holds data. The board has 4 MiB in each; the
 * regions below are capped at the budget of a small Cortex-M7 part (256 KiB flash,
 * 64 KiB RAM), so an image that would not fit such a part fails to link. */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 64K
}

/* Stack at the top of RAM, below it .data and .bss; no heap section at all. */
__stack_size = 12K;

ENTRY(Reset_Handler)

SECTIONS
{
  .isr_vector : ALIGN(128)
  {
    KEEP(*(.isr_vector))
  } > FLASH

  .text :
  {
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array))
    __init_array_end = .;
    . = ALIGN(4);
  } > FLASH

  .ARM.exidx :
  {
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
  } > FLASH

  .data : ALIGN(8)
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(8);
    __data_end = .;
  } > RAM AT > FLASH
  __data_load = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(8)
  {
    __bss_start = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(8);
    __bss_end = .;
  } > RAM

}

/* The stack takes all RAM above .bss, growing down from the top. */
__stack_top = ORIGIN(RAM) + LENGTH(RAM);
__stack_limit = __bss_end;
ASSERT(__stack_top - __stack_limit >= __stack_size, "RAM: less than __stack_size left for the stack")
