#include "atomic_output.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

namespace rbd::host {

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot read");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}
namespace fs = std::filesystem;

namespace {

std::string pid_suffix() { return std::to_string(static_cast<long>(::getpid())); }

void fsync_path(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

std::string parent_of(const std::string& path) {
  const fs::path p = fs::path(path).parent_path();
  return p.empty() ? std::string(".") : p.string();
}

}  // namespace

void write_file_atomic(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp-" + pid_suffix();
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) {
    throw std::runtime_error(tmp + ": cannot open for writing: " + std::strerror(errno));
  }
  bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  ok = (std::fflush(f) == 0) && ok;
  ok = (::fsync(::fileno(f)) == 0) && ok;
  ok = (std::fclose(f) == 0) && ok;
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": atomic write failed: " + why);
  }
  fsync_path(parent_of(path));
}

StagingDirectory::StagingDirectory(std::string final_path, bool overwrite)
    : final_path_(std::move(final_path)), overwrite_(overwrite) {
  while (final_path_.size() > 1 && final_path_.back() == '/') {
    final_path_.pop_back();
  }
  if (fs::exists(final_path_) && !overwrite_) {
    throw std::runtime_error(final_path_ + " already exists (use --force to replace it)");
  }
  staging_path_ = final_path_ + ".partial-" + pid_suffix();
  std::error_code ec;
  fs::remove_all(staging_path_, ec);
  fs::create_directories(staging_path_, ec);
  if (ec) {
    throw std::runtime_error(staging_path_ + ": cannot create directory: " + ec.message());
  }
}

StagingDirectory::~StagingDirectory() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_path_, ec);
  }
}

void StagingDirectory::commit() {
  std::error_code ec;
  std::string old_path;
  if (fs::exists(final_path_)) {
    if (!overwrite_) {
      throw std::runtime_error(final_path_ + " appeared while writing; not replacing it");
    }
    old_path = final_path_ + ".old-" + pid_suffix();
    fs::remove_all(old_path, ec);
    fs::rename(final_path_, old_path, ec);
    if (ec) {
      throw std::runtime_error(final_path_ + ": cannot move the old version aside: " + ec.message());
    }
  }
  fs::rename(staging_path_, final_path_, ec);
  if (ec) {
    throw std::runtime_error(final_path_ + ": cannot rename " + staging_path_ + " into place: " + ec.message());
  }
  committed_ = true;
  fsync_path(parent_of(final_path_));
  if (!old_path.empty()) {
    fs::remove_all(old_path, ec);
  }
}

}  // namespace rbd::host
