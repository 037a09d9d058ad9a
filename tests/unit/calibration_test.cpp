// Activation range selection of the int8 calibration (exporter/calibration.h):
// the histogram's quantiles, the expected quantisation error after the
// activation that follows a tensor, the clips each method chooses, and the
// output-error range search (exporter/range_search.h) and the bias
// correction (exporter/bias_correction.h).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "bias_correction.h"
#include "calibration.h"
#include "model_builder.h"
#include "model_fixtures.h"
#include "range_search.h"
#include "rbd/model.h"

namespace {

std::vector<std::vector<std::uint8_t>> calibration_frames() {
  std::vector<std::vector<std::uint8_t>> frames;
  for (std::uint32_t k = 0; k < 16; ++k) frames.push_back(rbd_test::synthetic_frame(k));
  return frames;
}

using rbd::exporter::CalibrationMethod;
using rbd::exporter::CalibrationOptions;
using rbd::exporter::Histogram;
using rbd::exporter::Transfer;

// A million values spread evenly over [0, 1000) and one outlier at 3000.
Histogram uniform_with_outlier() {
  Histogram h(0.0, 3000.0, 6000);
  for (int i = 0; i < 1000000; ++i) h.add(0.001 * i);
  h.add(3000.0);
  return h;
}

TEST(Calibration, HistogramQuantilesInterpolateWithinBins) {
  const Histogram h = uniform_with_outlier();
  EXPECT_DOUBLE_EQ(h.total(), 1000001.0);
  EXPECT_NEAR(h.quantile(0.5), 500.0, 0.5);
  EXPECT_NEAR(h.quantile(0.99), 990.0, 0.5);
  EXPECT_NEAR(h.quantile(1.0), 3000.0, 0.5);
  EXPECT_NEAR(h.quantile(0.0), 0.0, 0.5);
}

TEST(Calibration, MinMaxKeepsTheOutlierAndMseClipsIt) {
  const Histogram h = uniform_with_outlier();
  CalibrationOptions o;
  o.bins = 6000;
  const auto minmax = rbd::exporter::choose_clip(h, o);
  EXPECT_DOUBLE_EQ(minmax.max, 3000.0);
  o.method = CalibrationMethod::kMse;
  const auto mse = rbd::exporter::choose_clip(h, o);
  // The clip c minimises 1e6 (c / 255)^2 / 12 + (3000 - c)^2 (the rest's
  // rounding against the outlier's clipping): c = 3000 / (1 + 1e6 / (12 255^2)) = 1315.
  EXPECT_NEAR(mse.max, 1315.0, 3.0);
  EXPECT_LT(h.quantisation_mse(mse.min, mse.max), h.quantisation_mse(minmax.min, minmax.max));
  o.method = CalibrationMethod::kPercentile;
  o.percentile = 99.0;
  EXPECT_NEAR(rbd::exporter::choose_clip(h, o).max, 990.0, 0.5);
}

// A pre-activation tensor in [-20, 10] followed by an ELU: the negative
// side maps to about -1 below -5, so its error after the ELU is tiny and
// the clip gives the positive side the levels.
TEST(Calibration, MseAfterAnEluClipsTheFlatNegativeTail) {
  Histogram h(-20.0, 10.0, 2048);
  for (int i = 0; i <= 3000; ++i) h.add(-20.0 + 0.01 * i);
  CalibrationOptions o;
  o.method = CalibrationMethod::kMse;
  const Transfer identity{};
  const Transfer elu{Transfer::Kind::kElu, 1.0};
  const auto plain = rbd::exporter::choose_clip(h, o, identity);
  const auto after_elu = rbd::exporter::choose_clip(h, o, elu);
  EXPECT_LT(plain.min, -15.0);  // uniform values: clipping costs more than it saves
  EXPECT_GT(after_elu.min, -12.0);
  EXPECT_LT(after_elu.min, -2.0);
  EXPECT_LT(h.quantisation_mse(after_elu.min, after_elu.max, elu), h.quantisation_mse(plain.min, plain.max, elu));
  // The ELU's slope and value.
  EXPECT_DOUBLE_EQ(elu.value(2.0), 2.0);
  EXPECT_NEAR(elu.value(-1.0), std::exp(-1.0) - 1.0, 1e-15);
  EXPECT_NEAR(elu.slope(-1.0), std::exp(-1.0), 1e-15);
  const Transfer relu{Transfer::Kind::kRelu, 1.0};
  EXPECT_DOUBLE_EQ(relu.slope(-3.0), 0.0);
  EXPECT_DOUBLE_EQ(h.quantisation_mse(0.0, 10.0, relu) > 0.0, true);
}

TEST(Calibration, MethodNamesParseAndUnknownOnesThrow) {
  EXPECT_EQ(rbd::exporter::parse_calibration_method("mse"), CalibrationMethod::kMse);
  EXPECT_EQ(rbd::exporter::parse_calibration_method("minmax"), CalibrationMethod::kMinMax);
  EXPECT_EQ(rbd::exporter::parse_calibration_method("percentile"), CalibrationMethod::kPercentile);
  EXPECT_THROW(rbd::exporter::parse_calibration_method("max"), std::runtime_error);
  CalibrationOptions bad;
  bad.method = CalibrationMethod::kPercentile;
  bad.percentile = 30.0;
  EXPECT_THROW(rbd::exporter::choose_clip(uniform_with_outlier(), bad), std::runtime_error);
}

// On a paper-size network, every method gives a model that loads, and the
// histogram methods only ever narrow a layer output's range (the inputs
// keep theirs).
TEST(Calibration, HistogramMethodsNarrowLayerRangesOfARealNetwork) {
  const rbd::exporter::ModelSpec spec = rbd_test::paper_size_spec(3);
  const std::string f32 = rbd::exporter::build_f32_model(spec);
  const auto frames = calibration_frames();
  const rbd::exporter::Calibration minmax = rbd::exporter::calibrate(f32, frames);
  CalibrationOptions o;
  o.method = CalibrationMethod::kMse;
  const rbd::exporter::Calibration mse = rbd::exporter::calibrate(f32, frames, o);
  ASSERT_EQ(mse.encoder.size(), minmax.encoder.size());
  EXPECT_EQ(mse.encoder[0].min, minmax.encoder[0].min);
  EXPECT_EQ(mse.encoder[0].max, minmax.encoder[0].max);
  EXPECT_EQ(mse.decoder[0].max, minmax.decoder[0].max);
  int narrowed = 0;
  for (std::size_t t = 1; t < mse.encoder.size(); ++t) {
    EXPECT_GE(mse.encoder[t].min, minmax.encoder[t].min - 1e-9) << t;
    EXPECT_LE(mse.encoder[t].max, minmax.encoder[t].max + 1e-9) << t;
    narrowed += (mse.encoder[t].max < minmax.encoder[t].max || mse.encoder[t].min > minmax.encoder[t].min);
  }
  EXPECT_GT(narrowed, 0);
  const std::string i8 = rbd::exporter::build_int8_model(spec, mse);
  const rbd_test::AlignedModel aligned(i8);
  rbd::Model loaded{};
  EXPECT_EQ(rbd::load_model(aligned.data(), aligned.size, &loaded), rbd::Status::kOk);
}

// The mean over frames of min(||R_int8 - R_f32||_F^2, 1), computed here
// from the two files (not by the search's own code).
double int8_vs_f32_chordal(const std::string& f32, const std::string& i8,
                           const std::vector<std::vector<std::uint8_t>>& frames) {
  rbd::exporter::RuntimeModel a(f32), b(i8);
  double sum = 0.0;
  for (const auto& img : frames) {
    rbd::Mat3 Ra{}, Rb{};
    EXPECT_EQ(a.predictor.encode(img.data(), img.size(), &Ra), rbd::Status::kOk);
    if (b.predictor.encode(img.data(), img.size(), &Rb) != rbd::Status::kOk) {
      sum += 1.0;
      continue;
    }
    double e = 0.0;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const double d = static_cast<double>(Ra.m[r][c]) - static_cast<double>(Rb.m[r][c]);
        e += d * d;
      }
    sum += std::min(e, 1.0);
  }
  return sum / static_cast<double>(frames.size());
}

// The search brings the int8 encoder closer to float32 on its frames, by
// its own measure and by one computed independently here; it never moves
// the networks' inputs or the tensors the int8 file does not requantise
// (pooling, up-sampling, the float latent), and the model loads.
TEST(RangeSearch, BringsTheInt8EncoderCloserToFloatAndKeepsFixedTensors) {
  const rbd::exporter::ModelSpec spec = rbd_test::paper_size_spec(3);
  const std::string f32 = rbd::exporter::build_f32_model(spec);
  const auto frames = calibration_frames();
  CalibrationOptions o;
  o.method = CalibrationMethod::kMse;
  const rbd::exporter::Calibration mse = rbd::exporter::calibrate(f32, frames, o);
  rbd::exporter::Calibration searched = mse;
  rbd::exporter::RangeSearchOptions so;
  so.show_progress = false;
  so.sweeps = 1;
  const rbd::exporter::RangeSearchResult r = rbd::exporter::search_ranges(spec, f32, frames, &searched, so);
  EXPECT_EQ(r.frames, frames.size());
  EXPECT_GT(r.changed, 0u);
  EXPECT_LT(r.encoder_after, r.encoder_before);
  EXPECT_LE(r.decoder_after, r.decoder_before);
  const std::string before = rbd::exporter::build_int8_model(spec, mse);
  const std::string after = rbd::exporter::build_int8_model(spec, searched);
  const double cost_before = int8_vs_f32_chordal(f32, before, frames);
  const double cost_after = int8_vs_f32_chordal(f32, after, frames);
  EXPECT_NEAR(cost_before, r.encoder_before, 1e-12);
  EXPECT_NEAR(cost_after, r.encoder_after, 1e-12);
  EXPECT_LT(cost_after, cost_before);
  const auto fixed = [](const rbd::exporter::FloatNetwork& net, std::size_t t, bool float_last) {
    if (t == 0) return true;
    const rbd::exporter::LayerType type = net.layers[t - 1].type;
    return type == rbd::exporter::LayerType::kMaxPool2d || type == rbd::exporter::LayerType::kUpsample ||
           (float_last && t == net.layers.size());
  };
  for (int n = 0; n < 2; ++n) {
    const auto& net = n == 0 ? spec.encoder : *spec.decoder;
    const auto& a = n == 0 ? mse.encoder : mse.decoder;
    const auto& b = n == 0 ? searched.encoder : searched.decoder;
    for (std::size_t t = 0; t < a.size(); ++t) {
      if (!fixed(net, t, n == 0 && spec.float_latent)) continue;
      EXPECT_EQ(a[t].min, b[t].min) << n << " " << t;
      EXPECT_EQ(a[t].max, b[t].max) << n << " " << t;
    }
  }
  const rbd_test::AlignedModel aligned(after);
  rbd::Model loaded{};
  EXPECT_EQ(rbd::load_model(aligned.data(), aligned.size, &loaded), rbd::Status::kOk);
}

// The mean over frames of the int8 file's latent 6-vector minus the float32
// file's, computed here from the two files' encodings.
std::vector<double> latent_mean_shift(const std::string& f32, const std::string& i8,
                                      const std::vector<std::vector<std::uint8_t>>& frames) {
  rbd::exporter::RuntimeModel a(f32), b(i8);
  std::vector<double> shift(6, 0.0);
  for (const auto& img : frames) {
    rbd::Mat3 R{};
    float za[6], zb[6];
    EXPECT_EQ(a.predictor.encode(img.data(), img.size(), &R, za), rbd::Status::kOk);
    EXPECT_EQ(b.predictor.encode(img.data(), img.size(), &R, zb), rbd::Status::kOk);
    for (int k = 0; k < 6; ++k) shift[k] += (static_cast<double>(zb[k]) - za[k]) / static_cast<double>(frames.size());
  }
  return shift;
}

double max_abs(const std::vector<double>& v) {
  double m = 0.0;
  for (double x : v) m = std::max(m, std::fabs(x));
  return m;
}

// Corrected in network order, the int8 encoder's last layer (the float
// latent) ends with no mean shift from float32 on the calibration frames:
// a wrong sign would double it, a missing layer leave it. Only biases of
// conv and dense layers change; the file loads.
TEST(BiasCorrection, RemovesTheLatentMeanShiftFromFloat32) {
  const rbd::exporter::ModelSpec spec = rbd_test::paper_size_spec(3);
  const std::string f32 = rbd::exporter::build_f32_model(spec);
  const auto frames = calibration_frames();
  CalibrationOptions o;
  o.method = CalibrationMethod::kMse;
  const rbd::exporter::Calibration cal = rbd::exporter::calibrate(f32, frames, o);
  rbd::exporter::BiasCorrectionResult r;
  const rbd::exporter::ModelSpec corrected = rbd::exporter::correct_int8_biases(spec, f32, frames, cal, &r, false);
  EXPECT_TRUE(r.encoder_kept);
  EXPECT_TRUE(r.decoder_kept);
  EXPECT_GT(r.layers_corrected, 4u);
  const std::string before = rbd::exporter::build_int8_model(spec, cal);
  const std::string after = rbd::exporter::build_int8_model(corrected, cal);
  const double shift_before = max_abs(latent_mean_shift(f32, before, frames));
  const double shift_after = max_abs(latent_mean_shift(f32, after, frames));
  EXPECT_GT(shift_before, 1e-4);
  EXPECT_LT(shift_after, 1e-3 * shift_before + 1e-6) << shift_before;
  ASSERT_EQ(corrected.encoder.layers.size(), spec.encoder.layers.size());
  int biases_changed = 0;
  for (std::size_t i = 0; i < spec.encoder.layers.size(); ++i) {
    const auto& a = spec.encoder.layers[i];
    const auto& b = corrected.encoder.layers[i];
    EXPECT_EQ(a.weights, b.weights) << i;
    const bool linear = a.type == rbd::exporter::LayerType::kConv2d || a.type == rbd::exporter::LayerType::kDense;
    if (!linear) {
      EXPECT_EQ(a.bias, b.bias) << i;
    }
    biases_changed += (a.bias != b.bias);
  }
  EXPECT_GT(biases_changed, 0);
  EXPECT_NEAR(r.encoder_before, int8_vs_f32_chordal(f32, before, frames), 1e-12);
  EXPECT_NEAR(r.encoder_after, int8_vs_f32_chordal(f32, after, frames), 1e-12);
  const rbd_test::AlignedModel aligned(after);
  rbd::Model loaded{};
  EXPECT_EQ(rbd::load_model(aligned.data(), aligned.size, &loaded), rbd::Status::kOk);
}

// With the gate (the tools' default), a network keeps its correction only
// where the output cost falls, so the returned spec's cost is never above
// the uncorrected one's, and a network not kept is the input's bit for bit.
TEST(BiasCorrection, KeepsACorrectionOnlyWhereTheOutputCostFalls) {
  const rbd::exporter::ModelSpec spec = rbd_test::paper_size_spec(5);
  const std::string f32 = rbd::exporter::build_f32_model(spec);
  const auto frames = calibration_frames();
  const rbd::exporter::Calibration cal = rbd::exporter::calibrate(f32, frames);
  rbd::exporter::BiasCorrectionResult r;
  const rbd::exporter::ModelSpec gated = rbd::exporter::correct_int8_biases(spec, f32, frames, cal, &r);
  EXPECT_EQ(r.encoder_kept, r.encoder_after < r.encoder_before);
  EXPECT_EQ(r.decoder_kept, r.decoder_after < r.decoder_before);
  const double cost = int8_vs_f32_chordal(f32, rbd::exporter::build_int8_model(gated, cal), frames);
  EXPECT_LE(cost, r.encoder_before + 1e-12);
  for (std::size_t i = 0; i < spec.encoder.layers.size() && !r.encoder_kept; ++i) {
    EXPECT_EQ(spec.encoder.layers[i].bias, gated.encoder.layers[i].bias) << i;
  }
  for (std::size_t i = 0; i < spec.decoder->layers.size() && !r.decoder_kept; ++i) {
    EXPECT_EQ(spec.decoder->layers[i].bias, gated.decoder->layers[i].bias) << i;
  }
}

}  // namespace
