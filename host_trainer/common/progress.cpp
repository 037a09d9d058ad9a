#include "progress.h"

#include <unistd.h>

#include <cstdio>

namespace rbd::host {

ProgressBar::ProgressBar(std::string label, std::int64_t total)
    : label_(std::move(label)),
      total_(total > 0 ? total : 1),
      tty_(::isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_ - std::chrono::seconds(1)) {}

void ProgressBar::update(std::int64_t done, const std::string& note) {
  done_ = done < total_ ? done : total_;
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (now - last_draw_ >= std::chrono::milliseconds(100)) {
      last_draw_ = now;
      draw(note, false);
    }
    return;
  }
  const int decile = static_cast<int>(10 * done_ / total_);
  if (decile != last_decile_) {
    last_decile_ = decile;
    draw(note, true);
  }
}

void ProgressBar::finish(const std::string& note) {
  if (finished_) {
    return;
  }
  finished_ = true;
  // The bar ends where the work ended: a run stopped early shows how far it got.
  if (tty_ || last_decile_ != 10) {
    draw(note, true);
  }
}

void ProgressBar::draw(const std::string& note, bool final_line) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double fraction = static_cast<double>(done_) / static_cast<double>(total_);
  const double eta = fraction > 0.0 ? elapsed * (1.0 - fraction) / fraction : 0.0;
  constexpr int kWidth = 30;
  const int filled = static_cast<int>(fraction * kWidth);
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.append(static_cast<std::size_t>(kWidth - filled), '.');
  std::fprintf(stderr, "%s%s [%s] %3.0f%% %lld/%lld %.1fs elapsed, ETA %.1fs%s%s%s", tty_ ? "\r\033[K" : "",
               label_.c_str(), bar.c_str(), 100.0 * fraction, static_cast<long long>(done_),
               static_cast<long long>(total_), elapsed, eta, note.empty() ? "" : "  ", note.c_str(),
               (final_line || !tty_) ? "\n" : "");
  if (tty_ && final_line) {
    last_decile_ = 10;
  }
  std::fflush(stderr);
}

}  // namespace rbd::host
