// Bare-metal golden checks: runs the runtime's golden computations
// (tests/golden/golden_runtime.h, the very code the host and qemu-user test
// suites run) and compares them with the committed hashes. Exit status 0 if
// every check matches, 1 otherwise.
//
// Then the model-prediction check (app/model_check.h): the int8 test model
// and two frames are constant data in flash, and the predictor's arena
// shares static memory with the runtime checks' workspace, which are done by
// then.
//
// First of all, the kernel self-check (app/kernel_check.h): the int8 kernels
// the target runs against the reference kernels, in the same static block.
//
// Memory: everything is static, there is no heap.
#include <cstdint>

#include "app/kernel_check.h"
#include "app/model_check.h"
#include "app/text_format.h"
#include "board/board.h"
#include "golden/golden_runtime.h"

#ifndef RBD_FIRMWARE_TARGET
#error "RBD_FIRMWARE_TARGET (the CPU's name, for the report) must be defined by the build"
#endif

namespace {

#ifndef RBD_MODEL_DUMP_FNV
#error "RBD_MODEL_DUMP_FNV (tests/golden/expected/test.int8.30.fnv) must be defined by the build"
#endif

// One static block for the runtime checks' 29 KB of rollout states and frames and,
// after them, the predictor's arena.
union SharedMemory {
  rbd_golden::Workspace workspace;
  alignas(8) std::uint8_t arena[28 * 1024];
};
SharedMemory g_memory;
constexpr int kCheckCount = rbd_golden::kRuntimeCheckCount + 2;
rbd_golden::Check g_checks[kCheckCount];

void write_line(const char* a, const char* b = "", const char* c = "", const char* d = "") noexcept {
  rbd_board::console_write(a);
  rbd_board::console_write(b);
  rbd_board::console_write(c);
  rbd_board::console_write(d);
  rbd_board::console_write("\n");
}

void report(const rbd_golden::Check& check) noexcept {
  char got[19];
  char expected[19];
  rbd_firmware::format_hex64(check.got.hash, got);
  rbd_firmware::format_hex64(check.expected, expected);
  rbd_board::console_write("  ");
  rbd_board::console_write(check.name);
  rbd_board::console_write(" hash ");
  rbd_board::console_write(got);
  rbd_board::console_write(" expected ");
  rbd_board::console_write(expected);
  if (check.got.status != rbd::Status::kOk) {
    rbd_board::console_write(" status ");
    rbd_board::console_write(rbd::status_name(check.got.status));
  }
  write_line(check.passed() ? "  ok" : "  MISMATCH");
}

}  // namespace

int rbd_firmware_main() noexcept {
  write_line("rbd golden checks on ", RBD_FIRMWARE_TARGET);
  g_checks[kCheckCount - 1] = rbd_firmware::kernel_check(g_memory.arena, sizeof g_memory.arena);
  rbd_golden::Check (&runtime_checks)[rbd_golden::kRuntimeCheckCount] =
      *reinterpret_cast<rbd_golden::Check(*)[rbd_golden::kRuntimeCheckCount]>(&g_checks[0]);
  static_cast<void>(rbd_golden::run_runtime_checks(g_memory.workspace, runtime_checks));
  g_checks[kCheckCount - 2] = {"int8 model prediction (30 states + images)", RBD_MODEL_DUMP_FNV,
                               rbd_firmware::model_prediction_hash(g_memory.arena, sizeof g_memory.arena)};
#ifdef RBD_FIRMWARE_EXPECT_MISMATCH
  // The image that proves a mismatch fails the run (CTest expects it to).
  g_checks[0].expected ^= 1u;
#endif
#ifdef RBD_FIRMWARE_COUNT
  rbd_firmware::report_instruction_counts();
#endif
  int failed = 0;
  for (const rbd_golden::Check& check : g_checks) {
    report(check);
    failed += check.passed() ? 0 : 1;
  }
  char used[11];
  char total[11];
  rbd_firmware::format_u32(rbd_board::stack_bytes_used(), used);
  rbd_firmware::format_u32(rbd_board::stack_bytes_total(), total);
  write_line("  stack used ", used, " of ", total);
  write_line(failed == 0 ? "rbd golden: all checks match" : "rbd golden: FAILED");
  return failed == 0 ? 0 : 1;
}
