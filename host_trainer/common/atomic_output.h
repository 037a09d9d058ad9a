// Crash-safe outputs: a result either exists complete under its final name
// or not at all.
#pragma once

#include <string>

namespace rbd::host {

// Writes `bytes` to `path` via `path.tmp-<pid>`, fsync and rename(2).
void write_file_atomic(const std::string& path, const std::string& bytes);

// The whole file at `path` (binary); throws std::runtime_error "PATH: cannot read".
std::string read_file(const std::string& path);

// A directory that is filled under a temporary name next to the final one
// (`<final>.partial-<pid>`) and renamed into place by commit(). If the
// process dies first, only the `.partial-*` directory is left behind, never
// a half-written directory under the final name. The destructor removes an
// uncommitted staging directory (error paths).
class StagingDirectory {
 public:
  // Throws if `final_path` exists and !overwrite, or if the staging
  // directory cannot be created.
  StagingDirectory(std::string final_path, bool overwrite);
  ~StagingDirectory();
  StagingDirectory(const StagingDirectory&) = delete;
  StagingDirectory& operator=(const StagingDirectory&) = delete;

  const std::string& path() const { return staging_path_; }
  std::string file(const std::string& name) const { return staging_path_ + "/" + name; }

  // Renames the staging directory to the final path (replacing an existing
  // one when overwrite was allowed: the old one is moved aside first, then
  // deleted).
  void commit();

 private:
  std::string final_path_;
  std::string staging_path_;
  bool overwrite_;
  bool committed_ = false;
};

}  // namespace rbd::host
