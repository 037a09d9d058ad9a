// Empirical bias correction for int8 files (Nagel et al., "Data-Free
// Quantization Through Weight Equalization and Bias Correction", 2019,
// section 4.2, with calibration frames in place of BatchNorm statistics).
//
// Rounding the weights and the activations to int8 shifts the mean of a
// layer's output channel: a systematic error that every later layer, and
// the state fit, sees on every frame. The correction measures that shift on
// the calibration frames, layer by layer in network order (each layer's
// shift with the earlier layers' corrections in place), and subtracts it
// from the layer's float bias before the int8 file quantises it:
//
//   b'_c = b_c - (mean over frames and pixels of y_int8,c - y_f32,c),
//
// y the layer's output after the activation that follows it (a layer of its
// own), y_int8 dequantised with that tensor's quantisation. After, not
// before: the calibration clips a pre-activation range where the activation
// is flat (calibration.h), which moves the pre-activation mean without
// moving what the next layer sees; where the activation's slope is below 1
// the shift is under-corrected, never over. Convolutions and dense layers
// are corrected; the float32 file keeps its biases. A network's
// correction is kept only where it lowers the range search's output cost
// (range_search.h) on the same frames, so it can never make that cost worse.
//
// Label-free: it compares the int8 network with the float32 one only.
// Host code: exceptions on errors.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "model_builder.h"

namespace rbd::exporter {

struct BiasCorrectionResult {
  // The range search's costs without and with the correction (encoder: the
  // capped squared chordal distance; decoder: pixel MSE in [0, 1]); the
  // *_kept flags say which the returned spec has.
  double encoder_before = 0.0, encoder_after = 0.0;
  double decoder_before = 0.0, decoder_after = 0.0;
  bool encoder_kept = false, decoder_kept = false;
  std::size_t layers_corrected = 0;  // in the networks kept
  double largest_shift = 0.0;        // the largest |mean shift| removed, in the layer's output units
};

// The spec from which build_int8_model makes the corrected int8 file:
// `spec` with the int8 networks' conv and dense biases shifted as above, for
// the ranges in `cal` (calibrate() and search_ranges() for this spec).
// only_where_cost_falls = false keeps every network's correction (tests).
ModelSpec correct_int8_biases(const ModelSpec& spec, const std::string& f32_model_bytes,
                              const std::vector<std::vector<std::uint8_t>>& images, const Calibration& cal,
                              BiasCorrectionResult* result, bool only_where_cost_falls = true);

}  // namespace rbd::exporter
