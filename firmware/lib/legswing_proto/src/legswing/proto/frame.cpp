#include "legswing/proto/frame.hpp"

namespace legswing {
namespace proto {

size_t finish_frame(uint8_t* raw, size_t len, size_t raw_cap, uint8_t* out, size_t out_cap) {
  if (len < kHeaderSize || raw_cap < len + kCrcSize) return 0;
  const uint16_t crc = crc16(raw, len);
  raw[len] = static_cast<uint8_t>(crc & 0xFF);
  raw[len + 1] = static_cast<uint8_t>(crc >> 8);
  const size_t raw_len = len + kCrcSize;
  if (out_cap < 1) return 0;
  const size_t n = cobs_encode(raw, raw_len, out, out_cap - 1);
  if (n == 0) return 0;
  out[n] = 0x00;
  return n + 1;
}

FrameStatus decode_frame(const uint8_t* enc, size_t n, uint8_t* raw, size_t raw_cap,
                         FrameHeader* h, size_t* payload_len) {
  *payload_len = 0;
  size_t len = 0;
  if (!cobs_decode(enc, n, raw, raw_cap, &len)) return kFrameCobsError;
  if (len < kHeaderSize + kCrcSize) return kFrameTooShort;
  const uint16_t want = static_cast<uint16_t>(raw[len - 2] | (raw[len - 1] << 8));
  if (crc16(raw, len - kCrcSize) != want) return kFrameCrcError;
  Reader r = {raw, len - kCrcSize, 0, true};
  get_u8(&r, &h->version);
  get_u8(&r, &h->type);
  get_u32(&r, &h->seq);
  get_u32(&r, &h->t_us);
  *payload_len = len - kCrcSize - kHeaderSize;
  return h->version == kProtocolVersion ? kFrameOk : kFrameBadVersion;
}

FrameReader::FrameReader() : n_(0), overflow_(false), header_{0, 0, 0, 0}, payload_len_(0) {}

FrameStatus FrameReader::push(uint8_t byte) {
  if (byte != 0x00) {
    if (n_ < sizeof enc_) {
      enc_[n_++] = byte;
    } else {
      overflow_ = true;  // keep discarding until the delimiter
    }
    return kFrameNone;
  }
  const size_t n = n_;
  const bool overflow = overflow_;
  n_ = 0;
  overflow_ = false;
  payload_len_ = 0;
  if (overflow) return kFrameOverflow;
  if (n == 0) return kFrameNone;
  return decode_frame(enc_, n, raw_, sizeof raw_, &header_, &payload_len_);
}

}  // namespace proto
}  // namespace legswing
