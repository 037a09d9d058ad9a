// A progress bar on stderr for long host jobs: redrawn in place on a
// terminal, one line per 10% otherwise (logs, CI).
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace rbd::host {

class ProgressBar {
 public:
  ProgressBar(std::string label, std::int64_t total);
  // Sets the number of finished items (monotonic) and an optional note
  // (e.g. current losses); redraws at most 10 times a second.
  void update(std::int64_t done, const std::string& note = "");
  // Draws the final state (as last set by update) and ends the line.
  void finish(const std::string& note = "");

 private:
  void draw(const std::string& note, bool final_line);

  std::string label_;
  std::int64_t total_;
  std::int64_t done_ = 0;
  int last_decile_ = -1;
  bool tty_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace rbd::host
