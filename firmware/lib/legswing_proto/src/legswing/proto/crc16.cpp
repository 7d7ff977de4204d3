#include "legswing/proto/crc16.hpp"

namespace legswing {
namespace proto {

// Bitwise, no table: 8 shifts per byte costs ~2 us for a 300-byte telemetry
// frame on the 600 MHz Cortex-M7, and saves 512 bytes of flash/RAM.
uint16_t crc16_update(uint16_t crc, const uint8_t* data, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    crc = static_cast<uint16_t>(crc ^ (static_cast<uint16_t>(data[i]) << 8));
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000u) ? static_cast<uint16_t>((crc << 1) ^ 0x1021u)
                            : static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

}  // namespace proto
}  // namespace legswing
