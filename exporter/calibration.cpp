#include "calibration.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rbd::exporter {

CalibrationMethod parse_calibration_method(const std::string& name) {
  if (name == "minmax") return CalibrationMethod::kMinMax;
  if (name == "percentile") return CalibrationMethod::kPercentile;
  if (name == "mse") return CalibrationMethod::kMse;
  throw std::runtime_error("calibration method must be minmax, percentile or mse (got '" + name + "')");
}

std::string describe(const CalibrationOptions& o) {
  switch (o.method) {
    case CalibrationMethod::kMinMax:
      return "min/max per tensor over training frames, widened to include 0";
    case CalibrationMethod::kPercentile:
      return "percentiles " + std::to_string(100.0 - o.percentile) + " / " + std::to_string(o.percentile) +
             " per tensor over a " + std::to_string(o.bins) + "-bin histogram, widened to include 0";
    case CalibrationMethod::kMse:
      return "least expected squared quantisation error per tensor over a " + std::to_string(o.bins) +
             "-bin histogram, widened to include 0";
  }
  return "";
}

double activation_value(Activation a, double alpha, double x) {
  switch (a) {
    case Activation::kIdentity:
      return x;
    case Activation::kElu:
      return x > 0.0 ? x : alpha * (std::exp(x) - 1.0);
    case Activation::kRelu:
      return x > 0.0 ? x : 0.0;
    case Activation::kSigmoid:
      return 1.0 / (1.0 + std::exp(-x));
  }
  return x;
}

double Transfer::slope(double x) const {
  switch (kind) {
    case Kind::kIdentity:
      return 1.0;
    case Kind::kElu:
      return x > 0.0 ? 1.0 : alpha * std::exp(x);
    case Kind::kRelu:
      return x > 0.0 ? 1.0 : 0.0;
    case Kind::kSigmoid: {
      const double s = value(x);
      return s * (1.0 - s);
    }
  }
  return 1.0;
}

Histogram::Histogram(double lo, double hi, std::size_t bins) : lo_(lo), hi_(hi), counts_(std::max<std::size_t>(bins, 1)) {
  if (!(hi >= lo) || !std::isfinite(lo) || !std::isfinite(hi)) {
    throw std::runtime_error("histogram needs a finite range with lo <= hi");
  }
  width_ = hi > lo ? (hi - lo) / static_cast<double>(counts_.size()) : 1.0;
}

void Histogram::add(double v) {
  const double x = (v - lo_) / width_;
  const double last = static_cast<double>(counts_.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::clamp(std::floor(x), 0.0, last));
  counts_[i] += 1.0;
  total_ += 1.0;
}

double Histogram::quantile(double q) const {
  if (total_ <= 0.0) throw std::runtime_error("quantile of an empty histogram");
  const double target = std::clamp(q, 0.0, 1.0) * total_;
  double below = 0.0;
  for (std::size_t i = 0; i < counts_.size(); ++i) {
    if (below + counts_[i] >= target && counts_[i] > 0.0) {
      const double f = (target - below) / counts_[i];
      return lo_ + (static_cast<double>(i) + f) * width_;
    }
    below += counts_[i];
  }
  return hi_;
}

double Histogram::quantisation_mse(double clip_lo, double clip_hi, const Transfer& f) const {
  const double lo = std::min(clip_lo, 0.0), hi = std::max(clip_hi, 0.0);
  const double step = hi > lo ? (hi - lo) / 255.0 : 1.0 / 255.0;
  double err = 0.0;
  for (std::size_t i = 0; i < counts_.size(); ++i) {
    if (counts_[i] == 0.0) continue;
    const double v = center(i);
    if (v < lo || v > hi) {
      const double d = f.value(v) - f.value(v < lo ? lo : hi);
      err += counts_[i] * d * d;
    } else {
      const double g = f.slope(v);
      err += counts_[i] * g * g * step * step / 12.0;
    }
  }
  return total_ > 0.0 ? err / total_ : 0.0;
}

namespace {

// Coordinate search over bin edges: the upper clip with the lower held,
// then the lower with the upper held, twice.
ClipRange least_mse_clip(const Histogram& h, std::size_t bins, const Transfer& f) {
  ClipRange best{h.lo(), h.hi()};
  const double width = (h.hi() - h.lo()) / static_cast<double>(bins);
  if (!(width > 0.0)) return best;
  double best_err = h.quantisation_mse(best.min, best.max, f);
  for (int round = 0; round < 2; ++round) {
    for (std::size_t i = 1; i <= bins; ++i) {  // upper edges above the lower clip
      const double hi = h.lo() + static_cast<double>(i) * width;
      if (hi <= best.min) continue;
      const double e = h.quantisation_mse(best.min, hi, f);
      if (e < best_err) best_err = e, best.max = hi;
    }
    for (std::size_t i = 0; i < bins; ++i) {  // lower edges below the upper clip
      const double lo = h.lo() + static_cast<double>(i) * width;
      if (lo >= best.max) break;
      const double e = h.quantisation_mse(lo, best.max, f);
      if (e < best_err) best_err = e, best.min = lo;
    }
  }
  return best;
}

}  // namespace

ClipRange choose_clip(const Histogram& h, const CalibrationOptions& o, const Transfer& f) {
  switch (o.method) {
    case CalibrationMethod::kMinMax:
      return {h.lo(), h.hi()};
    case CalibrationMethod::kPercentile: {
      if (!(o.percentile > 50.0 && o.percentile <= 100.0)) {
        throw std::runtime_error("calibration percentile must be in (50, 100]");
      }
      return {h.quantile(1.0 - o.percentile / 100.0), h.quantile(o.percentile / 100.0)};
    }
    case CalibrationMethod::kMse:
      return least_mse_clip(h, o.bins, f);
  }
  return {h.lo(), h.hi()};
}

}  // namespace rbd::exporter
