#include "figures.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "atomic_output.h"

namespace rbd::trainer {
namespace {

void write_png_atomic(const std::string& path, const cv::Mat& bgr) {
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", bgr, bytes)) {
    throw std::runtime_error(path + ": PNG encoding failed");
  }
  rbd::host::write_file_atomic(path, std::string(bytes.begin(), bytes.end()));
}

std::string format_tick(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

}  // namespace

void write_error_plot_png(const std::string& path, const std::vector<int>& steps, const std::vector<double>& mean,
                          const std::vector<double>& std_dev, const std::string& title, const std::string& y_label) {
  if (std_dev.size() != mean.size()) {
    throw std::runtime_error("error plot: steps, mean and std must be non-empty and of equal length");
  }
  write_curves_png(path, steps, {Curve{"", mean, std_dev}}, title, y_label);
}

void write_curves_png(const std::string& path, const std::vector<int>& steps, const std::vector<Curve>& curves,
                      const std::string& title, const std::string& y_label) {
  if (steps.empty() || curves.empty()) throw std::runtime_error("curve plot: no steps or no curves");
  for (const Curve& c : curves) {
    if (c.mean.size() != steps.size() || (!c.std_dev.empty() && c.std_dev.size() != steps.size())) {
      throw std::runtime_error("curve plot: curve '" + c.label + "' has " + std::to_string(c.mean.size()) +
                               " points for " + std::to_string(steps.size()) + " steps");
    }
  }
  const int W = 720, H = 440, left = 80, right = 20, top = 40, bottom = 60;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double y_max = 0.0;
  for (const Curve& c : curves)
    for (std::size_t i = 0; i < c.mean.size(); ++i) {
      const double y = c.mean[i] + (c.std_dev.empty() ? 0.0 : c.std_dev[i]);
      if (std::isfinite(y)) y_max = std::max(y_max, y);
    }
  if (!(y_max > 0.0)) y_max = 1.0;
  y_max *= 1.05;
  const double x_min = steps.front(), x_max = std::max<double>(steps.back(), x_min + 1);
  auto px = [&](double x) { return left + static_cast<int>((x - x_min) / (x_max - x_min) * (W - left - right)); };
  auto py = [&](double y) { return top + static_cast<int>((1.0 - std::min(y, y_max) / y_max) * (H - top - bottom)); };
  // Line colours (BGR), then the lighter band colour of each.
  const cv::Scalar colours[] = {{160, 60, 0}, {0, 100, 220}, {40, 150, 40}, {140, 40, 160}, {0, 0, 0}};
  const cv::Scalar bands[] = {{240, 215, 190}, {190, 215, 250}, {200, 235, 200}, {235, 200, 240}, {220, 220, 220}};
  const std::size_t n_colours = sizeof colours / sizeof colours[0];
  // Shaded +- std bands, all before any line.
  for (std::size_t k = 0; k < curves.size(); ++k) {
    const Curve& c = curves[k];
    if (c.std_dev.empty()) continue;
    std::vector<cv::Point> band;
    for (std::size_t i = 0; i < steps.size(); ++i) band.emplace_back(px(steps[i]), py(c.mean[i] + c.std_dev[i]));
    for (std::size_t i = steps.size(); i-- > 0;) band.emplace_back(px(steps[i]), py(std::max(0.0, c.mean[i] - c.std_dev[i])));
    cv::Mat layer = img.clone();
    cv::fillPoly(layer, std::vector<std::vector<cv::Point>>{band}, bands[k % n_colours]);
    cv::addWeighted(layer, curves.size() > 1 ? 0.5 : 1.0, img, curves.size() > 1 ? 0.5 : 0.0, 0.0, img);
  }
  // Axes, ticks, grid.
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200);
  for (int k = 0; k <= 5; ++k) {
    const double y = y_max * k / 5.0;
    cv::line(img, {left, py(y)}, {W - right, py(y)}, grey, 1);
    cv::putText(img, format_tick(y), {5, py(y) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black, 1, cv::LINE_AA);
  }
  const int n_xticks = std::min<int>(10, static_cast<int>(x_max - x_min));
  for (int k = 0; k <= n_xticks; ++k) {
    const double x = x_min + (x_max - x_min) * k / std::max(1, n_xticks);
    cv::line(img, {px(x), H - bottom}, {px(x), H - bottom + 5}, black, 1);
    cv::putText(img, format_tick(std::round(x)), {px(x) - 8, H - bottom + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black, 1,
                cv::LINE_AA);
  }
  cv::line(img, {left, top}, {left, H - bottom}, black, 1);
  cv::line(img, {left, H - bottom}, {W - right, H - bottom}, black, 1);
  // Mean curves and their legend.
  for (std::size_t k = 0; k < curves.size(); ++k) {
    const Curve& c = curves[k];
    for (std::size_t i = 1; i < steps.size(); ++i) {
      if (!std::isfinite(c.mean[i - 1]) || !std::isfinite(c.mean[i])) continue;
      cv::line(img, {px(steps[i - 1]), py(c.mean[i - 1])}, {px(steps[i]), py(c.mean[i])}, colours[k % n_colours], 2,
               cv::LINE_AA);
    }
    if (!c.label.empty()) {
      const int y = top + 35 + 18 * static_cast<int>(k);
      cv::line(img, {W - right - 170, y - 4}, {W - right - 145, y - 4}, colours[k % n_colours], 2, cv::LINE_AA);
      cv::putText(img, c.label, {W - right - 140, y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
    }
  }
  cv::putText(img, title, {left, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.55, black, 1, cv::LINE_AA);
  cv::putText(img, "frame index t", {W / 2 - 40, H - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  cv::putText(img, y_label, {left + 5, top + 15}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  write_png_atomic(path, img);
}

void write_image_strip_png(const std::string& path, const std::vector<std::vector<std::vector<std::uint8_t>>>& rows,
                           const std::vector<std::string>& row_labels, int height, int width, int scale) {
  if (rows.empty() || rows.front().empty() || row_labels.size() != rows.size() || scale < 1) {
    throw std::runtime_error("image strip: need at least one non-empty row, one label per row, scale >= 1");
  }
  const int gap = 2, label_w = 60;
  const int cols = static_cast<int>(rows.front().size());
  const int cell_w = width * scale, cell_h = height * scale;
  const int W = label_w + cols * (cell_w + gap) + gap;
  const int H = static_cast<int>(rows.size()) * (cell_h + gap) + gap;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(128, 128, 128));
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const int y0 = gap + static_cast<int>(r) * (cell_h + gap);
    cv::putText(img, row_labels[r], {4, y0 + cell_h / 2 + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 255), 1,
                cv::LINE_AA);
    for (int c = 0; c < cols && c < static_cast<int>(rows[r].size()); ++c) {
      const auto& frame = rows[r][static_cast<std::size_t>(c)];
      if (frame.empty()) continue;  // a blank cell
      if (frame.size() != static_cast<std::size_t>(height * width * 3)) {
        throw std::runtime_error("image strip: frame of wrong size");
      }
      cv::Mat rgb(height, width, CV_8UC3, const_cast<std::uint8_t*>(frame.data()));
      cv::Mat bgr, big;
      cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
      cv::resize(bgr, big, {cell_w, cell_h}, 0, 0, cv::INTER_NEAREST);
      big.copyTo(img(cv::Rect(label_w + gap + c * (cell_w + gap), y0, cell_w, cell_h)));
    }
  }
  write_png_atomic(path, img);
}

}  // namespace rbd::trainer
