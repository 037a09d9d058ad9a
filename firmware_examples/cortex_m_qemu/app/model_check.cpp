#include "app/model_check.h"

#include "rbd/prediction_dump.h"
#include "rbd/model.h"
#include "rbd/predictor.h"

#ifdef RBD_FIRMWARE_COUNT
#include "app/text_format.h"
#include "board/board.h"
#include "rbd/network.h"
#endif

extern "C" const std::uint8_t rbd_model_bytes[];
extern "C" const std::uint32_t rbd_model_size;
extern "C" const std::uint8_t rbd_frame0[];
extern "C" const std::uint8_t rbd_frame1[];

namespace rbd_firmware {
namespace {

constexpr std::size_t kImageBytes = 28u * 28u * 3u;

struct FnvSink {
  std::uint64_t hash = 0xcbf29ce484222325ull;
  void operator()(const char* text, std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i) {
      hash ^= static_cast<std::uint8_t>(text[i]);
      hash *= 0x100000001b3ull;
    }
  }
};

rbd::Model g_model;
rbd::Predictor g_predictor;
rbd::RigidBodyState g_future[kModelCheckStates];
std::uint8_t g_image[kImageBytes];

}  // namespace

rbd_golden::Outcome model_prediction_hash(std::uint8_t* arena, std::size_t arena_bytes) noexcept {
  rbd::Status st = rbd::load_model(rbd_model_bytes, rbd_model_size, &g_model);
  if (st == rbd::Status::kOk && (g_model.image_height * g_model.image_width * g_model.image_channels != kImageBytes)) {
    st = rbd::Status::kImageMismatch;
  }
  if (st == rbd::Status::kOk) {
    st = g_predictor.init(g_model, arena, arena_bytes);
  }
  FnvSink sink;
  if (st == rbd::Status::kOk) {
    st = rbd::tools::predict_and_dump(g_predictor, g_model, rbd_frame0, rbd_frame1, kImageBytes, kModelCheckStates,
                                      g_future, g_image, sink);
  }
  return {sink.hash, st};
}

#ifdef RBD_FIRMWARE_COUNT
namespace {

// CMSDK APB timer 0 of the MPS2 images: a 32-bit down-counter at the 25 MHz
// system clock; under -icount shift=0 QEMU's virtual clock advances 1 ns per
// executed instruction, so one tick is 40 instructions.
volatile std::uint32_t* timer0() noexcept {
  return reinterpret_cast<volatile std::uint32_t*>(0x40000000u);  // CTRL, VALUE, RELOAD
}
std::uint32_t ticks() noexcept { return timer0()[1]; }

void print_ticks(const char* what, std::uint32_t start, std::uint32_t end) noexcept {
  char n[11];
  format_u32(start - end, n);
  rbd_board::console_write("  count ");
  rbd_board::console_write(what);
  rbd_board::console_write(" ticks ");
  rbd_board::console_write(n);
  rbd_board::console_write("\n");
}

void count_network(const char* encoder, const char* decoder) noexcept {
  rbd::Mat3 r{};
  std::uint32_t t0 = ticks();
  static_cast<void>(g_predictor.encode(rbd_frame0, kImageBytes, &r));
  std::uint32_t t1 = ticks();
  print_ticks(encoder, t0, t1);
  t0 = ticks();
  static_cast<void>(g_predictor.decode(r, g_image, kImageBytes));
  t1 = ticks();
  print_ticks(decoder, t0, t1);
}

}  // namespace

void report_instruction_counts() noexcept {
  timer0()[2] = 0xffffffffu;  // RELOAD
  timer0()[1] = 0xffffffffu;  // VALUE
  timer0()[0] = 1u;           // CTRL: enable
  std::uint32_t loops = 1000000u;
  const std::uint32_t t0 = ticks();
  asm volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(loops) : : "cc");  // 2,000,000 instructions
  print_ticks("calibration-2000000-instructions", t0, ticks());
  count_network("encoder-auto", "decoder-auto");
  rbd::set_kernel_choice(rbd::KernelChoice::kPortable);
  count_network("encoder-portable", "decoder-portable");
  rbd::set_kernel_choice(rbd::KernelChoice::kAuto);
}
#endif

}  // namespace rbd_firmware
