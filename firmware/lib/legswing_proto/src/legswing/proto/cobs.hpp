// Consistent Overhead Byte Stuffing (Cheshire & Baker 1999).
//
// An encoded frame contains no 0x00 byte, so 0x00 delimits frames on the
// wire and a receiver resynchronises at the next 0x00 after any corruption.
// Overhead: one byte per 254 data bytes, plus one.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace legswing {
namespace proto {

// Worst-case encoded size of n data bytes (without the delimiter).
constexpr size_t cobs_max_encoded(size_t n) { return n + n / 254 + 1; }

// Encode n bytes of `in` into `out` (capacity cap). Returns the encoded
// length, or 0 if it does not fit. Does not append the 0x00 delimiter.
size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out, size_t cap);

// Decode n bytes (no delimiter) into `out`. Returns false on a zero byte, a
// code running past the end, or output over cap; *out_len is then 0.
bool cobs_decode(const uint8_t* in, size_t n, uint8_t* out, size_t cap, size_t* out_len);

}  // namespace proto
}  // namespace legswing
