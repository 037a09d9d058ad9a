#include "figures.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <utility>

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

// v with a fixed number of decimals, never "-0".
std::string format_fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  std::string s = buf;
  if (s.size() > 1 && s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

// The smallest 1, 2 or 5 x 10^k that is >= raw (raw > 0).
double nice_step(double raw) {
  if (!(raw > 0.0) || !std::isfinite(raw)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * p >= raw * (1.0 - 1e-9)) return m * p;
  }
  return 10.0 * p;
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
  const std::vector<double> x(steps.begin(), steps.end());
  std::vector<XYCurve> xy;
  xy.reserve(curves.size());
  for (const Curve& c : curves) {
    if (c.mean.size() != steps.size() || (!c.std_dev.empty() && c.std_dev.size() != steps.size())) {
      throw std::runtime_error("curve plot: curve '" + c.label + "' has " + std::to_string(c.mean.size()) +
                               " points for " + std::to_string(steps.size()) + " steps");
    }
    xy.push_back(XYCurve{c.label, x, c.mean, c.std_dev});
  }
  write_xy_curves_png(path, xy, title, "frame index t", y_label, false);
}

void write_xy_curves_png(const std::string& path, const std::vector<XYCurve>& curves, const std::string& title,
                         const std::string& x_label, const std::string& y_label, bool log_y) {
  if (curves.empty()) throw std::runtime_error("curve plot: no curves");
  for (const XYCurve& c : curves) {
    if (c.x.size() != c.y.size() || (!c.band.empty() && c.band.size() != c.y.size())) {
      throw std::runtime_error("curve plot: curve '" + c.label + "' has " + std::to_string(c.x.size()) + " x, " +
                               std::to_string(c.y.size()) + " y and " + std::to_string(c.band.size()) +
                               " band values");
    }
  }
  const int W = 720, H = 440, left = 80, right = 20, top = 40, bottom = 60;
  const int plot_w = W - left - right, plot_h = H - top - bottom;
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200);
  auto drawn = [&](const XYCurve& c, std::size_t i) {
    return std::isfinite(c.x[i]) && std::isfinite(c.y[i]) && (!log_y || c.y[i] > 0.0);
  };
  auto band_at = [](const XYCurve& c, std::size_t i) {
    return c.band.empty() || !std::isfinite(c.band[i]) ? 0.0 : std::fabs(c.band[i]);
  };

  // x range: every finite x of every curve.
  double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min;
  bool integer_x = true;
  for (const XYCurve& c : curves)
    for (double x : c.x) {
      if (!std::isfinite(x)) continue;
      x_min = std::min(x_min, x);
      x_max = std::max(x_max, x);
      integer_x = integer_x && std::floor(x) == x;
    }
  if (!std::isfinite(x_min)) throw std::runtime_error("curve plot: no finite x values");
  if (!(x_max > x_min)) x_max = x_min + 1.0;

  // y range over the drawn points: linear from min(0, y) to the largest
  // y + band, 5% headroom; log over the positive values, 5% padding.
  double y_lo = 0.0, y_hi = 0.0;  // linear: values; log: log10 of values
  {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const XYCurve& c : curves)
      for (std::size_t i = 0; i < c.y.size(); ++i) {
        if (!drawn(c, i)) continue;
        const double b = band_at(c, i);
        lo = std::min(lo, log_y && c.y[i] - b > 0.0 ? c.y[i] - b : c.y[i]);
        hi = std::max(hi, c.y[i] + b);
      }
    if (log_y) {
      if (!std::isfinite(lo)) throw std::runtime_error("curve plot: no positive values for a log y axis");
      y_lo = std::log10(lo);
      y_hi = std::log10(hi);
      if (!(y_hi - y_lo > 1e-9)) {
        y_lo -= 0.5;
        y_hi += 0.5;
      }
      const double pad = 0.05 * (y_hi - y_lo);
      y_lo -= pad;
      y_hi += pad;
    } else {
      if (std::isfinite(lo)) {
        y_lo = std::min(0.0, lo);
        y_hi = std::max(0.0, hi);
      }
      if (!(y_hi > y_lo)) y_hi = y_lo + 1.0;
      y_hi = y_lo + (y_hi - y_lo) * 1.05;
    }
  }

  auto px = [&](double x) { return left + static_cast<int>((x - x_min) / (x_max - x_min) * plot_w); };
  auto py = [&](double y) {
    const double f = log_y ? (std::log10(std::max(y, std::numeric_limits<double>::min())) - y_lo) / (y_hi - y_lo)
                           : (y - y_lo) / (y_hi - y_lo);
    return top + static_cast<int>((1.0 - std::clamp(f, 0.0, 1.0)) * plot_h);
  };

  // Line colours (BGR), then the lighter band colour of each.
  static const cv::Scalar colours[] = {{160, 60, 0}, {0, 100, 220}, {40, 150, 40}, {140, 40, 160},
                                       {0, 0, 0},    {30, 30, 200}, {170, 150, 0}, {30, 90, 140}};
  static const cv::Scalar bands[] = {{240, 215, 190}, {190, 215, 250}, {200, 235, 200}, {235, 200, 240},
                                     {220, 220, 220}, {200, 200, 245}, {240, 235, 190}, {200, 220, 235}};
  const std::size_t n_colours = sizeof colours / sizeof colours[0];
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));

  // Shaded +- bands, all before any line; one polygon per unbroken run.
  for (std::size_t k = 0; k < curves.size(); ++k) {
    const XYCurve& c = curves[k];
    if (c.band.empty()) continue;
    std::vector<std::vector<cv::Point>> polys;
    for (std::size_t i = 0; i < c.y.size();) {
      if (!drawn(c, i) || !std::isfinite(c.band[i])) {
        ++i;
        continue;
      }
      std::size_t j = i;
      while (j < c.y.size() && drawn(c, j) && std::isfinite(c.band[j])) ++j;
      std::vector<cv::Point> poly;
      for (std::size_t m = i; m < j; ++m) poly.emplace_back(px(c.x[m]), py(c.y[m] + band_at(c, m)));
      for (std::size_t m = j; m-- > i;) {
        const double low = c.y[m] - band_at(c, m);
        poly.emplace_back(px(c.x[m]), py(log_y ? low : std::max(y_lo, low)));
      }
      polys.push_back(std::move(poly));
      i = j;
    }
    if (polys.empty()) continue;
    cv::Mat layer = img.clone();
    cv::fillPoly(layer, polys, bands[k % n_colours]);
    cv::addWeighted(layer, curves.size() > 1 ? 0.5 : 1.0, img, curves.size() > 1 ? 0.5 : 0.0, 0.0, img);
  }

  // y grid and ticks.
  std::vector<double> y_ticks;
  if (log_y) {
    // Decades if at least three fit, else 1-2-5, else 1..9 per decade, else
    // five evenly spaced values.
    const std::vector<std::vector<double>> mantissas = {{1.0}, {1.0, 2.0, 5.0}, {1, 2, 3, 4, 5, 6, 7, 8, 9}};
    for (const std::vector<double>& ms : mantissas) {
      std::vector<double> t;
      for (int e = static_cast<int>(std::floor(y_lo)); e <= static_cast<int>(std::ceil(y_hi)); ++e)
        for (double m : ms) {
          const double v = m * std::pow(10.0, e), l = std::log10(v);
          if (l >= y_lo - 1e-9 && l <= y_hi + 1e-9) t.push_back(v);
        }
      if (t.size() > 10) {  // many decades: every n-th
        const std::size_t every = (t.size() + 9) / 10;
        std::vector<double> thin;
        for (std::size_t i = 0; i < t.size(); i += every) thin.push_back(t[i]);
        t = thin;
      }
      if (t.size() >= 3 || (&ms == &mantissas.back() && t.size() >= 2)) {
        y_ticks = t;
        break;
      }
    }
    if (y_ticks.empty())
      for (int k = 0; k <= 5; ++k) y_ticks.push_back(std::pow(10.0, y_lo + (y_hi - y_lo) * k / 5.0));
  } else {
    for (int k = 0; k <= 5; ++k) y_ticks.push_back(y_lo + (y_hi - y_lo) * k / 5.0);
  }
  for (double y : y_ticks) {
    cv::line(img, {left, py(y)}, {W - right, py(y)}, grey, 1);
    cv::putText(img, format_tick(y), {5, py(y) + 4}, font, 0.4, black, 1, cv::LINE_AA);
  }

  // x ticks at multiples of 1, 2 or 5 x 10^k (whole numbers when every x is
  // one), as dense as the labels allow without overlapping.
  double x_step = nice_step((x_max - x_min) / 10.0);
  if (integer_x) x_step = std::max(x_step, 1.0);
  std::vector<std::pair<double, std::string>> x_ticks;
  for (int attempt = 0; attempt < 12; ++attempt) {
    const int decimals = x_step >= 1.0 ? 0 : std::min(12, static_cast<int>(std::ceil(-std::log10(x_step) - 1e-9)));
    x_ticks.clear();
    int widest = 0;
    const double k0 = std::ceil(x_min / x_step - 1e-9), k1 = std::floor(x_max / x_step + 1e-9);
    for (double k = k0; k <= k1; k += 1.0) {
      const double x = k * x_step;
      x_ticks.emplace_back(x, format_fixed(x, decimals));
      int baseline = 0;
      widest = std::max(widest, cv::getTextSize(x_ticks.back().second, font, 0.4, 1, &baseline).width);
    }
    if (x_ticks.size() <= 1 || x_step / (x_max - x_min) * plot_w >= widest + 12) break;
    x_step = nice_step(x_step * 1.01);
  }
  for (const auto& [x, text] : x_ticks) {
    cv::line(img, {px(x), H - bottom}, {px(x), H - bottom + 5}, black, 1);
    int baseline = 0;
    const int w = cv::getTextSize(text, font, 0.4, 1, &baseline).width;
    cv::putText(img, text, {std::clamp(px(x) - w / 2, 0, W - w - 1), H - bottom + 20}, font, 0.4, black, 1,
                cv::LINE_AA);
  }
  cv::line(img, {left, top}, {left, H - bottom}, black, 1);
  cv::line(img, {left, H - bottom}, {W - right, H - bottom}, black, 1);

  // Curves (broken where a point is left out; a lone point is a dot) and the
  // legend, its text column wide enough for the longest label.
  int legend_w = 140;
  for (const XYCurve& c : curves) {
    int baseline = 0;
    if (!c.label.empty()) legend_w = std::max(legend_w, cv::getTextSize(c.label, font, 0.45, 1, &baseline).width + 5);
  }
  const int legend_x = W - right - legend_w;
  int legend_row = 0;
  for (std::size_t k = 0; k < curves.size(); ++k) {
    const XYCurve& c = curves[k];
    const cv::Scalar& colour = colours[k % n_colours];
    for (std::size_t i = 0; i < c.y.size(); ++i) {
      if (!drawn(c, i)) continue;
      const bool prev = i > 0 && drawn(c, i - 1), next = i + 1 < c.y.size() && drawn(c, i + 1);
      if (prev) {
        cv::line(img, {px(c.x[i - 1]), py(c.y[i - 1])}, {px(c.x[i]), py(c.y[i])}, colour, 2, cv::LINE_AA);
      } else if (!next) {
        cv::circle(img, {px(c.x[i]), py(c.y[i])}, 3, colour, cv::FILLED, cv::LINE_AA);
      }
    }
    if (!c.label.empty()) {
      const int y = top + 35 + 18 * legend_row++;
      cv::line(img, {legend_x - 30, y - 4}, {legend_x - 5, y - 4}, colour, 2, cv::LINE_AA);
      cv::putText(img, c.label, {legend_x, y}, font, 0.45, black, 1, cv::LINE_AA);
    }
  }
  cv::putText(img, title, {left, 25}, font, 0.55, black, 1, cv::LINE_AA);
  {
    int baseline = 0;
    const int w = cv::getTextSize(x_label, font, 0.45, 1, &baseline).width;
    cv::putText(img, x_label, {std::max(0, left + plot_w / 2 - w / 2), H - 15}, font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::putText(img, y_label, {left + 5, top + 15}, font, 0.45, black, 1, cv::LINE_AA);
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
