// golden_predict MODEL FRAME0.rgb FRAME1.rgb STATES [--fnv]
// Prints the exact-hex prediction dump (rbd/prediction_dump.h, the format
// of `rbd-predict --dump`) using only the flight runtime, so that every
// build of the bit-exactness matrix and every cross target can compare it
// with the committed golden files in tests/golden/expected/.
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "rbd/prediction_dump.h"
#include "rbd/model.h"
#include "rbd/predictor.h"

namespace {

bool read_file(const char* path, std::vector<std::uint8_t>* out) {
  std::FILE* f = std::fopen(path, "rb");
  if (f == nullptr) return false;
  std::uint8_t buf[65536];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out->insert(out->end(), buf, buf + n);
  std::fclose(f);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  const bool fnv = argc == 6 && std::string(argv[5]) == "--fnv";
  if (argc != 5 && !fnv) {
    std::fprintf(stderr, "usage: golden_predict MODEL FRAME0.rgb FRAME1.rgb STATES [--fnv]\n"
                         "  --fnv: print the FNV-1a 64 hash of the dump instead of the dump (the firmware's check)\n");
    return 2;
  }
  std::vector<std::uint8_t> file, frame0, frame1;
  if (!read_file(argv[1], &file) || !read_file(argv[2], &frame0) || !read_file(argv[3], &frame1)) {
    std::fprintf(stderr, "golden_predict: cannot read the inputs\n");
    return 2;
  }
  std::vector<std::uint32_t> words((file.size() + 3) / 4);
  std::copy(file.begin(), file.end(), reinterpret_cast<std::uint8_t*>(words.data()));
  rbd::Model model{};
  rbd::ModelCheck why{};
  if (rbd::load_model(reinterpret_cast<const std::uint8_t*>(words.data()), file.size(), &model, &why) != rbd::Status::kOk) {
    std::fprintf(stderr, "golden_predict: %s: %s\n", argv[1], why.reason);
    return 1;
  }
  std::vector<std::uint32_t> arena(rbd::required_arena_bytes(model) / 4 + 1);
  rbd::Predictor predictor;
  if (predictor.init(model, arena.data(), arena.size() * 4) != rbd::Status::kOk) return 1;
  const auto states = static_cast<std::uint32_t>(std::strtoul(argv[4], nullptr, 10));
  std::vector<rbd::RigidBodyState> future(states);
  std::vector<std::uint8_t> image(frame0.size());
  std::uint64_t hash = 0xcbf29ce484222325ull;
  auto sink = [fnv, &hash](const char* text, std::size_t n) {
    if (!fnv) {
      std::fwrite(text, 1, n, stdout);
      return;
    }
    for (std::size_t i = 0; i < n; ++i) {
      hash ^= static_cast<unsigned char>(text[i]);
      hash *= 0x100000001b3ull;
    }
  };
  const rbd::Status st = rbd::tools::predict_and_dump(predictor, model, frame0.data(), frame1.data(), frame0.size(),
                                                      states, future.data(), image.data(), sink);
  if (fnv) {
    std::printf("0x%016llx\n", static_cast<unsigned long long>(hash));
  }
  if (st != rbd::Status::kOk) {
    std::fprintf(stderr, "golden_predict: %s\n", rbd::status_name(st));
    return 1;
  }
  return 0;
}
