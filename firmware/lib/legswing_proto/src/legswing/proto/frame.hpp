// Framing: COBS( header | payload | crc16 ) 0x00.
//
//   header = version u8, type u8, seq u32, t_us u32 (little-endian)
//   crc16  = CRC-16/CCITT-FALSE over header + payload, little-endian
//
// encode_frame() builds one frame for any generated message; FrameReader is
// the firmware's streaming receiver: bounded buffers, one byte at a time,
// resynchronising at the next 0x00 after any error.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "legswing/proto/cobs.hpp"
#include "legswing/proto/crc16.hpp"
#include "legswing/proto/autogen/messages.hpp"
#include "legswing/proto/wire.hpp"

namespace legswing {
namespace proto {

struct FrameHeader {
  uint8_t version;
  uint8_t type;
  uint32_t seq;   ///< per-stream sequence number
  uint32_t t_us;  ///< sender's clock (us); the device's micros-like tick time
};

enum FrameStatus : uint8_t {
  kFrameNone = 0,       ///< no complete frame yet (or an empty one between delimiters)
  kFrameOk = 1,         ///< a valid frame of this protocol version
  kFrameCobsError = 2,  ///< bytes are not valid COBS
  kFrameTooShort = 3,   ///< shorter than header + crc
  kFrameCrcError = 4,   ///< CRC mismatch
  kFrameBadVersion = 5, ///< intact frame of another protocol version (header valid)
  kFrameOverflow = 6,   ///< more bytes than the receiver's buffer before a delimiter
};

// Largest encoded frame including the delimiter.
constexpr size_t kMaxEncodedFrame = cobs_max_encoded(kMaxFrame) + 1;
constexpr size_t kMaxEncodedCommand = cobs_max_encoded(kMaxCommandFrame) + 1;

// Append the CRC to raw[0..len) (header + payload, raw_cap >= len + 2),
// COBS-encode into out and add the 0x00 delimiter. Returns bytes in out, 0
// if something does not fit.
size_t finish_frame(uint8_t* raw, size_t len, size_t raw_cap, uint8_t* out, size_t out_cap);

// One complete frame of message `msg`. `raw` is scratch space of at least
// header + payload + crc bytes. Returns bytes written to out (0 = too big).
template <typename T>
size_t encode_frame(const T& msg, uint32_t seq, uint32_t t_us, uint8_t* raw, size_t raw_cap,
                    uint8_t* out, size_t out_cap) {
  Writer w = {raw, raw_cap, 0, true};
  put_u8(&w, kProtocolVersion);
  put_u8(&w, T::kType);
  put_u32(&w, seq);
  put_u32(&w, t_us);
  if (!encode(&w, msg) || !w.ok) return 0;
  return finish_frame(raw, w.len, raw_cap, out, out_cap);
}

// Decode one frame's encoded bytes (without the delimiter) into raw. On
// kFrameOk (and kFrameBadVersion) *h is filled and the payload is
// raw[kHeaderSize .. kHeaderSize + *payload_len).
FrameStatus decode_frame(const uint8_t* enc, size_t n, uint8_t* raw, size_t raw_cap,
                         FrameHeader* h, size_t* payload_len);

// Streaming receiver for host -> device frames (at most kMaxCommandFrame).
class FrameReader {
 public:
  FrameReader();
  // Feed one byte. Returns kFrameNone until a delimiter ends a frame, then
  // that frame's status; on kFrameOk header()/payload() describe it until
  // the next push().
  FrameStatus push(uint8_t byte);
  const FrameHeader& header() const { return header_; }
  const uint8_t* payload() const { return raw_ + kHeaderSize; }
  size_t payload_len() const { return payload_len_; }

 private:
  uint8_t enc_[kMaxEncodedCommand];
  uint8_t raw_[kMaxCommandFrame];
  size_t n_;
  bool overflow_;
  FrameHeader header_;
  size_t payload_len_;
};

}  // namespace proto
}  // namespace legswing
