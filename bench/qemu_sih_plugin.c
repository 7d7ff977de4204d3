/* QEMU TCG plugin: guest instructions per SIH tick, split by code range.
 *
 * Arguments: start=ADDR (first instruction of sih_tick), end=ADDR (the
 * instruction after its one call site), out=PATH, and up to 16
 * range=NAME:LO:HI (half-open [LO, HI) program-counter ranges; the first
 * that contains a PC gets its instruction, "other" the rest). Counts only
 * between start and end, callees included. At exit PATH gets one line per
 * range: "NAME TOTAL MAX_PER_TICK" and a line "ticks N".
 *
 * Built by bench/bench_target.py like qemu_insn_plugin.c.
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <qemu-plugin.h>

QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

enum { kMaxRanges = 16 };

struct range {
  char name[32];
  uint64_t lo, hi;
  uint64_t total, in_tick, max;
};

static struct range ranges[kMaxRanges + 1]; /* the last used one is "other" */
static int n_ranges;
static uint64_t start_pc, end_pc, ticks, tick_now, tick_max;
static int inside;
static const char *path;

static void on_insn(unsigned int vcpu_index, void *udata) {
  (void)vcpu_index;
  const uintptr_t packed = (uintptr_t)udata; /* pc << 5 | range index */
  const uint64_t pc = packed >> 5;
  const int r = (int)(packed & 31);
  if (pc == end_pc && inside) {
    inside = 0;
    ++ticks;
    if (tick_now > tick_max) tick_max = tick_now;
    tick_now = 0;
    for (int i = 0; i <= n_ranges; ++i) {
      if (ranges[i].in_tick > ranges[i].max) ranges[i].max = ranges[i].in_tick;
      ranges[i].total += ranges[i].in_tick;
      ranges[i].in_tick = 0;
    }
  }
  if (pc == start_pc && !inside) inside = 1;
  if (inside) {
    ++ranges[r].in_tick;
    ++tick_now;
  }
}

static int classify(uint64_t pc) {
  for (int i = 0; i < n_ranges; ++i) {
    if (pc >= ranges[i].lo && pc < ranges[i].hi) return i;
  }
  return n_ranges;
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb) {
  (void)id;
  const size_t n = qemu_plugin_tb_n_insns(tb);
  for (size_t i = 0; i < n; ++i) {
    struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
    const uint64_t pc = qemu_plugin_insn_vaddr(insn);
    const uintptr_t packed = ((uintptr_t)pc << 5) | (uintptr_t)classify(pc);
    qemu_plugin_register_vcpu_insn_exec_cb(insn, on_insn, QEMU_PLUGIN_CB_NO_REGS, (void *)packed);
  }
}

static void on_qemu_exit(qemu_plugin_id_t id, void *p) {
  (void)id;
  (void)p;
  FILE *out = fopen(path, "w");
  if (out == NULL) return;
  for (int i = 0; i <= n_ranges; ++i) {
    fprintf(out, "%s %" PRIu64 " %" PRIu64 "\n", ranges[i].name, ranges[i].total, ranges[i].max);
  }
  fprintf(out, "ticks %" PRIu64 "\n", ticks);
  fprintf(out, "tick_max %" PRIu64 "\n", tick_max);
  fclose(out);
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info,
                                           int argc, char **argv) {
  (void)info;
  for (int i = 0; i < argc; ++i) {
    if (strncmp(argv[i], "start=", 6) == 0) start_pc = strtoull(argv[i] + 6, NULL, 0);
    if (strncmp(argv[i], "end=", 4) == 0) end_pc = strtoull(argv[i] + 4, NULL, 0);
    if (strncmp(argv[i], "out=", 4) == 0) path = argv[i] + 4;
    if (strncmp(argv[i], "range=", 6) == 0 && n_ranges < kMaxRanges) {
      struct range *r = &ranges[n_ranges];
      char *lo = strchr(argv[i] + 6, ':');
      char *hi = lo != NULL ? strchr(lo + 1, ':') : NULL;
      if (hi == NULL || lo - (argv[i] + 6) >= (long)sizeof r->name) {
        fprintf(stderr, "sihinsn: range=NAME:LO:HI\n");
        return -1;
      }
      memcpy(r->name, argv[i] + 6, (size_t)(lo - (argv[i] + 6)));
      r->lo = strtoull(lo + 1, NULL, 0);
      r->hi = strtoull(hi + 1, NULL, 0);
      ++n_ranges;
    }
  }
  if (start_pc == 0 || end_pc == 0 || path == NULL) {
    fprintf(stderr, "sihinsn: need start=, end= and out= arguments\n");
    return -1;
  }
  strcpy(ranges[n_ranges].name, "other");
  qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
  qemu_plugin_register_atexit_cb(id, on_qemu_exit, NULL);
  return 0;
}
