// ARM semihosting for the QEMU replay harness: host file I/O and exit codes.
//
// Arm "Semihosting for AArch32 and AArch64" v2.0: on M-profile the trap is
// BKPT 0xAB with the operation in r0 and a pointer to its argument block in
// r1; the result comes back in r0. QEMU serves it when started with
// `-semihosting-config enable=on,target=native`; paths are relative to
// QEMU's working directory. Without a debugger or QEMU, BKPT would fault:
// this file is for the harness only, never for the Teensy firmware.
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace harness {

enum SemihostOp : uint32_t {
  kSysOpen = 0x01,
  kSysClose = 0x02,
  kSysWrite0 = 0x04,  // NUL-terminated string to QEMU's stderr/stdout
  kSysWrite = 0x05,
  kSysRead = 0x06,
  kSysFlen = 0x0C,
  kSysExitExtended = 0x20,  // exit with a status code (v2.0, QEMU >= 4.1)
};

// SYS_OPEN modes (ISO C fopen modes by index): "rb" and "wb".
constexpr uint32_t kOpenReadBinary = 1;
constexpr uint32_t kOpenWriteBinary = 5;

inline int32_t semihost(uint32_t op, const void* args) {
  int32_t result;
  __asm__ volatile(
      "mov r0, %1\n\t"
      "mov r1, %2\n\t"
      "bkpt 0xab\n\t"
      "mov %0, r0"
      : "=r"(result)
      : "r"(op), "r"(args)
      : "r0", "r1", "memory");
  return result;
}

inline size_t string_length(const char* s) {
  size_t n = 0;
  while (s[n] != '\0') ++n;
  return n;
}

// Host file handle, or -1.
inline int32_t host_open(const char* path, uint32_t mode) {
  const uint32_t args[3] = {reinterpret_cast<uint32_t>(path), mode,
                            static_cast<uint32_t>(string_length(path))};
  return semihost(kSysOpen, args);
}

inline int32_t host_close(int32_t fd) {
  const uint32_t args[1] = {static_cast<uint32_t>(fd)};
  return semihost(kSysClose, args);
}

// Length of an open file in bytes, or -1.
inline int32_t host_flen(int32_t fd) {
  const uint32_t args[1] = {static_cast<uint32_t>(fd)};
  return semihost(kSysFlen, args);
}

// Both return the number of bytes NOT transferred (0 = all of them).
inline uint32_t host_read(int32_t fd, void* buf, uint32_t n) {
  const uint32_t args[3] = {static_cast<uint32_t>(fd), reinterpret_cast<uint32_t>(buf), n};
  return static_cast<uint32_t>(semihost(kSysRead, args));
}

inline uint32_t host_write(int32_t fd, const void* buf, uint32_t n) {
  const uint32_t args[3] = {static_cast<uint32_t>(fd), reinterpret_cast<uint32_t>(buf), n};
  return static_cast<uint32_t>(semihost(kSysWrite, args));
}

inline void host_print(const char* s) { semihost(kSysWrite0, s); }

// QEMU exits with `code` (0..255 reach the host unchanged).
[[noreturn]] inline void host_exit(uint32_t code) {
  constexpr uint32_t kAdpStoppedApplicationExit = 0x20026;
  const uint32_t args[2] = {kAdpStoppedApplicationExit, code};
  semihost(kSysExitExtended, args);
  for (;;) {
  }
}

}  // namespace harness
