// Frames for the host tools: reading a PNG or raw RGB frame for a model,
// pixel MSE between two 8-bit images (pixels scaled to [0, 1]), and image
// strips (rows of frames, 3x nearest-neighbour zoom) written with OpenCV.
#pragma once

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "rbd/model.h"

namespace rbd::tools {

using Image = std::vector<std::uint8_t>;  // H x W x C bytes, row-major RGB

using Image = std::vector<std::uint8_t>;

inline Image read_frame(const std::string& path, const rbd::Model& m) {
  const std::size_t bytes = static_cast<std::size_t>(m.image_height) * m.image_width * m.image_channels;
  if (path.size() > 4 && path.substr(path.size() - 4) == ".rgb") {
    // Raw H x W x C bytes, row-major RGB (the golden vectors' inputs).
    std::ifstream in(path, std::ios::binary);
    Image raw((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!in.eof() && !in) throw std::runtime_error(path + ": cannot read");
    if (raw.size() != bytes) {
      throw std::runtime_error(path + ": " + std::to_string(raw.size()) + " bytes, the model takes " + std::to_string(bytes));
    }
    return raw;
  }
  const cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) {
    throw std::runtime_error(path + ": cannot read the image");
  }
  if (static_cast<std::uint32_t>(bgr.rows) != m.image_height || static_cast<std::uint32_t>(bgr.cols) != m.image_width ||
      m.image_channels != 3) {
    throw std::runtime_error(path + ": image is " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
                             ", the model takes " + std::to_string(m.image_width) + "x" + std::to_string(m.image_height) +
                             "x" + std::to_string(m.image_channels));
  }
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return Image(rgb.data, rgb.data + rgb.total() * 3);
}

inline double pixel_mse(const Image& a, const Image& b) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = (static_cast<double>(a[i]) - static_cast<double>(b[i])) / 255.0;
    s += d * d;
  }
  return s / static_cast<double>(a.size());
}

inline void write_strip(const std::string& path, const std::vector<Image>& top, const std::vector<Image>& bottom, int h, int w) {
  const int zoom = 3;
  const int cols = static_cast<int>(std::max(top.size(), bottom.size()));
  const int rows = (top.empty() ? 0 : 1) + (bottom.empty() ? 0 : 1);
  cv::Mat strip(rows * (h * zoom + 2) + 2, cols * (w * zoom + 2) + 2, CV_8UC3, cv::Scalar(40, 40, 40));
  int row = 0;
  for (const std::vector<Image>* images : {&top, &bottom}) {
    if (images->empty()) continue;
    for (std::size_t k = 0; k < images->size(); ++k) {
      cv::Mat rgb(h, w, CV_8UC3, const_cast<std::uint8_t*>((*images)[k].data()));
      cv::Mat big;
      cv::resize(rgb, big, cv::Size(w * zoom, h * zoom), 0, 0, cv::INTER_NEAREST);
      cv::cvtColor(big, big, cv::COLOR_RGB2BGR);
      big.copyTo(strip(cv::Rect(2 + static_cast<int>(k) * (w * zoom + 2), 2 + row * (h * zoom + 2), w * zoom, h * zoom)));
    }
    ++row;
  }
  if (!cv::imwrite(path, strip)) {
    throw std::runtime_error(path + ": cannot write");
  }
}


}  // namespace rbd::tools
