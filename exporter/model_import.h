// The way back from a float32 model file to the trainer: a file's networks
// and J loaded into a LibTorch so3 model (rbd-import), so that a shipped
// model whose run directory is gone can be evaluated by rbd-eval, given to
// rbd-baseline as the encoder the baselines learn on, or trained further
// with rbd-train --init-from.
//
// The file holds each BatchNorm folded into the layer after it (or, where
// that is not exact, as a channel affine: torch_networks.h), so the import
// puts the folded weights into that layer and makes the BatchNorm the
// identity in eval mode (weight 1, bias 0, running mean 0, running variance
// 1 - eps), or the affine's scale and offset. In eval mode the model then
// computes the file's function up to float rounding; the batch statistics
// of a training-mode pass are not the file's. Host code: exceptions.
#pragma once

#include <cstdint>

#include "model_builder.h"
#include "models.h"

namespace rbd::exporter {

// The trainer's encoder width (models.h, EncoderImpl) of the spec's encoder:
// its first convolution has 16 x width output channels. Throws unless the
// spec is one of the trainer's so3 encoders.
std::int64_t trainer_encoder_width(const ModelSpec& spec);

// Copies the spec's encoder, decoder and J into `model` (an so3 model of
// trainer_encoder_width(spec)). Throws std::runtime_error where a layer of
// the file has no tensor of the same name and size in the model, where a
// linear layer of the model is not in the file, or without a decoder.
void load_spec_into(const ModelSpec& spec, trainer::SequenceModel& model);

}  // namespace rbd::exporter
