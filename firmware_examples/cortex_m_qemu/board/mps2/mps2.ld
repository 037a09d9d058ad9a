/* Memory map of the Arm MPS2 FPGA images AN385 (Cortex-M3) and AN386
   (Cortex-M4), as QEMU's mps2-an385 / mps2-an386 model them:
     0x00000000  4 MB  ZBT SSRAM1     code, read-only data, .data load image
     0x20000000  4 MB  ZBT SSRAM2/3   .data, .bss, stack
   The vector table sits at address 0, where the core reads the initial SP
   and the reset vector. No heap: there is no .heap section and no _end /
   end symbol for an sbrk to grow from, so a stray malloc fails to link. */

STACK_SIZE = 16K;

MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(rbd_reset_handler)

SECTIONS
{
  .vectors :
  {
    LONG(__stack_top)           /* initial main stack pointer */
    KEEP(*(.vectors))           /* reset vector onwards (board/mps2/startup.cpp) */
  } > CODE

  .text :
  {
    . = ALIGN(4);
    *(.text .text.*)
    . = ALIGN(4);
  } > CODE

  /* Constant data: tables, strings, and (later) the model file and test
     frames, linked in as const arrays. */
  .rodata :
  {
    . = ALIGN(8);
    *(.rodata .rodata.*)
    . = ALIGN(8);
  } > CODE

  /* Unwind tables: the firmware is built without exceptions, so these only
     hold "cannot unwind" markers of libgcc's assembly helpers. */
  .ARM.exidx :
  {
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
  } > CODE

  /* No static constructors are allowed (the runtime and the application
     have none); the reset handler does not run .init_array. */
  .init_array :
  {
    __init_array_start = .;
    KEEP(*(.init_array .init_array.*))
    __init_array_end = .;
  } > CODE
  ASSERT(__init_array_end == __init_array_start, "static constructors are not supported")

  .data :
  {
    . = ALIGN(4);
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > RAM AT > CODE
  __data_load_start = LOADADDR(.data);

  .bss (NOLOAD) :
  {
    . = ALIGN(4);
    __bss_start = .;
    *(.bss .bss.* COMMON)
    . = ALIGN(4);
    __bss_end = .;
  } > RAM

  /* The static stack (full descending, 8-byte aligned as AAPCS requires). */
  .stack (NOLOAD) :
  {
    . = ALIGN(8);
    __stack_bottom = .;
    . = . + STACK_SIZE;
    . = ALIGN(8);
    __stack_top = .;
  } > RAM

  /DISCARD/ : { *(.comment) *(.note*) }
}
