/* QEMU TCG plugin: guest instructions executed per call of one function.
 *
 * Arguments: start=ADDR (the function's first instruction), end=ADDR (the
 * instruction after its single call site), out=PATH. Every instruction
 * executed from `start` up to, not including, `end` is counted, callees
 * (memset, ...) included; one little-endian uint64 count per call is written
 * to PATH at exit. One callback per instruction keeps the order exact.
 *
 * Built by bench/bench_target.py against qemu-plugin.h from the source of
 * the QEMU that runs it (Debian: `apt-get source qemu`):
 *   cc -shared -fPIC -O2 -I<qemu>/include/qemu qemu_insn_plugin.c -o libcallinsn.so
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <qemu-plugin.h>

QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

enum { kMaxCalls = 1 << 22 };

static uint64_t start_pc, end_pc;
static int inside;
static uint64_t current;
static uint64_t *calls;
static size_t n_calls;
static FILE *out;

static void on_insn(unsigned int vcpu_index, void *udata) {
  (void)vcpu_index;
  const uint64_t pc = (uint64_t)(uintptr_t)udata;
  if (pc == end_pc && inside) {
    inside = 0;
    if (n_calls < kMaxCalls) calls[n_calls++] = current;
  }
  if (pc == start_pc && !inside) {
    inside = 1;
    current = 0;
  }
  if (inside) ++current;
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb) {
  (void)id;
  const size_t n = qemu_plugin_tb_n_insns(tb);
  for (size_t i = 0; i < n; ++i) {
    struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
    const uint64_t pc = qemu_plugin_insn_vaddr(insn);
    qemu_plugin_register_vcpu_insn_exec_cb(insn, on_insn, QEMU_PLUGIN_CB_NO_REGS,
                                           (void *)(uintptr_t)pc);
  }
}

static void on_qemu_exit(qemu_plugin_id_t id, void *p) {
  (void)id;
  (void)p;
  fwrite(calls, sizeof calls[0], n_calls, out);
  fclose(out);
  free(calls);
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info,
                                           int argc, char **argv) {
  (void)info;
  const char *path = NULL;
  for (int i = 0; i < argc; ++i) {
    if (strncmp(argv[i], "start=", 6) == 0) start_pc = strtoull(argv[i] + 6, NULL, 0);
    if (strncmp(argv[i], "end=", 4) == 0) end_pc = strtoull(argv[i] + 4, NULL, 0);
    if (strncmp(argv[i], "out=", 4) == 0) path = argv[i] + 4;
  }
  if (start_pc == 0 || end_pc == 0 || path == NULL) {
    fprintf(stderr, "callinsn: need start=, end= and out= arguments\n");
    return -1;
  }
  out = fopen(path, "wb");
  calls = malloc(sizeof calls[0] * kMaxCalls);
  if (out == NULL || calls == NULL) return -1;
  qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
  qemu_plugin_register_atexit_cb(id, on_qemu_exit, NULL);
  return 0;
}
