// PNG figures of the evaluation, drawn with OpenCV.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace rbd::trainer {

// A line plot of mean +- std (shaded) against the step index; title and
// axis labels as given. Written atomically.
void write_error_plot_png(const std::string& path, const std::vector<int>& steps, const std::vector<double>& mean,
                          const std::vector<double>& std_dev, const std::string& title, const std::string& y_label);

struct Curve {
  std::string label;             // legend entry (empty: none)
  std::vector<double> mean;      // one value per step
  std::vector<double> std_dev;   // empty, or one per step: a shaded +- band
};

// Several curves against the step index on shared axes, with a legend.
// Written atomically. Non-finite points are left out of the lines.
void write_curves_png(const std::string& path, const std::vector<int>& steps, const std::vector<Curve>& curves,
                      const std::string& title, const std::string& y_label);

// Rows of equally sized RGB uint8 frames (H x W x 3, HWC), each enlarged
// `scale` times, a 2-pixel grey gap between frames and rows; row labels on
// the left. Written atomically.
void write_image_strip_png(const std::string& path, const std::vector<std::vector<std::vector<std::uint8_t>>>& rows,
                           const std::vector<std::string>& row_labels, int height, int width, int scale);

}  // namespace rbd::trainer
