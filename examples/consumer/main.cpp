// rbd-consumer MODEL FRAME0.rgb FRAME1.rgb STATES
// Loads a model file, estimates the state from two 28x28 RGB frames, rolls
// it out STATES steps and decodes every attitude, printing the exact-hex
// dump of `rbd-predict --dump` (rbd/prediction_dump.h), so its output can be
// compared byte for byte with the golden vectors of the same model.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "rbd/model.h"
#include "rbd/prediction_dump.h"
#include "rbd/predictor.h"

namespace {

// The whole file, in 4-byte words (load_model wants aligned bytes).
bool read_words(const char* path, std::vector<std::uint32_t>* words, std::size_t* bytes) {
  std::FILE* f = std::fopen(path, "rb");
  if (f == nullptr) return false;
  std::vector<std::uint8_t> data;
  std::uint8_t chunk[4096];
  std::size_t n = 0;
  while ((n = std::fread(chunk, 1, sizeof chunk, f)) > 0) data.insert(data.end(), chunk, chunk + n);
  std::fclose(f);
  words->assign((data.size() + 3) / 4, 0u);
  std::copy(data.begin(), data.end(), reinterpret_cast<std::uint8_t*>(words->data()));
  *bytes = data.size();
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: rbd-consumer MODEL FRAME0.rgb FRAME1.rgb STATES\n");
    return 2;
  }
  std::vector<std::uint32_t> model_words, frame0, frame1;
  std::size_t model_bytes = 0, frame0_bytes = 0, frame1_bytes = 0;
  if (!read_words(argv[1], &model_words, &model_bytes) || !read_words(argv[2], &frame0, &frame0_bytes) ||
      !read_words(argv[3], &frame1, &frame1_bytes) || frame0_bytes != frame1_bytes) {
    std::fprintf(stderr, "rbd-consumer: cannot read the model and two frames of one size\n");
    return 2;
  }
  rbd::Model model{};
  rbd::ModelCheck why{};
  if (rbd::load_model(reinterpret_cast<const std::uint8_t*>(model_words.data()), model_bytes, &model, &why) !=
      rbd::Status::kOk) {
    std::fprintf(stderr, "rbd-consumer: %s: %s\n", argv[1], why.reason);
    return 1;
  }
  std::vector<std::uint32_t> arena(rbd::required_arena_bytes(model) / 4 + 1);
  rbd::Predictor predictor;
  rbd::Status st = predictor.init(model, arena.data(), arena.size() * 4);
  const auto states = static_cast<std::uint32_t>(std::strtoul(argv[4], nullptr, 10));
  std::vector<rbd::RigidBodyState> future(states);
  std::vector<std::uint8_t> image(frame0_bytes);
  auto print = [](const char* text, std::size_t n) { std::fwrite(text, 1, n, stdout); };
  if (rbd::ok(st)) {
    st = rbd::tools::predict_and_dump(predictor, model, reinterpret_cast<const std::uint8_t*>(frame0.data()),
                                      reinterpret_cast<const std::uint8_t*>(frame1.data()), frame0_bytes, states,
                                      future.data(), image.data(), print);
  }
  if (!rbd::ok(st)) {
    std::fprintf(stderr, "rbd-consumer: %s\n", rbd::status_name(st));
    return 1;
  }
  return 0;
}
