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

// Several curves against the step index on shared axes, with a legend; the
// x axis is labelled "frame index t". Written atomically. Non-finite points
// are left out of the lines. A thin wrapper over write_xy_curves_png.
void write_curves_png(const std::string& path, const std::vector<int>& steps, const std::vector<Curve>& curves,
                      const std::string& title, const std::string& y_label);

struct XYCurve {
  std::string label;          // legend entry (empty: none)
  std::vector<double> x, y;   // one x per y; curves need not share x values
  std::vector<double> band;   // empty, or one per point: a shaded +- band
};

// Several curves, each with its own x values, on shared axes with a legend.
// x runs from the smallest to the largest finite x of all curves; y from 0
// (or below, for negative values) to the largest value, or on a log scale
// over the positive values when log_y. Points with a non-finite x or y (or a
// y <= 0 when log_y) are left out and break the line; a point with no drawn
// neighbour is marked by a dot. Written atomically.
void write_xy_curves_png(const std::string& path, const std::vector<XYCurve>& curves, const std::string& title,
                         const std::string& x_label, const std::string& y_label, bool log_y = false);

// Rows of equally sized RGB uint8 frames (H x W x 3, HWC), each enlarged
// `scale` times, a 2-pixel grey gap between frames and rows; row labels on
// the left. Written atomically.
void write_image_strip_png(const std::string& path, const std::vector<std::vector<std::vector<std::uint8_t>>>& rows,
                           const std::vector<std::string>& row_labels, int height, int width, int scale);

}  // namespace rbd::trainer
