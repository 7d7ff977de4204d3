// The floating-point mode the bit-exact match assumes: IEEE round to
// nearest, no flush-to-zero, no default NaN (FPSCR RMode, FZ, DN, AHP = 0).
//
// Reset leaves the Cortex-M7 in that mode, but a startup file or library
// may change it, and nothing else would notice: results would just differ
// from the Python reference in the last bits. The firmware forces the mode
// at start-up, for thread mode and, through FPDSCR, for exception handlers.
// Natively (x86-64 SSE2) there is nothing to do.
#pragma once

#include <stdint.h>

namespace legswing {
namespace app {

constexpr uint32_t kFpscrModeMask = 0x1Fu << 22;  // AHP(26) DN(25) FZ(24) RMode(23:22)

inline void set_ieee_fp_mode() {
#if defined(__ARM_FP) && defined(__arm__)
  uint32_t fpscr;
  __asm__ volatile("vmrs %0, fpscr" : "=r"(fpscr));
  fpscr &= ~kFpscrModeMask;
  __asm__ volatile("vmsr fpscr, %0" : : "r"(fpscr));
  volatile uint32_t* const fpdscr = reinterpret_cast<volatile uint32_t*>(0xE000EF3Cu);
  *fpdscr = *fpdscr & ~kFpscrModeMask;
#endif
}

}  // namespace app
}  // namespace legswing
