// The two passes over a message's fields: Encode writes them, Decode reads them.
//
// The generated messages.cpp lists each struct's fields once, in wire order, as
// a wire_fields(pass, value, tag) template; encode() and decode() both walk that
// one list (encode_fields / decode_fields below), so the byte layout of
// docs/protocol.md is written here once and not again per message. Everything
// is a template over the field's type: the compiler expands it to the same
// straight-line put/get calls a hand-written codec would make.
//
// A counted field (u8 count, then that many elements) whose count exceeds its
// capacity fails the pass (ok = false) and returns false: wire_fields stops
// there, and no loop ever runs past an array.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "legswing/proto/wire.hpp"

// Every step is inlined into its encode()/decode(): the code is then the one a
// per-message codec would be (no call per field, no frame per struct).
#define LEGSWING_PROTO_INLINE inline __attribute__((always_inline))

namespace legswing {
namespace proto {

struct Encode {
  Writer* w;

  LEGSWING_PROTO_INLINE void one(uint8_t v) { put_u8(w, v); }
  LEGSWING_PROTO_INLINE void one(int8_t v) { put_i8(w, v); }
  LEGSWING_PROTO_INLINE void one(uint16_t v) { put_u16(w, v); }
  LEGSWING_PROTO_INLINE void one(uint32_t v) { put_u32(w, v); }
  LEGSWING_PROTO_INLINE void one(double v) { put_f64(w, v); }
  template <typename T>
  LEGSWING_PROTO_INLINE void one(const T& v) {  // a nested struct: its own encode()
    encode(w, v);
  }
  template <typename T, size_t N>
  LEGSWING_PROTO_INLINE void array(const T (&v)[N]) {
    for (size_t i = 0; i < N; ++i) one(v[i]);
  }
  template <typename T, size_t N>
  LEGSWING_PROTO_INLINE bool counted(uint8_t count, const T (&v)[N]) {
    if (count > N) {
      w->ok = false;
      return false;
    }
    put_u8(w, count);
    for (uint8_t i = 0; i < count; ++i) one(v[i]);
    return true;
  }
  template <size_t N>
  LEGSWING_PROTO_INLINE bool text(uint8_t count, const char (&v)[N]) {
    if (count > N) {
      w->ok = false;
      return false;
    }
    put_u8(w, count);
    for (uint8_t i = 0; i < count; ++i) put_u8(w, static_cast<uint8_t>(v[i]));
    return true;
  }
  LEGSWING_PROTO_INLINE void none(uint8_t) {}  // an empty payload's placeholder: not on the wire
};

struct Decode {
  Reader* r;

  LEGSWING_PROTO_INLINE void one(uint8_t& v) { get_u8(r, &v); }
  LEGSWING_PROTO_INLINE void one(int8_t& v) { get_i8(r, &v); }
  LEGSWING_PROTO_INLINE void one(uint16_t& v) { get_u16(r, &v); }
  LEGSWING_PROTO_INLINE void one(uint32_t& v) { get_u32(r, &v); }
  LEGSWING_PROTO_INLINE void one(double& v) { get_f64(r, &v); }
  template <typename T>
  LEGSWING_PROTO_INLINE void one(T& v) {  // a nested struct: its own decode()
    decode(r, &v);
  }
  template <typename T, size_t N>
  LEGSWING_PROTO_INLINE void array(T (&v)[N]) {
    for (size_t i = 0; i < N; ++i) one(v[i]);
  }
  template <typename T, size_t N>
  LEGSWING_PROTO_INLINE bool counted(uint8_t& count, T (&v)[N]) {
    get_u8(r, &count);
    if (!r->ok || count > N) {
      r->ok = false;
      return false;
    }
    for (uint8_t i = 0; i < count; ++i) one(v[i]);
    return true;
  }
  template <size_t N>
  LEGSWING_PROTO_INLINE bool text(uint8_t& count, char (&v)[N]) {
    get_u8(r, &count);
    if (!r->ok || count > N) {
      r->ok = false;
      return false;
    }
    for (uint8_t i = 0; i < count; ++i) {
      uint8_t c = 0;
      get_u8(r, &c);
      v[i] = static_cast<char>(c);
    }
    return true;
  }
  LEGSWING_PROTO_INLINE void none(uint8_t& v) { v = 0; }
};

// wire_fields(pass, v, &v) is found by argument-dependent lookup: one overload
// per struct in messages.cpp, told apart by the tag's type.
template <typename T>
LEGSWING_PROTO_INLINE bool encode_fields(Writer* w, const T& v) {
  Encode pass = {w};
  wire_fields(pass, v, &v);
  return w->ok;
}

template <typename T>
LEGSWING_PROTO_INLINE bool decode_fields(Reader* r, T* v) {
  Decode pass = {r};
  wire_fields(pass, *v, v);
  return r->ok;
}

}  // namespace proto
}  // namespace legswing
