// Reads a float32 .rbdm file back into the ModelSpec that build_f32_model
// writes it from, so that a float file can be calibrated and quantised
// again without the training checkpoint it came from (rbd-requantize).
// Host code: exceptions on errors.
#pragma once

#include <string>

#include "model_builder.h"

namespace rbd::exporter {

// The file must verify in the flight runtime and be float32. The spec's
// networks, J, dt, sub-steps, image size and provenance are the file's; its
// J^-1 is kept bit for bit (ModelSpec::stored_J_inv), so that a model built
// from the spec integrates exactly as the file does.
ModelSpec spec_from_f32_model(const std::string& f32_model_bytes);

}  // namespace rbd::exporter
