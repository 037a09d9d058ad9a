// NumPy .npy files (format version 1.0, little-endian, C order): writing
// whole arrays, and reading them memory-mapped.
//
// Host-side code: errors are std::runtime_error with the path and the reason.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace rbd::host {

enum class NpyDtype { kUint8, kFloat32, kFloat64 };

// "|u1", "<f4", "<f8".
const char* npy_descr(NpyDtype dtype);
std::size_t npy_item_size(NpyDtype dtype);

// The complete header (magic, version, length, dict, padding to a multiple
// of 64 bytes, newline) for an array of this dtype and shape.
std::string npy_header(NpyDtype dtype, const std::vector<std::int64_t>& shape);

// Writes header + data to `path` (not atomically: callers write into a
// temporary directory that is renamed when complete). `nbytes` must equal
// the product of the shape times the item size.
void write_npy(const std::string& path, NpyDtype dtype, const std::vector<std::int64_t>& shape, const void* data,
               std::size_t nbytes);

// A read-only memory-mapped .npy file. Movable, not copyable.
class NpyFile {
 public:
  explicit NpyFile(const std::string& path);
  ~NpyFile();
  NpyFile(NpyFile&& other) noexcept;
  NpyFile& operator=(NpyFile&& other) noexcept;
  NpyFile(const NpyFile&) = delete;
  NpyFile& operator=(const NpyFile&) = delete;

  NpyDtype dtype() const { return dtype_; }
  const std::vector<std::int64_t>& shape() const { return shape_; }
  std::int64_t element_count() const;
  const void* data() const { return data_; }
  std::size_t data_bytes() const { return data_bytes_; }
  const std::string& path() const { return path_; }

  // Typed view; throws if the dtype differs.
  const std::uint8_t* as_uint8() const;
  const float* as_float32() const;
  const double* as_float64() const;

  // Throws "<path>: expected shape (a, b, ...) got (...)" unless the shape
  // matches; -1 in `expected` matches any extent.
  void require_shape(const std::vector<std::int64_t>& expected) const;

 private:
  void release() noexcept;

  std::string path_;
  NpyDtype dtype_ = NpyDtype::kUint8;
  std::vector<std::int64_t> shape_;
  void* map_ = nullptr;
  std::size_t map_bytes_ = 0;
  const void* data_ = nullptr;
  std::size_t data_bytes_ = 0;
};

std::string shape_string(const std::vector<std::int64_t>& shape);

}  // namespace rbd::host
