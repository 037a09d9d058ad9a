// int8 dot products of n elements (n a multiple of 4), in their own
// translation units so that the caller cannot fold them away.
#pragma once

#include <cstdint>

// As the runtime is compiled (the optimiser may vectorise the loop).
std::int32_t rbd_bench_dot_i8_runtime_flags(const std::int8_t* a, const std::int8_t* b, std::uint32_t n) noexcept;
// The same loop with -fno-tree-vectorize -fno-tree-slp-vectorize: one scalar
// multiply-accumulate per element.
std::int32_t rbd_bench_dot_i8_scalar(const std::int8_t* a, const std::int8_t* b, std::uint32_t n) noexcept;
