/* Linker script for the replay harness on `qemu-system-arm -M mps2-an500`.
 *
 * Memory map of QEMU's AN500 model (hw/arm/mps2.c, mps2_common_init and
 * mps2_an500_class_init):
 *   0x00000000 .. 0x003fffff  ZBT SSRAM1, 4 MiB (code; VTOR resets to 0)
 *   0x20000000 .. 0x203fffff  ZBT SSRAM2&3, 4 MiB (data, stack)
 *   0x60000000 .. 0x60ffffff  PSRAM, 16 MiB (unused)
 * QEMU loads the ELF's segments itself; .data is still copied from its load
 * address at reset, as on a flash-based part.
 *
 * The core's code (libcore.a) gets its own output section with bounds
 * symbols, so that bench/bench_target.py can count the instructions spent
 * in it.
 */

MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(Reset_Handler)

STACK_SIZE = 64K;

SECTIONS
{
  .isr_vector ORIGIN(CODE) :
  {
    KEEP(*(.isr_vector))
  } > CODE

  .text.core :
  {
    . = ALIGN(4);
    __core_text_start = .;
    *libcore.a:*(.text .text.*)
    __core_text_end = .;
  } > CODE

  .text :
  {
    . = ALIGN(4);
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > CODE

  /* No unwinding (-fno-exceptions), but libgcc/newlib may carry tables. */
  .ARM.exidx :
  {
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
  } > CODE

  /* The reset handler runs no constructors: there must be none. */
  .init_array :
  {
    KEEP(*(.preinit_array .init_array .init_array.* .ctors .ctors.*))
  } > CODE
  ASSERT(SIZEOF(.init_array) == 0, "static constructors present: the harness does not run them")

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

  .stack (NOLOAD) : ALIGN(8)
  {
    __stack_limit = .;
    . = . + STACK_SIZE;
    __stack_top = .;
  } > RAM

  /DISCARD/ :
  {
    *(.ARM.attributes.discard)
  }
}
