/* Linker script for the SIH image on `qemu-system-arm -M mps2-an500`.
 *
 * The replay harness's memory map (../mps2_an500.ld has the details), with
 * the code of each firmware library in its own output section and bounds
 * symbols, so that bench/bench_target.py can split the instructions of an
 * SIH tick into plant (legswing_plant + legswing_sih), core, app and
 * telemetry (legswing_proto: framing, COBS, CRC) by program counter.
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

  .text.plant :
  {
    . = ALIGN(4);
    __plant_text_start = .;
    *libplant.a:*(.text .text.*)
    *libsih.a:*(.text .text.*)
    __plant_text_end = .;
  } > CODE

  .text.core :
  {
    . = ALIGN(4);
    __core_text_start = .;
    *libcore.a:*(.text .text.*)
    __core_text_end = .;
  } > CODE

  .text.app :
  {
    . = ALIGN(4);
    __app_text_start = .;
    *libapp.a:*(.text .text.*)
    __app_text_end = .;
  } > CODE

  .text.proto :
  {
    . = ALIGN(4);
    __proto_text_start = .;
    *libproto.a:*(.text .text.*)
    __proto_text_end = .;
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
