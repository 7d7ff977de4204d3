// Reset and exception handling for the QEMU replay harness on
// `qemu-system-arm -M mps2-an500` (Arm MPS2 with the AN500 Cortex-M7 image).
//
// The toolchain ships no startup code for this board, so this file provides
// it: the vector table, the reset handler (FPU on, IEEE FP mode, .data and
// .bss, stack paint, configurable faults on) and one handler for every other
// exception that reports it through semihosting and exits with 0x80 | the
// exception number instead of spinning forever.
#include <stdint.h>

#include "harness.hpp"
#include "semihosting.hpp"

extern "C" {
// Linker-script symbols (mps2_an500.ld). Declared as functions so that the
// stack top can stand in the vector table without a cast.
void __stack_top();
extern uint32_t __stack_limit[];
extern uint32_t __data_load[];
extern uint32_t __data_start[];
extern uint32_t __data_end[];
extern uint32_t __bss_start[];
extern uint32_t __bss_end[];

void Reset_Handler();
void Fault_Handler();
[[noreturn]] void reset_continue();
[[noreturn]] void fault_report(const uint32_t* frame);
}

namespace {

// System Control Block registers (ARMv7-M Architecture Reference Manual, B3.2).
volatile uint32_t& reg(uint32_t address) { return *reinterpret_cast<volatile uint32_t*>(address); }
constexpr uint32_t kShcsr = 0xE000ED24;  // System Handler Control and State
constexpr uint32_t kCfsr = 0xE000ED28;   // Configurable Fault Status
constexpr uint32_t kHfsr = 0xE000ED2C;   // HardFault Status
constexpr uint32_t kFpdscr = 0xE000EF3C; // FP Default Status Control (FPSCR on exception entry)

// MemManage, BusFault and UsageFault get their own exception numbers
// (4, 5, 6) instead of all escalating to HardFault (3).
constexpr uint32_t kShcsrFaultsEnable = (1u << 16) | (1u << 17) | (1u << 18);

void write_hex(char* out, uint32_t value) {
  for (int i = 7; i >= 0; --i) {
    const uint32_t nibble = value & 0xFu;
    out[i] = static_cast<char>(nibble < 10 ? '0' + nibble : 'a' + nibble - 10);
    value >>= 4;
  }
}

}  // namespace

// Vector table: 16 system exceptions + the AN500's 32 external interrupts.
// QEMU boots an M-profile CPU with VTOR = 0, where mps2_an500.ld puts this.
using Vector = void (*)();
__attribute__((section(".isr_vector"), used)) const Vector kVectors[16 + 32] = {
    __stack_top,    // 0: initial main stack pointer
    Reset_Handler,  // 1: reset
    Fault_Handler,  // 2: NMI
    Fault_Handler,  // 3: HardFault
    Fault_Handler,  // 4: MemManage
    Fault_Handler,  // 5: BusFault
    Fault_Handler,  // 6: UsageFault
    nullptr, nullptr, nullptr, nullptr,
    Fault_Handler,  // 11: SVCall
    Fault_Handler,  // 12: DebugMonitor
    nullptr,
    Fault_Handler,  // 14: PendSV
    Fault_Handler,  // 15: SysTick
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler,
};

// Naked so that no compiled instruction (which might touch an FP register)
// runs before CP10/CP11 are enabled. CPACR is at 0xE000ED88 (ARMv7-M B3.2.20);
// DSB/ISB make the new access rights visible to the next instruction.
extern "C" __attribute__((naked, noreturn)) void Reset_Handler() {
  __asm__ volatile(
      "ldr r0, =0xE000ED88\n\t"
      "ldr r1, [r0]\n\t"
      "orr r1, r1, #0x00F00000\n\t"  // CP10 and CP11: full access
      "str r1, [r0]\n\t"
      "dsb\n\t"
      "isb\n\t"
      // IEEE default FP mode: round to nearest, no flush-to-zero, no
      // default-NaN, IEEE half precision. The Python reference assumes it.
      "movs r1, #0\n\t"
      "vmsr fpscr, r1\n\t"
      "b reset_continue\n\t"
      ".ltorg");
}

extern "C" void reset_continue() {
  reg(kFpdscr) = 0;  // the same FP mode inside exception handlers
  for (uint32_t *src = __data_load, *dst = __data_start; dst < __data_end;) *dst++ = *src++;
  for (uint32_t* dst = __bss_start; dst < __bss_end;) *dst++ = 0;
  // Paint the unused stack so that harness_main can measure its high-water
  // mark; stop well below this function's own frame.
  uint32_t sp;
  __asm__ volatile("mov %0, sp" : "=r"(sp));
  for (uint32_t* w = __stack_limit; reinterpret_cast<uint32_t>(w) < sp - 64; ++w) {
    *w = harness::kStackPaint;
  }
  reg(kShcsr) = reg(kShcsr) | kShcsrFaultsEnable;
  __asm__ volatile("dsb\n\tisb" ::: "memory");
  harness::host_exit(harness::harness_main());
}

uint32_t harness::stack_used_bytes() {
  const uint32_t* w = __stack_limit;
  const uint32_t* top = reinterpret_cast<const uint32_t*>(&__stack_top);
  while (w < top && *w == kStackPaint) ++w;
  return static_cast<uint32_t>(reinterpret_cast<uintptr_t>(top) - reinterpret_cast<uintptr_t>(w));
}

// Pass the stacked exception frame (r0-r3, r12, lr, pc, xpsr) of whichever
// stack was active to fault_report.
extern "C" __attribute__((naked, noreturn)) void Fault_Handler() {
  __asm__ volatile(
      "tst lr, #4\n\t"
      "ite eq\n\t"
      "mrseq r0, msp\n\t"
      "mrsne r0, psp\n\t"
      "b fault_report");
}

extern "C" void fault_report(const uint32_t* frame) {
  uint32_t ipsr;
  __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
  const uint32_t exception = ipsr & 0x1FFu;
  char msg[] = "harness: exception xxxxxxxx pc xxxxxxxx cfsr xxxxxxxx hfsr xxxxxxxx\n";
  write_hex(msg + 19, exception);
  write_hex(msg + 31, frame[6]);
  write_hex(msg + 45, reg(kCfsr));
  write_hex(msg + 59, reg(kHfsr));
  harness::host_print(msg);
  harness::host_exit(harness::kExitFaultBase | (exception & 0x7Fu));
}
