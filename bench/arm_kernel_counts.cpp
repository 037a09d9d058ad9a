// Runs one convolution layer of the prism model a given number of times
// with one kernel, for counting executed aarch64 instructions under QEMU
// (docs/arm-kernels.md gives the commands). Not a timing tool; the
// cross-aarch64 build compiles it (tests/arm_kernel_counts), the doc's
// command builds the static binary the counts came from.
//
//   arm_kernel_counts KERNEL LAYER REPEATS
//     KERNEL: i8-portable | i8-widening | i8-dot | f32-portable | f32-neon
//     LAYER:  0 .. 7, the model's convolutions in order (see kLayers)
// Exit status 0 when the kernel ran, 1 when it declined, 2 on bad usage.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "kernels/arm_neon.h"
#include "kernels/reference.h"
#include "rbd/network.h"

namespace {

using rbd::kernels::Conv2dGeometry;

// in_channels, in_h, in_w, out_channels, out_h, out_w, kernel, stride, padding.
constexpr Conv2dGeometry kLayers[] = {
    {3, 28, 28, 16, 26, 26, 3, 1, 0},   // encoder 1
    {16, 26, 26, 16, 24, 24, 3, 1, 0},  // encoder 2 (then 2 x 2 max-pool)
    {16, 12, 12, 32, 10, 10, 3, 1, 0},  // encoder 3
    {32, 10, 10, 32, 8, 8, 3, 1, 0},    // encoder 4
    {32, 8, 8, 32, 8, 8, 3, 1, 1},      // decoder 1 (then 2 x upsampling)
    {32, 16, 16, 16, 16, 16, 3, 1, 1},  // decoder 2 (then 2 x upsampling)
    {16, 32, 32, 16, 30, 30, 3, 1, 0},  // decoder 3
    {16, 30, 30, 3, 28, 28, 3, 1, 0},   // decoder 4
};
constexpr std::size_t kMaxElements = 16u * 32u * 32u;  // the largest input or output
constexpr std::size_t kMaxWeights = 32u * 32u * 9u;

std::int8_t in8[kMaxElements], out8[kMaxElements], w8[kMaxWeights];
float in32[kMaxElements], out32[kMaxElements], w32[kMaxWeights], b32[32];
std::int32_t bias[32], multiplier[32];
std::uint8_t shift[32];

void fill() {
  std::uint32_t s = 12345u;
  auto next = [&s]() {
    s = s * 1664525u + 1013904223u;
    return s >> 8;
  };
  for (std::size_t i = 0; i < kMaxElements; ++i) {
    in8[i] = static_cast<std::int8_t>(static_cast<int>(next() % 256u) - 128);
    in32[i] = static_cast<float>(next() % 2001u) / 1000.0f - 1.0f;
  }
  for (std::size_t i = 0; i < kMaxWeights; ++i) {
    w8[i] = static_cast<std::int8_t>(static_cast<int>(next() % 255u) - 127);
    w32[i] = static_cast<float>(next() % 2001u) / 4000.0f - 0.25f;
  }
  for (std::size_t o = 0; o < 32; ++o) {
    bias[o] = static_cast<std::int32_t>(next() % 20001u) - 10000;
    multiplier[o] = 1 << 30;
    shift[o] = 38;
    b32[o] = 0.01f * static_cast<float>(o);
  }
}

bool run(const char* kernel, const Conv2dGeometry& g) {
  using rbd::kernels::neon::Int8Path;
  const std::int32_t zp_in = -3;
  const std::int32_t zp_out = 5;
  if (std::strcmp(kernel, "i8-portable") == 0) {
    rbd::kernels::conv2d_i8_portable(g, in8, zp_in, w8, bias, multiplier, shift, zp_out, out8);
    return true;
  }
  if (std::strcmp(kernel, "i8-widening") == 0 || std::strcmp(kernel, "i8-dot") == 0) {
    const Int8Path path = kernel[3] == 'w' ? Int8Path::kWidening : Int8Path::kDotProduct;
    return rbd::kernels::neon::conv2d_i8_path(path, g, in8, zp_in, w8, bias, multiplier, shift, zp_out, out8);
  }
  if (std::strcmp(kernel, "f32-portable") == 0) {
    rbd::set_kernel_choice(rbd::KernelChoice::kPortable);  // conv2d_f32_fast without NEON
    rbd::kernels::conv2d_f32_fast(g, in32, w32, b32, out32);
    return true;
  }
  if (std::strcmp(kernel, "f32-neon") == 0) {
    return rbd::kernels::conv2d_f32_neon(g, in32, w32, b32, out32);
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: arm_kernel_counts KERNEL LAYER REPEATS\n");
    return 2;
  }
  const int layer = std::atoi(argv[2]);
  const int repeats = std::atoi(argv[3]);
  if (layer < 0 || layer > 7 || repeats < 0) {
    return 2;
  }
  fill();
  for (int r = 0; r < repeats; ++r) {
    if (!run(argv[1], kLayers[layer])) {
      return 1;
    }
  }
  return 0;
}
