#include "app/model_check.h"

#include "rbd/prediction_dump.h"
#include "rbd/model.h"
#include "rbd/predictor.h"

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

}  // namespace rbd_firmware
