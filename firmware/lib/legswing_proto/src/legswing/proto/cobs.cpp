#include "legswing/proto/cobs.hpp"

namespace legswing {
namespace proto {

size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out, size_t cap) {
  if (cap < cobs_max_encoded(n)) return 0;
  size_t code_pos = 0;  // where the current block's code byte goes
  size_t o = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < n; ++i) {
    if (in[i] == 0) {
      out[code_pos] = code;
      code_pos = o++;
      code = 1;
    } else {
      out[o++] = in[i];
      if (++code == 0xFF) {
        out[code_pos] = code;
        // A full block at the very end needs no empty block after it.
        if (i + 1 == n) return o;
        code_pos = o++;
        code = 1;
      }
    }
  }
  out[code_pos] = code;
  return o;
}

bool cobs_decode(const uint8_t* in, size_t n, uint8_t* out, size_t cap, size_t* out_len) {
  *out_len = 0;
  size_t o = 0;
  size_t i = 0;
  while (i < n) {
    const uint8_t code = in[i++];
    if (code == 0) return false;
    const size_t run = static_cast<size_t>(code) - 1;
    if (run > n - i) return false;
    if (o + run > cap) return false;
    for (size_t k = 0; k < run; ++k) {
      if (in[i] == 0) return false;
      out[o++] = in[i++];
    }
    // A block shorter than 254 bytes stands for a zero, except at the end.
    if (code != 0xFF && i < n) {
      if (o >= cap) return false;
      out[o++] = 0;
    }
  }
  *out_len = o;
  return true;
}

}  // namespace proto
}  // namespace legswing
