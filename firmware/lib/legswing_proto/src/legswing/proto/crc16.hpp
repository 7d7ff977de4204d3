// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0.
// check("123456789") = 0x29B1. Python: binascii.crc_hqx(data, 0xFFFF).
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace legswing {
namespace proto {

constexpr uint16_t kCrcInit = 0xFFFF;

// Continue a CRC over n more bytes (start with kCrcInit).
uint16_t crc16_update(uint16_t crc, const uint8_t* data, size_t n);

inline uint16_t crc16(const uint8_t* data, size_t n) { return crc16_update(kCrcInit, data, n); }

}  // namespace proto
}  // namespace legswing
