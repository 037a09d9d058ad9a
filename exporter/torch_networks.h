// The trainer's so3 networks (host_trainer/trainer/models.cpp) as runtime
// layers: reads the parameters and BatchNorm statistics of a LibTorch
// SequenceModel and folds each BatchNorm into the next linear layer where
// that is exact, keeping it as a channel affine where it is not.
#pragma once

#include <torch/torch.h>

#include "model_builder.h"
#include "models.h"

namespace rbd::exporter {

// Throws std::runtime_error if a tensor the architecture needs is missing.
FloatNetwork torch_encoder_network(trainer::SequenceModel& model);
FloatNetwork torch_decoder_network(trainer::SequenceModel& model);

}  // namespace rbd::exporter
