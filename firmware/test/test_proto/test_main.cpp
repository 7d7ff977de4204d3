// Native tests of the wire protocol's C++ half (COBS, CRC, frames, reader).
#include <string.h>

#include "../harness.hpp"
#include "legswing/proto/cobs.hpp"
#include "legswing/proto/crc16.hpp"
#include "legswing/proto/frame.hpp"

using namespace legswing::proto;

namespace {

bool cobs_case(const uint8_t* in, size_t n, const uint8_t* want, size_t want_n) {
  uint8_t enc[600];
  uint8_t dec[600];
  const size_t e = cobs_encode(in, n, enc, sizeof enc);
  size_t d = 0;
  return e == want_n && memcmp(enc, want, e) == 0 && cobs_decode(enc, e, dec, sizeof dec, &d) &&
         d == n && memcmp(dec, in, n) == 0;
}

void test_crc_check_value() {
  // CRC-16/CCITT-FALSE catalogue check value: 0x29B1
  const uint8_t s[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  CHECK(crc16(s, sizeof s) == 0x29B1);
}

void test_cobs_vectors() {
  // COBS article examples 1, 4, 6 and the 254-byte block (examples 7, 9)
  const uint8_t a[] = {0x00};
  const uint8_t ae[] = {0x01, 0x01};
  CHECK(cobs_case(a, 1, ae, 2));
  const uint8_t b[] = {0x11, 0x22, 0x00, 0x33};
  const uint8_t be[] = {0x03, 0x11, 0x22, 0x02, 0x33};
  CHECK(cobs_case(b, 4, be, 5));
  const uint8_t c[] = {0x11, 0x00, 0x00, 0x00};
  const uint8_t ce[] = {0x02, 0x11, 0x01, 0x01, 0x01};
  CHECK(cobs_case(c, 4, ce, 5));
  uint8_t d[255];
  uint8_t de[257];
  for (int i = 0; i < 255; ++i) d[i] = static_cast<uint8_t>(i + 1);  // 01..FF
  de[0] = 0xFF;
  for (int i = 0; i < 254; ++i) de[1 + i] = static_cast<uint8_t>(i + 1);
  CHECK(cobs_case(d, 254, de, 255));  // 01..FE -> FF 01..FE
  de[255] = 0x02;
  de[256] = 0xFF;
  CHECK(cobs_case(d, 255, de, 257));  // 01..FF -> FF 01..FE 02 FF
  uint8_t out[4];
  size_t n = 0;
  const uint8_t bad[] = {0x05, 0x11};
  CHECK(!cobs_decode(bad, 2, out, sizeof out, &n) && n == 0);
}

void test_frame_roundtrip_and_header() {
  SetParam m = {7, -0.25};
  uint8_t raw[kMaxFrame];
  uint8_t enc[kMaxEncodedFrame];
  const size_t n = encode_frame(m, 42, 123456, raw, sizeof raw, enc, sizeof enc);
  CHECK(n > 0 && enc[n - 1] == 0);
  for (size_t i = 0; i + 1 < n; ++i) CHECK(enc[i] != 0);
  FrameHeader h;
  size_t plen = 0;
  uint8_t back[kMaxFrame];
  CHECK(decode_frame(enc, n - 1, back, sizeof back, &h, &plen) == kFrameOk);
  CHECK(h.version == kProtocolVersion && h.type == kMsgSetParam && h.seq == 42 &&
        h.t_us == 123456);
  SetParam got;
  CHECK(decode_payload(back + kHeaderSize, plen, &got));
  CHECK(got.id == 7 && got.value == -0.25);
  // exact length: a byte short or long is rejected
  CHECK(!decode_payload(back + kHeaderSize, plen - 1, &got));
  CHECK(!decode_payload(back + kHeaderSize, plen + 1, &got));
}

void test_reader_resyncs_and_bounds() {
  FrameReader r;
  // garbage, then a corrupted frame, then a good one
  const uint8_t junk[] = {0x13, 0x37, 0x00};
  int errors = 0;
  for (uint8_t b : junk) errors += r.push(b) != kFrameNone;
  CHECK(errors == 1);
  GetParam gp = {3};
  uint8_t raw[kMaxFrame];
  uint8_t enc[kMaxEncodedFrame];
  const size_t n = encode_frame(gp, 1, 0, raw, sizeof raw, enc, sizeof enc);
  enc[3] ^= 0x10;
  FrameStatus last = kFrameNone;
  for (size_t i = 0; i < n; ++i) last = r.push(enc[i]);
  CHECK(last == kFrameCrcError || last == kFrameCobsError);
  enc[3] ^= 0x10;
  for (size_t i = 0; i < n; ++i) last = r.push(enc[i]);
  CHECK(last == kFrameOk && r.header().type == kMsgGetParam);
  // longer than any command frame: one overflow, then back in sync
  for (int i = 0; i < 500; ++i) CHECK(r.push(0x41) == kFrameNone);
  CHECK(r.push(0) == kFrameOverflow);
  for (size_t i = 0; i < n; ++i) last = r.push(enc[i]);
  CHECK(last == kFrameOk);
  CHECK(r.push(0) == kFrameNone);  // an empty frame between delimiters is not an error
}

void test_telemetry_fits() {
  // the largest telemetry frame fits the frame limit with room to spare
  CHECK(kHeaderSize + Telemetry::kMaxPayload + kCrcSize <= kMaxFrame);
  Telemetry t = {};
  t.decisions_count = kTicksPerFrame;
  t.cmds_count = kTicksPerFrame;
  uint8_t raw[kMaxFrame];
  uint8_t enc[kMaxEncodedFrame];
  CHECK(encode_frame(t, 0, 0, raw, sizeof raw, enc, sizeof enc) > 0);
  t.decisions_count = kTicksPerFrame + 1;  // over max: refused, not overrun
  CHECK(encode_frame(t, 0, 0, raw, sizeof raw, enc, sizeof enc) == 0);
}

}  // namespace

TEST_MAIN_BEGIN()
RUN(test_crc_check_value);
RUN(test_cobs_vectors);
RUN(test_frame_roundtrip_and_header);
RUN(test_reader_resyncs_and_bounds);
RUN(test_telemetry_fits);
TEST_MAIN_END()
