// The Arm CMSDK APB UART of QEMU's mps2-an500 board
// (../shared/facts/qemu-mps2-uart.md: UART0 at 0x40004000, UART1 at
// 0x40005000; DATA +0x00, STATE +0x04 bit 0 TX full / bit 1 RX full,
// CTRL +0x08 bit 0 TX enable / bit 1 RX enable / bit 2 TX interrupt /
// bit 3 RX interrupt, INTSTATUS +0x0C write-1-to-clear, BAUDDIV +0x10).
// QEMU's serial backends apply backpressure and no baud-rate timing, so a
// byte is never lost while the guest is not reading.
//
// Waiting is done with WFI, never by polling STATE in a tight loop: under
// TCG every device register access takes QEMU's big lock, and a guest that
// polls without pause starves QEMU's I/O thread, which then delivers host
// bytes late or never (measured: half of the starts hung). The UART's
// interrupts are enabled in the NVIC but masked (PRIMASK): a pending one
// ends WFI without being taken (ARMv7-M B1.5.19), so the image needs no
// handlers. IRQ numbers of QEMU's hw/arm/mps2.c: UART n has RX at 2n and TX
// at 2n + 1 (n = 0..2).
#pragma once

#include <stdint.h>

namespace sih_qemu {

constexpr uint32_t kUart0 = 0x40004000u;
constexpr uint32_t kUart1 = 0x40005000u;

// A wait gives up after this many wake-ups without progress.
constexpr uint32_t kMaxWaits = 0xFFFFFFFFu;

inline volatile uint32_t& mmio(uint32_t address) {
  return *reinterpret_cast<volatile uint32_t*>(address);
}

constexpr uint32_t kNvicIser0 = 0xE000E100u;  // set-enable
constexpr uint32_t kNvicIcpr0 = 0xE000E280u;  // clear-pending

// PRIMASK on: interrupts stay pending, never taken; WFI still wakes on them.
inline void mask_interrupts() { __asm__ volatile("cpsid i" ::: "memory"); }

// QEMU's CMSDK UART does not tell the chardev layer when the guest has read
// its one-byte receive buffer (hw/char/cmsdk-apb-uart.c calls no
// qemu_chr_fe_accept_input), so QEMU's I/O thread, which stopped watching
// the host side while the buffer was full, can sleep on and deliver the
// next byte only when something else wakes it; enabling the receiver does
// not wake it either. Re-arming a timer does (timer_mod notifies the main
// loop): after every byte read and before every wait, CMSDK timer 0
// (0x40000000) is set to expire one tick from now.
class MainLoopKick {
 public:
  static void init() {
    reg(kReload) = 0xFFFFFFFFu;  // after a kick, the next expiry is minutes away
    reg(kValue) = 0xFFFFFFFFu;
    reg(kCtrl) = 1;              // enable, no interrupt
  }
  static void kick() { reg(kValue) = 1; }

 private:
  static constexpr uint32_t kTimer0 = 0x40000000u;
  static constexpr uint32_t kCtrl = 0x00, kValue = 0x04, kReload = 0x08;
  static volatile uint32_t& reg(uint32_t offset) { return mmio(kTimer0 + offset); }
};

class CmsdkUart {
 public:
  // index: 0 for UART0, 1 for UART1 (its NVIC lines 2 index, 2 index + 1).
  CmsdkUart(uint32_t base, uint32_t index) : base_(base), irq_bits_(3u << (2 * index)) {}

  void init() {
    reg(kBauddiv) = 16;
    reg(kCtrl) = kTxEnable | kRxEnable | kTxIntEnable | kRxIntEnable;
    mmio(kNvicIser0) = irq_bits_;
  }

  // False if nothing came within kMaxWaits wake-ups.
  bool get(uint8_t* b) {
    for (uint32_t i = 0; i < kMaxWaits; ++i) {
      if (reg(kState) & kRxFull) {
        *b = static_cast<uint8_t>(reg(kData));
        MainLoopKick::kick();
        return true;
      }
      wait();
    }
    return false;
  }

  bool put(uint8_t b) {
    for (uint32_t i = 0; i < kMaxWaits; ++i) {
      if (!(reg(kState) & kTxFull)) {
        reg(kData) = b;
        return true;
      }
      wait();
    }
    return false;
  }

 private:
  static constexpr uint32_t kData = 0x00, kState = 0x04, kCtrl = 0x08, kIntStatus = 0x0C,
                            kBauddiv = 0x10;
  static constexpr uint32_t kTxFull = 1u << 0, kRxFull = 1u << 1;
  static constexpr uint32_t kTxEnable = 1u << 0, kRxEnable = 1u << 1, kTxIntEnable = 1u << 2,
                            kRxIntEnable = 1u << 3;

  // Clear this UART's interrupt state, then sleep unless the condition
  // changed meanwhile: a byte that arrives after the clear sets the pending
  // bit again and ends the WFI at once.
  // The kick first: QEMU may have looked at this UART while it could not
  // take a byte (receiver off, buffer full) and must look again.
  void wait() {
    reg(kIntStatus) = 0xF;
    mmio(kNvicIcpr0) = irq_bits_;
    MainLoopKick::kick();
    __asm__ volatile("dsb\n\twfi" ::: "memory");
  }

  volatile uint32_t& reg(uint32_t offset) { return mmio(base_ + offset); }
  uint32_t base_;
  uint32_t irq_bits_;
};

}  // namespace sih_qemu
