// Writes the seeds of fuzz_model_load and fuzz_model_run into a directory:
//   - the tiny valid models of tiny_models.h, both geometries, float32 and
//     int8, with and without a decoder (small.*.rbdm, mini.*.rbdm), and the
//     small geometry with a wider encoder (small.wide.*.rbdm);
//   - defect seeds (defect.*.rbdm): a tiny model with one thing wrong, each
//     rejected by a different check of the verifier: every parameter vector
//     left out or one element short, and one field changed in place (a
//     kernel, stride, factor, shape, quantisation, float, J, dt, ...).
// Mutations of valid models rarely reach the deeper checks, whose inputs
// must be consistent everywhere else; the defect seeds start there.
//
//   make_seed_models OUT_DIR
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "rbd/model.h"
#include "tiny_models.h"

namespace {

namespace fbs = rbd::schema;
using rbd_fuzz::Geometry;
using rbd_fuzz::Variant;

// load_model on a 4-byte aligned copy.
rbd::Status verify(const std::vector<std::uint8_t>& bytes, rbd::ModelCheck* why) {
  std::vector<std::uint32_t> aligned((bytes.size() + 3u) / 4u);
  std::memcpy(aligned.data(), bytes.data(), bytes.size());
  rbd::Model model;
  return rbd::load_model(reinterpret_cast<const std::uint8_t*>(aligned.data()), bytes.size(), &model, why);
}

bool write_file(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  const bool written = f != nullptr && std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  if (f == nullptr || std::fclose(f) != 0 || !written) {
    std::fprintf(stderr, "cannot write %s\n", path.c_str());
    return false;
  }
  return true;
}

// --- Changes in place: each returns false where the model has nothing to change.

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// The first layer of a kind in the encoder, then the decoder.
fbs::Layer* find_layer(fbs::Model* m, fbs::LayerParams kind) {
  for (fbs::Network* net : {m->mutable_encoder(), m->mutable_decoder()}) {
    if (net == nullptr) continue;
    auto* layers = net->mutable_layers();
    for (flatbuffers::uoffset_t i = 0; i < layers->size(); ++i) {
      if (layers->GetMutableObject(i)->params_type() == kind) return layers->GetMutableObject(i);
    }
  }
  return nullptr;
}

template <typename P>
P* find(fbs::Model* m, fbs::LayerParams kind) {
  fbs::Layer* layer = find_layer(m, kind);
  return layer == nullptr ? nullptr : static_cast<P*>(layer->mutable_params());
}

template <typename V, typename T>
bool set0(V* v, T value) {
  if (v == nullptr || v->size() == 0u) return false;
  v->Mutate(0, value);
  return true;
}

using Change = std::function<bool(fbs::Model*)>;
struct Defect {
  const char* name;
  Change change;
};

#define RBD_LAYER(P, KIND, BODY) \
  [](fbs::Model* m) { auto* p = find<fbs::P>(m, fbs::LayerParams::KIND); return p != nullptr && (BODY); }
#define RBD_OUTPUT(KIND, BODY) \
  [](fbs::Model* m) { fbs::Layer* l = find_layer(m, fbs::LayerParams::KIND); return l != nullptr && (BODY); }

std::vector<Defect> defects() {
  using I32 = std::numeric_limits<std::int32_t>;
  return {
      {"format_version", [](fbs::Model* m) { return m->mutate_format_version(2); }},
      {"number_type", [](fbs::Model* m) { return m->mutate_number_type(static_cast<fbs::NumberType>(2)); }},
      {"image_height_0", [](fbs::Model* m) { return m->mutable_image()->mutate_height(0); }},
      {"image_width_1025", [](fbs::Model* m) { return m->mutable_image()->mutate_width(1025); }},
      {"image_width_5", [](fbs::Model* m) { return m->mutable_image()->mutate_width(5); }},
      {"image_height_5", [](fbs::Model* m) { return m->mutable_image()->mutate_height(5); }},
      {"image_channels_5", [](fbs::Model* m) { return m->mutable_image()->mutate_channels(5); }},
      {"pixel_scale_nan", [](fbs::Model* m) { return m->mutable_image()->mutate_pixel_scale(kNaN); }},
      {"pixel_offset_nan", [](fbs::Model* m) { return m->mutable_image()->mutate_pixel_offset(kNaN); }},
      {"pixel_offset_half", [](fbs::Model* m) { return m->mutable_image()->mutate_pixel_offset(0.5f); }},
      {"input_shape_width_1025",
       [](fbs::Model* m) { m->mutable_encoder()->mutable_input_shape()->mutate_width(1025); return true; }},
      {"input_shape_channels_2",
       [](fbs::Model* m) { m->mutable_encoder()->mutable_input_shape()->mutate_channels(2); return true; }},
      {"input_quant_scale_nan",
       [](fbs::Model* m) { auto* q = m->mutable_encoder()->mutable_input_quant(); return q && (q->mutate_scale(kNaN), true); }},
      {"input_quant_scale_1_256",
       [](fbs::Model* m) { auto* q = m->mutable_encoder()->mutable_input_quant(); return q && (q->mutate_scale(1.0f / 256.0f), true); }},
      {"input_quant_zero_point_minus_127",
       [](fbs::Model* m) { auto* q = m->mutable_encoder()->mutable_input_quant(); return q && (q->mutate_zero_point(-127), true); }},
      {"input_quant_zero_point_minus_129",
       [](fbs::Model* m) { auto* q = m->mutable_encoder()->mutable_input_quant(); return q && (q->mutate_zero_point(-129), true); }},
      {"output_width_1025", RBD_OUTPUT(Conv2d, (l->mutable_output_shape()->mutate_width(1025), true))},
      {"output_height_1025", RBD_OUTPUT(Conv2d, (l->mutable_output_shape()->mutate_height(1025), true))},
      {"output_channels_0", RBD_OUTPUT(Conv2d, (l->mutable_output_shape()->mutate_channels(0), true))},
      {"output_quant_scale_nan", RBD_OUTPUT(Conv2d, l->mutable_output_quant() && (l->mutable_output_quant()->mutate_scale(kNaN), true))},
      {"output_quant_scale_0", RBD_OUTPUT(Conv2d, l->mutable_output_quant() && (l->mutable_output_quant()->mutate_scale(0.0f), true))},
      {"output_quant_zero_point_128", RBD_OUTPUT(Conv2d, l->mutable_output_quant() && (l->mutable_output_quant()->mutate_zero_point(128), true))},
      {"output_quant_zero_point_minus_129", RBD_OUTPUT(Conv2d, l->mutable_output_quant() && (l->mutable_output_quant()->mutate_zero_point(-129), true))},
      {"conv_in_channels", RBD_LAYER(Conv2d, Conv2d, p->mutate_in_channels(p->in_channels() + 1u))},
      {"conv_kernel_0", RBD_LAYER(Conv2d, Conv2d, p->mutate_kernel(0))},
      {"conv_kernel_12", RBD_LAYER(Conv2d, Conv2d, p->mutate_kernel(12))},
      {"conv_kernel_11", RBD_LAYER(Conv2d, Conv2d, p->mutate_kernel(11))},
      {"conv_kernel_5", RBD_LAYER(Conv2d, Conv2d, p->mutate_kernel(5))},
      {"conv_stride_0", RBD_LAYER(Conv2d, Conv2d, p->mutate_stride(0))},
      {"conv_stride_2", RBD_LAYER(Conv2d, Conv2d, p->mutate_stride(2))},
      {"conv_padding_3", RBD_LAYER(Conv2d, Conv2d, p->mutate_padding(3))},
      {"conv_weight_nan", RBD_LAYER(Conv2d, Conv2d, set0(p->mutable_weights_f32(), kNaN))},
      {"conv_bias_nan", RBD_LAYER(Conv2d, Conv2d, set0(p->mutable_bias_f32(), kNaN))},
      {"conv_weight_minus_128", RBD_LAYER(Conv2d, Conv2d, set0(p->mutable_weights_i8(), std::int8_t{-128}))},
      {"conv_bias_int32_max", RBD_LAYER(Conv2d, Conv2d, set0(p->mutable_bias_i32(), I32::max()))},
      {"conv_bias_int32_min", RBD_LAYER(Conv2d, Conv2d, set0(p->mutable_bias_i32(), I32::min() + 1))},
      {"conv_multiplier_low", RBD_LAYER(Conv2d, Conv2d, set0(p->mutable_multiplier(), (1 << 30) - 1))},
      {"conv_shift_0", RBD_LAYER(Conv2d, Conv2d, set0(p->mutable_shift(), std::uint8_t{0}))},
      {"conv_shift_63", RBD_LAYER(Conv2d, Conv2d, set0(p->mutable_shift(), std::uint8_t{63}))},
      {"dense_in_features", RBD_LAYER(Dense, Dense, p->mutate_in_features(p->in_features() + 1u))},
      {"dense_out_features", RBD_LAYER(Dense, Dense, p->mutate_out_features(p->out_features() + 1u))},
      {"dense_weight_nan", RBD_LAYER(Dense, Dense, set0(p->mutable_weights_f32(), kNaN))},
      {"dense_bias_inf", RBD_LAYER(Dense, Dense, set0(p->mutable_bias_f32(), std::numeric_limits<float>::infinity()))},
      {"dense_weight_minus_128", RBD_LAYER(Dense, Dense, set0(p->mutable_weights_i8(), std::int8_t{-128}))},
      {"dense_bias_int32_min", RBD_LAYER(Dense, Dense, set0(p->mutable_bias_i32(), I32::min() + 1))},
      {"dense_dequantize_scale_nan", RBD_LAYER(Dense, Dense, set0(p->mutable_dequantize_scale(), kNaN))},
      {"pool_size_0", RBD_LAYER(MaxPool2d, MaxPool2d, p->mutate_size(0))},
      {"pool_size_12", RBD_LAYER(MaxPool2d, MaxPool2d, p->mutate_size(12))},
      {"pool_size_9", RBD_LAYER(MaxPool2d, MaxPool2d, p->mutate_size(9))},
      {"pool_size_3", RBD_LAYER(MaxPool2d, MaxPool2d, p->mutate_size(3))},
      {"pool_stride_0", RBD_LAYER(MaxPool2d, MaxPool2d, p->mutate_stride(0))},
      {"pool_channels", RBD_OUTPUT(MaxPool2d, (l->mutable_output_shape()->mutate_channels(l->output_shape()->channels() + 1u), true))},
      {"pool_quant_scale", RBD_OUTPUT(MaxPool2d, l->mutable_output_quant() && (l->mutable_output_quant()->mutate_scale(0.5f), true))},
      {"pool_quant_zero_point", RBD_OUTPUT(MaxPool2d, l->mutable_output_quant() && (l->mutable_output_quant()->mutate_zero_point(3), true))},
      {"upsample_factor_0", RBD_LAYER(Upsample, Upsample, p->mutate_factor(0))},
      {"upsample_factor_9", RBD_LAYER(Upsample, Upsample, p->mutate_factor(9))},
      {"upsample_factor_3", RBD_LAYER(Upsample, Upsample, p->mutate_factor(3))},
      {"upsample_channels", RBD_OUTPUT(Upsample, (l->mutable_output_shape()->mutate_channels(l->output_shape()->channels() + 1u), true))},
      {"upsample_width", RBD_OUTPUT(Upsample, (l->mutable_output_shape()->mutate_width(l->output_shape()->width() + 1u), true))},
      {"upsample_quant_scale", RBD_OUTPUT(Upsample, l->mutable_output_quant() && (l->mutable_output_quant()->mutate_scale(0.5f), true))},
      {"upsample_quant_zero_point", RBD_OUTPUT(Upsample, l->mutable_output_quant() && (l->mutable_output_quant()->mutate_zero_point(3), true))},
      {"activation_kind_4", RBD_LAYER(Activation, Activation, p->mutate_kind(static_cast<fbs::ActivationKind>(4)))},
      {"activation_alpha_nan", RBD_LAYER(Activation, Activation, p->mutate_alpha(kNaN))},
      {"activation_width", RBD_OUTPUT(Activation, (l->mutable_output_shape()->mutate_width(l->output_shape()->width() + 1u), true))},
      {"activation_height", RBD_OUTPUT(Activation, (l->mutable_output_shape()->mutate_height(l->output_shape()->height() + 1u), true))},
      {"affine_channels", RBD_LAYER(ChannelAffine, ChannelAffine, p->mutate_channels(p->channels() + 1u))},
      {"affine_width", RBD_OUTPUT(ChannelAffine, (l->mutable_output_shape()->mutate_width(l->output_shape()->width() + 1u), true))},
      {"affine_scale_nan", RBD_LAYER(ChannelAffine, ChannelAffine, set0(p->mutable_scale_f32(), kNaN))},
      {"affine_offset_nan", RBD_LAYER(ChannelAffine, ChannelAffine, set0(p->mutable_offset_f32(), kNaN))},
      {"affine_weight_minus_128", RBD_LAYER(ChannelAffine, ChannelAffine, set0(p->mutable_weights_i8(), std::int8_t{-128}))},
      {"J_nan", [](fbs::Model* m) { return set0(m->mutable_dynamics()->mutable_inertia(), kNaN); }},
      {"J_negative", [](fbs::Model* m) { return set0(m->mutable_dynamics()->mutable_inertia(), -1.0f); }},
      {"J_inv_mismatch", [](fbs::Model* m) { return set0(m->mutable_dynamics()->mutable_inertia_inv(), 2.0f); }},
      {"J_inv_asymmetric",
       [](fbs::Model* m) { m->mutable_dynamics()->mutable_inertia_inv()->Mutate(1, 1e-9f); return true; }},
      {"dt_nan", [](fbs::Model* m) { return m->mutable_dynamics()->mutate_dt(kNaN); }},
      {"dt_0", [](fbs::Model* m) { return m->mutable_dynamics()->mutate_dt(0.0f); }},
      {"dt_negative", [](fbs::Model* m) { return m->mutable_dynamics()->mutate_dt(-0.05f); }},
      {"substeps_0", [](fbs::Model* m) { return m->mutable_dynamics()->mutate_substeps(0); }},
      {"substeps_1025", [](fbs::Model* m) { return m->mutable_dynamics()->mutate_substeps(1025); }},
  };
}

struct Base {
  const char* name;
  Geometry geometry;
  bool int8;
};
constexpr Base kDefectBases[] = {{"small.int8", Geometry::kSmall, true},
                                 {"small.f32", Geometry::kSmall, false},
                                 {"mini.int8", Geometry::kMini, true}};

// Writes a defect seed if the verifier rejects it (a change that happens
// to leave the model valid is not a defect seed).
bool write_defect(const std::string& dir, const std::string& name, const std::vector<std::uint8_t>& bytes, int* count) {
  rbd::ModelCheck why{};
  if (verify(bytes, &why) == rbd::Status::kOk) {
    return true;
  }
  ++*count;
  return write_file(dir + "/defect." + name + ".rbdm", bytes);
}

bool write_defects(const std::string& dir) {
  int count = 0;
  for (const Base& base : kDefectBases) {
    int vectors = 0;
    const std::vector<std::uint8_t> valid = rbd_fuzz::make_tiny_model(base.geometry, base.int8, true, {}, &vectors);
    for (int k = 0; k < vectors; ++k) {
      for (const bool omit : {true, false}) {
        Variant v;
        v.vector = k;
        v.omit = omit;
        const std::string name = std::string(base.name) + (omit ? ".no_vector_" : ".short_vector_") + std::to_string(k);
        if (!write_defect(dir, name, rbd_fuzz::make_tiny_model(base.geometry, base.int8, true, v), &count)) return false;
      }
    }
    Variant misplaced;
    misplaced.decoder_float_output = true;
    Variant empty;
    empty.empty_decoder = true;
    Variant too_many;
    too_many.extra_layers = 60;  // 5 + 60 layers
    if (!write_defect(dir, std::string(base.name) + ".decoder_float_output",
                      rbd_fuzz::make_tiny_model(base.geometry, base.int8, true, misplaced), &count) ||
        !write_defect(dir, std::string(base.name) + ".empty_decoder",
                      rbd_fuzz::make_tiny_model(base.geometry, base.int8, true, empty), &count) ||
        (base.geometry == Geometry::kSmall &&
         !write_defect(dir, std::string(base.name) + ".65_layers",
                       rbd_fuzz::make_tiny_model(base.geometry, base.int8, true, too_many), &count))) {
      return false;
    }
    for (const Defect& d : defects()) {
      std::vector<std::uint8_t> bytes = valid;
      if (d.change(fbs::GetMutableModel(bytes.data())) &&
          !write_defect(dir, std::string(base.name) + "." + d.name, bytes, &count)) {
        return false;
      }
    }
  }
  std::printf("make_seed_models: %d defect seeds\n", count);
  return count > 0;
}

bool write_valid_file(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  rbd::ModelCheck why{};
  if (verify(bytes, &why) != rbd::Status::kOk) {
    std::fprintf(stderr, "seed model %s does not verify: network %d layer %d: %s\n", path.c_str(), why.network,
                 why.layer, why.reason);
    return false;
  }
  return write_file(path, bytes);
}

bool write_valid(const std::string& dir) {
  Variant wide;
  wide.wide_encoder = true;
  for (const bool int8 : {false, true}) {
    if (!write_valid_file(dir + (int8 ? "/small.wide.int8.rbdm" : "/small.wide.f32.rbdm"),
                          rbd_fuzz::make_tiny_model(Geometry::kSmall, int8, true, wide))) {
      return false;
    }
  }
  for (const Geometry g : {Geometry::kSmall, Geometry::kMini}) {
    for (int int8 = 0; int8 < 2; ++int8) {
      for (int dec = 0; dec < 2; ++dec) {
        const std::string path = dir + (g == Geometry::kSmall ? "/small." : "/mini.") + (int8 ? "int8" : "f32") +
                                 (dec ? "" : ".nodecoder") + ".rbdm";
        if (!write_valid_file(path, rbd_fuzz::make_tiny_model(g, int8 != 0, dec != 0))) return false;
      }
    }
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  return write_valid(argv[1]) && write_defects(argv[1]) ? 0 : 1;
}
