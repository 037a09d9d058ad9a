#include "npy.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace rbd::host {
namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr std::size_t kMagicLen = 6;

[[noreturn]] void fail(const std::string& path, const std::string& why) {
  throw std::runtime_error(path + ": " + why);
}

NpyDtype parse_descr(const std::string& path, const std::string& descr) {
  if (descr == "|u1" || descr == "<u1") {
    return NpyDtype::kUint8;
  }
  if (descr == "<f4") {
    return NpyDtype::kFloat32;
  }
  if (descr == "<f8") {
    return NpyDtype::kFloat64;
  }
  fail(path, "unsupported dtype '" + descr + "' (rbd reads |u1, <f4, <f8)");
}

// Value of 'key' in the header dict: the text after "'key':" up to the next
// top-level comma or closing brace.
std::string dict_value(const std::string& path, const std::string& header, const std::string& key) {
  const std::string quoted = "'" + key + "'";
  const std::size_t at = header.find(quoted);
  if (at == std::string::npos) {
    fail(path, "npy header has no " + quoted);
  }
  std::size_t pos = header.find(':', at + quoted.size());
  if (pos == std::string::npos) {
    fail(path, "malformed npy header");
  }
  ++pos;
  while (pos < header.size() && header[pos] == ' ') {
    ++pos;
  }
  int depth = 0;
  std::size_t end = pos;
  for (; end < header.size(); ++end) {
    const char c = header[end];
    if (c == '(') {
      ++depth;
    } else if (c == ')') {
      --depth;
    } else if ((c == ',' || c == '}') && depth == 0) {
      break;
    }
  }
  return header.substr(pos, end - pos);
}

std::vector<std::int64_t> parse_shape(const std::string& path, const std::string& text) {
  if (text.size() < 2 || text.front() != '(' || text.back() != ')') {
    fail(path, "malformed shape '" + text + "'");
  }
  std::vector<std::int64_t> shape;
  std::size_t pos = 1;
  while (pos < text.size() - 1) {
    while (pos < text.size() - 1 && (text[pos] == ' ' || text[pos] == ',')) {
      ++pos;
    }
    if (pos >= text.size() - 1) {
      break;
    }
    char* end = nullptr;
    const long long v = std::strtoll(text.c_str() + pos, &end, 10);
    if (end == text.c_str() + pos || v < 0) {
      fail(path, "malformed shape '" + text + "'");
    }
    shape.push_back(static_cast<std::int64_t>(v));
    pos = static_cast<std::size_t>(end - text.c_str());
  }
  return shape;
}

std::int64_t product(const std::vector<std::int64_t>& shape) {
  std::int64_t n = 1;
  for (std::int64_t d : shape) {
    n *= d;
  }
  return n;
}

}  // namespace

const char* npy_descr(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::kUint8:
      return "|u1";
    case NpyDtype::kFloat32:
      return "<f4";
    case NpyDtype::kFloat64:
      return "<f8";
  }
  return "?";
}

std::size_t npy_item_size(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::kUint8:
      return 1;
    case NpyDtype::kFloat32:
      return 4;
    case NpyDtype::kFloat64:
      return 8;
  }
  return 0;
}

std::string shape_string(const std::vector<std::int64_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    s += std::to_string(shape[i]);
    if (shape.size() == 1 || i + 1 < shape.size()) {
      s += ",";
    }
    if (i + 1 < shape.size()) {
      s += " ";
    }
  }
  return s + ")";
}

std::string npy_header(NpyDtype dtype, const std::vector<std::int64_t>& shape) {
  std::string dict = std::string("{'descr': '") + npy_descr(dtype) + "', 'fortran_order': False, 'shape': " +
                     shape_string(shape) + ", }";
  // magic(6) + version(2) + header length(2) + dict + padding + '\n' = multiple of 64.
  const std::size_t unpadded = kMagicLen + 2 + 2 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict.push_back('\n');
  if (dict.size() > 65535) {
    throw std::runtime_error("npy header too long");
  }
  std::string out(kMagic, kMagicLen);
  out.push_back('\x01');
  out.push_back('\x00');
  out.push_back(static_cast<char>(dict.size() & 0xff));
  out.push_back(static_cast<char>((dict.size() >> 8) & 0xff));
  return out + dict;
}

void write_npy(const std::string& path, NpyDtype dtype, const std::vector<std::int64_t>& shape, const void* data,
               std::size_t nbytes) {
  const std::int64_t n = product(shape);
  if (static_cast<std::size_t>(n) * npy_item_size(dtype) != nbytes) {
    fail(path, "write_npy: " + std::to_string(nbytes) + " bytes do not fill shape " + shape_string(shape));
  }
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) {
    fail(path, std::string("cannot open for writing: ") + std::strerror(errno));
  }
  const std::string header = npy_header(dtype, shape);
  bool ok = std::fwrite(header.data(), 1, header.size(), f) == header.size();
  ok = ok && (nbytes == 0 || std::fwrite(data, 1, nbytes, f) == nbytes);
  ok = (std::fflush(f) == 0) && ok;
  ok = (fsync(fileno(f)) == 0) && ok;
  ok = (std::fclose(f) == 0) && ok;
  if (!ok) {
    fail(path, std::string("write failed: ") + std::strerror(errno));
  }
}

NpyFile::NpyFile(const std::string& path) : path_(path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) {
    fail(path, std::string("cannot open: ") + std::strerror(errno));
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    fail(path, std::string("cannot stat: ") + std::strerror(errno));
  }
  map_bytes_ = static_cast<std::size_t>(st.st_size);
  if (map_bytes_ < kMagicLen + 4) {
    ::close(fd);
    fail(path, "too short to be a .npy file");
  }
  map_ = ::mmap(nullptr, map_bytes_, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (map_ == MAP_FAILED) {
    map_ = nullptr;
    fail(path, std::string("mmap failed: ") + std::strerror(errno));
  }
  try {
    const auto* bytes = static_cast<const unsigned char*>(map_);
    if (std::memcmp(bytes, kMagic, kMagicLen) != 0) {
      fail(path, "not a .npy file (bad magic)");
    }
    const unsigned major = bytes[6];
    std::size_t header_len = 0;
    std::size_t prefix = 0;
    if (major == 1) {
      header_len = static_cast<std::size_t>(bytes[8]) | (static_cast<std::size_t>(bytes[9]) << 8);
      prefix = 10;
    } else if (major == 2 || major == 3) {
      if (map_bytes_ < 12) {
        fail(path, "truncated npy header");
      }
      header_len = static_cast<std::size_t>(bytes[8]) | (static_cast<std::size_t>(bytes[9]) << 8) |
                   (static_cast<std::size_t>(bytes[10]) << 16) | (static_cast<std::size_t>(bytes[11]) << 24);
      prefix = 12;
    } else {
      fail(path, "unsupported npy version " + std::to_string(major));
    }
    if (prefix + header_len > map_bytes_) {
      fail(path, "truncated npy header");
    }
    const std::string header(reinterpret_cast<const char*>(bytes + prefix), header_len);
    std::string descr = dict_value(path, header, "descr");
    if (descr.size() < 2) {
      fail(path, "malformed descr");
    }
    descr = descr.substr(1, descr.size() - 2);  // strip quotes
    dtype_ = parse_descr(path, descr);
    if (dict_value(path, header, "fortran_order") != "False") {
      fail(path, "Fortran-ordered arrays are not supported (save with C order)");
    }
    shape_ = parse_shape(path, dict_value(path, header, "shape"));
    data_ = bytes + prefix + header_len;
    data_bytes_ = static_cast<std::size_t>(element_count()) * npy_item_size(dtype_);
    if (prefix + header_len + data_bytes_ > map_bytes_) {
      fail(path, "truncated: shape " + shape_string(shape_) + " needs " + std::to_string(data_bytes_) +
                     " data bytes, file has " + std::to_string(map_bytes_ - prefix - header_len));
    }
  } catch (...) {
    release();
    throw;
  }
}

NpyFile::~NpyFile() { release(); }

NpyFile::NpyFile(NpyFile&& other) noexcept
    : path_(std::move(other.path_)),
      dtype_(other.dtype_),
      shape_(std::move(other.shape_)),
      map_(other.map_),
      map_bytes_(other.map_bytes_),
      data_(other.data_),
      data_bytes_(other.data_bytes_) {
  other.map_ = nullptr;
  other.data_ = nullptr;
}

NpyFile& NpyFile::operator=(NpyFile&& other) noexcept {
  if (this != &other) {
    release();
    path_ = std::move(other.path_);
    dtype_ = other.dtype_;
    shape_ = std::move(other.shape_);
    map_ = other.map_;
    map_bytes_ = other.map_bytes_;
    data_ = other.data_;
    data_bytes_ = other.data_bytes_;
    other.map_ = nullptr;
    other.data_ = nullptr;
  }
  return *this;
}

void NpyFile::release() noexcept {
  if (map_ != nullptr) {
    ::munmap(map_, map_bytes_);
    map_ = nullptr;
  }
}

std::int64_t NpyFile::element_count() const { return product(shape_); }

const std::uint8_t* NpyFile::as_uint8() const {
  if (dtype_ != NpyDtype::kUint8) {
    fail(path_, std::string("expected dtype uint8, got ") + npy_descr(dtype_));
  }
  return static_cast<const std::uint8_t*>(data_);
}

const float* NpyFile::as_float32() const {
  if (dtype_ != NpyDtype::kFloat32) {
    fail(path_, std::string("expected dtype float32, got ") + npy_descr(dtype_));
  }
  return static_cast<const float*>(data_);
}

const double* NpyFile::as_float64() const {
  if (dtype_ != NpyDtype::kFloat64) {
    fail(path_, std::string("expected dtype float64, got ") + npy_descr(dtype_));
  }
  return static_cast<const double*>(data_);
}

void NpyFile::require_shape(const std::vector<std::int64_t>& expected) const {
  bool match = expected.size() == shape_.size();
  for (std::size_t i = 0; match && i < expected.size(); ++i) {
    match = expected[i] < 0 || expected[i] == shape_[i];
  }
  if (!match) {
    fail(path_, "expected shape " + shape_string(expected) + " (-1: any), got " + shape_string(shape_));
  }
}

}  // namespace rbd::host
