// The QEMU replay harness's file format and exit codes.
//
// host/target/qemu.py writes `legswing_in.bin` into QEMU's working directory,
// runs the harness, and reads `legswing_out.bin`. All integers and doubles
// are little-endian (the Cortex-M7 and x86-64 both are), so the host maps the
// records straight onto numpy structured dtypes; the harness checks the
// sizes it is given and reports its own, so the two sides cannot drift
// silently.
//
//   legswing_in.bin : InHeader | param_count x f64 (table order) | n_ticks x InRecord
//   legswing_out.bin: OutHeader | n_ticks x OutRecord | OutTrailer
#pragma once

#include <stddef.h>
#include <stdint.h>

namespace harness {

constexpr uint32_t kFormatVersion = 1;
constexpr uint32_t kInMagic = 0x4957534Cu;   // "LSWI"
constexpr uint32_t kOutMagic = 0x4F57534Cu;  // "LSWO"
constexpr uint32_t kEndMagic = 0x4557534Cu;  // "LSWE"

constexpr const char* kInPath = "legswing_in.bin";
constexpr const char* kOutPath = "legswing_out.bin";

// What the harness is asked to do. The self-tests prove that a fault ends
// QEMU with an error code and that the host's timeout catches a hang.
enum RunCommand : uint32_t {
  kRunReplay = 0,
  kRunSelftestFault = 1,  // execute an undefined instruction
  kRunSelftestHang = 2,   // never return
};

// QEMU's exit status (semihosting SYS_EXIT_EXTENDED).
enum ExitCode : uint32_t {
  kExitOk = 0,
  kExitIo = 2,         // a semihosting open/read/write failed
  kExitBadInput = 3,   // wrong magic, version, sizes, length or command
  kExitParams = 4,     // parameter set rejected; OutHeader.status says why
  kExitFpMode = 5,     // FPSCR not in the IEEE default mode
  kExitStart = 6,      // core_start refused a validated set (a core bug)
  kExitFaultBase = 0x80,  // | exception number: 0x83 HardFault ... 0x86 UsageFault
};

// OutHeader.status when the set validates but get_param/set_param on the
// target disagree with the values sent (a firmware bug, never a user error).
constexpr uint32_t kStatusApiMismatch = 255;

struct InHeader {
  uint32_t magic;        ///< kInMagic
  uint32_t version;      ///< kFormatVersion
  uint32_t command;      ///< RunCommand
  uint32_t param_count;  ///< must equal legswing::kParamCount
  uint32_t record_size;  ///< must equal sizeof(InRecord)
  uint32_t n_ticks;      ///< number of InRecords that follow the parameters
  uint32_t reserved[2];
};

struct InRecord {
  uint32_t t_us;    ///< tick timestamp (us)
  uint8_t fresh;    ///< 1 = new IMU sample, 0 = repeat
  uint8_t pad[3];
  double theta;     ///< rad
  double omega;     ///< rad/s
};

struct OutHeader {
  uint32_t magic;        ///< kOutMagic
  uint32_t version;      ///< kFormatVersion
  uint32_t record_size;  ///< sizeof(OutRecord)
  uint32_t param_count;  ///< legswing::kParamCount of this build
  uint32_t status;       ///< legswing::ParamStatus of the parameter set
  uint32_t n_ticks;      ///< records that follow if status is kParamOk
  uint32_t reserved[2];
};

// One legswing::Output plus the echoed timestamp, integers first so that
// the doubles are 8-byte aligned without hidden padding.
struct OutRecord {
  uint32_t t_us;
  uint32_t errors;
  int8_t event;
  uint8_t acted;
  uint8_t adapted;
  uint8_t mode;
  uint8_t pad[4];
  double theta_f;
  double omega_f;
  double event_lag;
  double z;
  double pred_error;
  double u_cmd;
  double u_applied;
  double abc[9];  ///< a1, b1, c1, a2, b2, c2, a3, b3, c3
};

struct OutTrailer {
  uint32_t magic;             ///< kEndMagic: the run completed
  uint32_t ticks_done;        ///< equals OutHeader.n_ticks
  uint32_t stack_used_bytes;  ///< measured high-water mark of the main stack
  uint32_t reserved;
};

static_assert(sizeof(InHeader) == 32, "InHeader layout");
static_assert(sizeof(InRecord) == 24 && offsetof(InRecord, theta) == 8, "InRecord layout");
static_assert(sizeof(OutHeader) == 32, "OutHeader layout");
static_assert(sizeof(OutRecord) == 144 && offsetof(OutRecord, theta_f) == 16, "OutRecord layout");
static_assert(sizeof(OutTrailer) == 16, "OutTrailer layout");

constexpr uint32_t kStackPaint = 0x5AA5C33Cu;

// Runs one request; its return value becomes QEMU's exit status.
uint32_t harness_main();

// Bytes of the main stack touched since reset (startup.cpp paints it).
uint32_t stack_used_bytes();

}  // namespace harness
