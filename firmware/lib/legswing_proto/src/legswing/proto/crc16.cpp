#include "legswing/proto/crc16.hpp"

namespace legswing {
namespace proto {

#if !defined(LEGSWING_CRC16_BITWISE)
namespace {

struct Crc16Table {
  uint16_t v[256];
};

constexpr Crc16Table make_table() {
  Crc16Table t = {};
  for (unsigned i = 0; i < 256; ++i) {
    uint16_t c = static_cast<uint16_t>(i << 8);
    for (int bit = 0; bit < 8; ++bit) {
      c = (c & 0x8000u) ? static_cast<uint16_t>((c << 1) ^ 0x1021u) : static_cast<uint16_t>(c << 1);
    }
    t.v[i] = c;
  }
  return t;
}

constexpr Crc16Table kTable = make_table();  // 512 bytes of flash, computed by the compiler

}  // namespace

// Table-driven: one lookup per byte instead of eight shifts. On the
// Cortex-M7 a 300-byte telemetry frame's tick drops from ~31.7k to ~13.6k
// instructions (QEMU plugin, bench/bench_loop.py vs --crc16-bitwise;
// docs/cortex-m7.md), for 512 bytes of flash.
uint16_t crc16_update(uint16_t crc, const uint8_t* data, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    crc = static_cast<uint16_t>((crc << 8) ^ kTable.v[((crc >> 8) ^ data[i]) & 0xFFu]);
  }
  return crc;
}
#else
// Bitwise, no table (-DLEGSWING_CRC16_BITWISE): 8 shifts per byte, no flash
// for a table; kept as the measurement's baseline.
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
#endif

}  // namespace proto
}  // namespace legswing
