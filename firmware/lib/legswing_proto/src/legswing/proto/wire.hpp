// Little-endian byte writer and reader with a sticky error flag.
//
// Used by the generated encoders/decoders (messages.cpp). Every access is
// bounds-checked: running past the buffer sets ok = false and writes or reads
// nothing more, so a malformed frame can never overrun a buffer.
#pragma once

#include <stddef.h>
#include <stdint.h>
#include <string.h>

namespace legswing {
namespace proto {

struct Writer {
  uint8_t* buf;
  size_t cap;
  size_t len;
  bool ok;
};

struct Reader {
  const uint8_t* buf;
  size_t len;
  size_t pos;
  bool ok;
};

inline void put_u8(Writer* w, uint8_t v) {
  if (!w->ok || w->len >= w->cap) {
    w->ok = false;
    return;
  }
  w->buf[w->len++] = v;
}

inline void put_bytes_le(Writer* w, uint64_t v, int n) {
  for (int i = 0; i < n; ++i) put_u8(w, static_cast<uint8_t>(v >> (8 * i)));
}

inline void put_i8(Writer* w, int8_t v) { put_u8(w, static_cast<uint8_t>(v)); }
inline void put_u16(Writer* w, uint16_t v) { put_bytes_le(w, v, 2); }
inline void put_u32(Writer* w, uint32_t v) { put_bytes_le(w, v, 4); }

// A double crosses the wire as its IEEE-754 bit pattern: replay is exact.
inline void put_f64(Writer* w, double v) {
  uint64_t bits = 0;
  memcpy(&bits, &v, sizeof bits);
  put_bytes_le(w, bits, 8);
}

inline uint64_t get_bytes_le(Reader* r, int n) {
  if (!r->ok || r->len - r->pos < static_cast<size_t>(n) || r->pos > r->len) {
    r->ok = false;
    return 0;
  }
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= static_cast<uint64_t>(r->buf[r->pos + i]) << (8 * i);
  r->pos += static_cast<size_t>(n);
  return v;
}

inline void get_u8(Reader* r, uint8_t* v) { *v = static_cast<uint8_t>(get_bytes_le(r, 1)); }
inline void get_i8(Reader* r, int8_t* v) { *v = static_cast<int8_t>(get_bytes_le(r, 1)); }
inline void get_u16(Reader* r, uint16_t* v) { *v = static_cast<uint16_t>(get_bytes_le(r, 2)); }
inline void get_u32(Reader* r, uint32_t* v) { *v = static_cast<uint32_t>(get_bytes_le(r, 4)); }
inline void get_f64(Reader* r, double* v) {
  const uint64_t bits = get_bytes_le(r, 8);
  memcpy(v, &bits, sizeof bits);
}

}  // namespace proto
}  // namespace legswing
