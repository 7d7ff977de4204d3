// A tiny test harness: Unity under `pio test -e native` (PIO_UNIT_TESTING),
// a plain assert-and-count main otherwise, so the same test files also build
// and run with a bare g++ (tests/test_firmware_native.py does that).
// CHECK only inside functions run by RUN (Unity needs its test context).
#pragma once

#include <stdio.h>

#ifdef PIO_UNIT_TESTING
#include <unity.h>
#define CHECK(cond) TEST_ASSERT_TRUE_MESSAGE((cond), #cond)
#define RUN(fn) RUN_TEST(fn)
#define TEST_MAIN_BEGIN()           \
  void setUp() {}                   \
  void tearDown() {}                \
  int main(int argc, char** argv) { \
    (void)argc;                     \
    (void)argv;                     \
    UNITY_BEGIN();
#define TEST_MAIN_END() return UNITY_END(); }
#else
namespace harness {
inline int& failures() {
  static int n = 0;
  return n;
}
inline int& checks() {
  static int n = 0;
  return n;
}
}  // namespace harness
#define CHECK(cond)                                                    \
  do {                                                                 \
    ++harness::checks();                                               \
    if (!(cond)) {                                                     \
      ++harness::failures();                                           \
      printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);           \
    }                                                                  \
  } while (0)
#define RUN(fn)                  \
  do {                           \
    printf("test %s\n", #fn);    \
    fn();                        \
  } while (0)
#define TEST_MAIN_BEGIN() int main(int argc, char** argv) { (void)argc; (void)argv;
#define TEST_MAIN_END()                                                       \
  printf("checks: %d failures: %d\n", harness::checks(), harness::failures()); \
  return harness::failures() == 0 ? 0 : 1;                                    \
  }
#endif
