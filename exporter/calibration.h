// Activation range selection for int8 calibration. The calibration pass
// records, for every tensor of a network, the values the float model
// produces on calibration frames; this file turns those values into the
// [min, max] that the tensor's int8 scale and zero point cover.
//
// Methods (docs/model-format.md, "Calibration"):
//   min/max      the whole range seen (a single outlier widens the step
//                of every value);
//   percentile   clip to the P and 100 - P percentiles of the values;
//   mse          the clip that minimises the expected squared quantisation
//                error over the histogram: rounding error step^2 / 12 for
//                values inside, (v - clip)^2 for values clipped; measured
//                after the activation that follows the tensor, if any (a
//                convolution's output is quantised before its ELU, whose
//                flat negative side needs few levels).
// Host code: exceptions on errors.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace rbd::exporter {

// The networks' non-linearities (the schema's ActivationKind, same values).
enum class Activation { kIdentity = 0, kElu = 1, kRelu = 2, kSigmoid = 3 };
double activation_value(Activation a, double alpha, double x);

enum class CalibrationMethod { kMinMax, kPercentile, kMse };

struct CalibrationOptions {
  CalibrationMethod method = CalibrationMethod::kMinMax;
  double percentile = 99.99;  // kPercentile: the upper percentile kept
  std::size_t bins = 2048;    // histogram resolution of kPercentile and kMse
};

// "minmax", "percentile" or "mse"; throws on anything else.
CalibrationMethod parse_calibration_method(const std::string& name);
// A one-line description for reports, e.g. "mse over a 2048-bin histogram".
std::string describe(const CalibrationOptions& options);

// The function applied to a tensor after its quantisation (the activation
// layer that follows it), so that errors are weighed where they matter.
struct Transfer {
  using Kind = Activation;
  Kind kind = Kind::kIdentity;
  double alpha = 1.0;  // ELU's alpha
  double value(double x) const { return activation_value(kind, alpha, x); }
  double slope(double x) const;
};

// A histogram of one tensor's values over a fixed [lo, hi] (the min and max
// of a first pass); values outside are counted in the end bins.
class Histogram {
 public:
  Histogram(double lo, double hi, std::size_t bins);
  void add(double v);
  double lo() const { return lo_; }
  double hi() const { return hi_; }
  double total() const { return total_; }
  // The value below which a fraction q in [0, 1] of the counts lie
  // (linear within a bin).
  double quantile(double q) const;
  // Expected squared error, after `f`, of quantising the histogram's values
  // to 256 levels covering [clip_lo, clip_hi] (0 included), per value.
  double quantisation_mse(double clip_lo, double clip_hi, const Transfer& f = {}) const;

 private:
  double center(std::size_t i) const { return lo_ + (static_cast<double>(i) + 0.5) * width_; }
  double lo_, hi_, width_;
  std::vector<double> counts_;
  double total_ = 0.0;
};

struct ClipRange {
  double min, max;
};
// The range a method chooses for one tensor's histogram; `f` is what follows
// the tensor (used by kMse).
ClipRange choose_clip(const Histogram& h, const CalibrationOptions& options, const Transfer& f = {});

}  // namespace rbd::exporter
