// Output-error range search for int8 calibration.
//
// The calibration methods (calibration.h) choose each tensor's range from
// that tensor's own values: the least expected squared quantisation error
// of the tensor, one tensor at a time. What a flight model needs is the
// least error at the network's output. The search starts from those ranges
// and, tensor by tensor (coordinate descent), tries narrower and wider
// ranges, keeping a change only where the int8 network's output moves
// closer to the float32 network's on the calibration frames:
//
//   encoder: the mean over frames of min(||R_int8 - R_f32||_F^2, 1), the
//            squared chordal distance of the two attitudes, capped (about
//            41 degrees) so that a frame whose encoding flips in one file
//            does not decide the ranges of every other frame;
//   decoder: the mean squared pixel difference of the two decoded images,
//            both from the float32 encoder's attitude.
//
// Label-free: it compares the int8 file with the float32 file only.
// Host code: exceptions on errors.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "model_builder.h"
#include "rbd/model.h"
#include "rbd/predictor.h"

namespace rbd::exporter {

// A model file loaded into the flight runtime, with its arena and predictor.
struct RuntimeModel {
  std::vector<std::uint32_t> words;  // the runtime reads from a 4-byte aligned buffer
  rbd::Model model{};
  std::vector<std::uint32_t> arena;
  rbd::Predictor predictor;
  explicit RuntimeModel(const std::string& bytes);
  RuntimeModel(const RuntimeModel&) = delete;
  RuntimeModel& operator=(const RuntimeModel&) = delete;
};

// The float32 file's outputs on the calibration frames, which an int8 file
// is measured against: the frames its encoder encodes, their attitudes and,
// with a decoder, the images it decodes from those attitudes.
struct OutputReference {
  std::vector<const std::vector<std::uint8_t>*> images;  // into the frames given to make_output_reference
  std::vector<rbd::Mat3> inertial_R_body;
  std::vector<std::vector<std::uint8_t>> decoded;  // empty without a decoder
  std::size_t image_bytes = 0;
};
OutputReference make_output_reference(const std::string& f32_model_bytes,
                                      const std::vector<std::vector<std::uint8_t>>& images);

// The search's costs (above) of an int8 file against the reference.
double int8_encoder_cost(RuntimeModel& q, const OutputReference& ref);
double int8_decoder_cost(RuntimeModel& q, const OutputReference& ref);

struct RangeSearchOptions {
  // Factors tried on a tensor's range: both ends, the upper end alone and
  // (where the range is negative) the lower end alone.
  std::vector<double> factors = {0.6, 0.75, 0.9, 1.1, 1.25};
  int sweeps = 2;          // passes over the tensors (stops early when one changes nothing)
  bool show_progress = true;
};

struct RangeSearchResult {
  double encoder_before = 0.0, encoder_after = 0.0;  // the encoder's cost (above)
  double decoder_before = 0.0, decoder_after = 0.0;  // the decoder's, pixels in [0, 1]
  std::size_t frames = 0;                            // frames the float32 file encodes
  std::size_t evaluations = 0;
  std::size_t changed = 0;  // range changes kept (a tensor counts once in each sweep that changes it)
};

// Refines `cal` in place (calibrate()'s ranges for this spec) on `images`
// (H x W x C uint8 each); the networks' inputs keep their ranges.
RangeSearchResult search_ranges(const ModelSpec& spec, const std::string& f32_model_bytes,
                                const std::vector<std::vector<std::uint8_t>>& images, Calibration* cal,
                                const RangeSearchOptions& options = {});

}  // namespace rbd::exporter
