// rbd-inspect: verify a model file and describe it.
#include <CLI/CLI.hpp>
#include <Eigen/Eigenvalues>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "model_file.h"
#include "rbd/attitude_tracker.h"
#include "rbd_model_generated.h"

namespace {
namespace schema = rbd::schema;

const char* kind_name(const schema::Layer* l) {
  switch (l->params_type()) {
    case schema::LayerParams::Conv2d: return "conv2d";
    case schema::LayerParams::Dense: return "dense";
    case schema::LayerParams::MaxPool2d: return "maxpool2d";
    case schema::LayerParams::Upsample: return "upsample";
    case schema::LayerParams::Activation: return "activation";
    case schema::LayerParams::ChannelAffine: return "affine";
    default: return "?";
  }
}

std::string details(const schema::Layer* l) {
  char buf[160];
  if (const auto* c = l->params_as_Conv2d()) {
    std::snprintf(buf, sizeof buf, "%ux%u, %u->%u, stride %u, pad %u", c->kernel(), c->kernel(), c->in_channels(),
                  c->out_channels(), c->stride(), c->padding());
  } else if (const auto* d = l->params_as_Dense()) {
    std::snprintf(buf, sizeof buf, "%u->%u", d->in_features(), d->out_features());
  } else if (const auto* p = l->params_as_MaxPool2d()) {
    std::snprintf(buf, sizeof buf, "%ux%u, stride %u", p->size(), p->size(), p->stride());
  } else if (const auto* u = l->params_as_Upsample()) {
    std::snprintf(buf, sizeof buf, "nearest x%u", u->factor());
  } else if (const auto* a = l->params_as_Activation()) {
    std::snprintf(buf, sizeof buf, "%s%s", schema::EnumNameActivationKind(a->kind()), a->table_i8() ? " (256-entry table)" : "");
  } else if (const auto* f = l->params_as_ChannelAffine()) {
    std::snprintf(buf, sizeof buf, "per-channel x*scale+offset, %u channels", f->channels());
  } else {
    buf[0] = 0;
  }
  return buf;
}

std::size_t parameter_bytes(const schema::Layer* l) {
  std::size_t n = 0;
  auto add = [&n](const auto* v, std::size_t element) { n += v ? v->size() * element : 0; };
  if (const auto* c = l->params_as_Conv2d()) {
    add(c->weights_f32(), 4); add(c->bias_f32(), 4); add(c->weights_i8(), 1); add(c->bias_i32(), 4);
    add(c->multiplier(), 4); add(c->shift(), 1);
  } else if (const auto* d = l->params_as_Dense()) {
    add(d->weights_f32(), 4); add(d->bias_f32(), 4); add(d->weights_i8(), 1); add(d->bias_i32(), 4);
    add(d->multiplier(), 4); add(d->shift(), 1); add(d->dequantize_scale(), 4);
  } else if (const auto* a = l->params_as_Activation()) {
    add(a->table_i8(), 1);
  } else if (const auto* f = l->params_as_ChannelAffine()) {
    add(f->scale_f32(), 4); add(f->offset_f32(), 4); add(f->weights_i8(), 1); add(f->bias_i32(), 4);
    add(f->multiplier(), 4); add(f->shift(), 1);
  }
  return n;
}

void print_network(const char* title, const schema::Network* net, const rbd::NetworkPlan& plan, bool int8) {
  const schema::Shape* in = net->input_shape();
  std::printf("\n%s: input %ux%ux%u", title, in->channels(), in->height(), in->width());
  if (int8) {
    std::printf(" (scale %.6g, zero point %d)", static_cast<double>(net->input_quant()->scale()), net->input_quant()->zero_point());
  }
  std::printf(", %u layers, %u parameters, %llu MACs\n", plan.layer_count, plan.parameters,
              static_cast<unsigned long long>(plan.macs));
  std::printf("  %-3s %-16s %-10s %-34s %-12s %9s%s\n", "#", "name", "type", "details", "output", "bytes",
              int8 ? "  output quant (scale, zp)" : "");
  for (flatbuffers::uoffset_t i = 0; i < net->layers()->size(); ++i) {
    const schema::Layer* l = net->layers()->Get(i);
    const schema::Shape* s = l->output_shape();
    char shape[40];
    std::snprintf(shape, sizeof shape, "%ux%ux%u", s->channels(), s->height(), s->width());
    std::printf("  %-3u %-16s %-10s %-34s %-12s %9zu", i, l->name() ? l->name()->c_str() : "", kind_name(l),
                details(l).c_str(), shape, parameter_bytes(l));
    if (int8 && l->output_quant() != nullptr) {
      std::printf("  %.6g, %d", static_cast<double>(l->output_quant()->scale()), l->output_quant()->zero_point());
    } else if (int8) {
      std::printf("  float32 output (dequantised accumulators)");
    }
    std::printf("\n");
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Verify a model file (.rbdm) with the flight runtime's checks and describe it:\n"
               "layers, parameters, bytes, quantisation, arena bytes, J and its principal moments.\n"
               "Exit status 0 for a valid model, 1 (with the reason) for an invalid one, 2 for usage errors."};
  std::string path;
  bool json = false;
  app.add_option("model", path, "model file")->required();
  app.add_flag("--json", json, "print a JSON summary instead of the tables");
  CLI11_PARSE(app, argc, argv);
  try {
    const rbd::tools::ModelFile f(path);
    if (f.status != rbd::Status::kOk) {
      std::fprintf(stderr, "rbd-inspect: %s: invalid model: %s\n", path.c_str(), f.describe_failure().c_str());
      return 1;
    }
    const rbd::Model& m = f.model;
    const auto* root = schema::GetModel(f.bytes());
    const bool int8 = m.number_type == rbd::NumberType::kInt8;
    Eigen::Matrix3d J;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) J(r, c) = static_cast<double>(m.inertia.J.m[r][c]);
    const Eigen::Vector3d moments = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(J).eigenvalues();
    const schema::Provenance* p = root->provenance();
    auto str = [](const flatbuffers::String* s) { return s ? s->str() : std::string(); };
    if (json) {
      nlohmann::json j;
      j["file"] = path;
      j["valid"] = true;
      j["bytes"] = f.size;
      j["format_version"] = root->format_version();
      j["number_type"] = int8 ? "int8" : "float32";
      j["image"] = {m.image_height, m.image_width, m.image_channels};
      j["has_decoder"] = m.has_decoder;
      j["arena_bytes"] = rbd::required_arena_bytes(m);
      j["encoder"] = {{"layers", m.encoder.layer_count}, {"parameters", m.encoder.parameters}, {"macs", m.encoder.macs}};
      if (m.has_decoder) {
        j["decoder"] = {{"layers", m.decoder.layer_count}, {"parameters", m.decoder.parameters}, {"macs", m.decoder.macs}};
      }
      j["principal_moments_normalised"] = {moments[0] / moments[2], moments[1] / moments[2], 1.0};
      j["dt"] = m.integrator.dt;
      j["substeps"] = m.integrator.substeps;
      if (const auto* n = root->attitude_noise()) {
        j["attitude_noise"] = {{"measurement_sigma_rad", n->measurement_sigma()}, {"residuals", n->residuals()},
                               {"window", n->window()}, {"observed", n->observed()}};
      }
      if (p) {
        j["provenance"] = {{"body", str(p->body())}, {"dataset", str(p->dataset())}, {"dataset_hash", str(p->dataset_hash())},
                           {"run", str(p->run())}, {"checkpoint", str(p->checkpoint())},
                           {"exporter_version", str(p->exporter_version())}, {"created_utc", str(p->created_utc())}};
      }
      std::printf("%s\n", j.dump(2).c_str());
      return 0;
    }
    std::printf("%s: valid rbd model, format version %u, %s, %zu bytes\n", path.c_str(), root->format_version(),
                int8 ? "int8 (per-channel weights, per-tensor activations)" : "float32", f.size);
    if (p) {
      std::printf("provenance: body %s, dataset %s (hash %s), run %s, checkpoint %s, %s, %s\n", str(p->body()).c_str(),
                  str(p->dataset()).c_str(), str(p->dataset_hash()).c_str(), str(p->run()).c_str(),
                  str(p->checkpoint()).c_str(), str(p->exporter_version()).c_str(), str(p->created_utc()).c_str());
      if (p->notes() && p->notes()->size() > 0) {
        std::printf("notes: %s\n", p->notes()->c_str());
      }
    }
    std::printf("image: %u x %u x %u uint8, network input = pixel * %.9g + %g\n", m.image_height, m.image_width,
                m.image_channels, static_cast<double>(root->image()->pixel_scale()),
                static_cast<double>(root->image()->pixel_offset()));
    print_network("encoder", root->encoder(), m.encoder, int8);
    if (m.has_decoder) {
      print_network("decoder", root->decoder(), m.decoder, int8);
    } else {
      std::printf("\ndecoder: none\n");
    }
    std::printf("\ndynamics: dt %.9g s, %u RK4 sub-step(s) per frame\n", static_cast<double>(m.integrator.dt),
                m.integrator.substeps);
    for (int r = 0; r < 3; ++r) {
      std::printf("  %s [% .6f % .6f % .6f]   %s [% .6f % .6f % .6f]\n", r == 0 ? "J =" : "   ",
                  static_cast<double>(m.inertia.J.m[r][0]), static_cast<double>(m.inertia.J.m[r][1]),
                  static_cast<double>(m.inertia.J.m[r][2]), r == 0 ? "J^-1 =" : "      ",
                  static_cast<double>(m.inertia.J_inv.m[r][0]), static_cast<double>(m.inertia.J_inv.m[r][1]),
                  static_cast<double>(m.inertia.J_inv.m[r][2]));
    }
    std::printf("  principal moments %.6g %.6g %.6g, normalised %.4f %.4f 1\n", moments[0], moments[1], moments[2],
                moments[0] / moments[2], moments[1] / moments[2]);
    if (const auto* n = root->attitude_noise()) {
      std::printf("\nattitude noise (the filter's measurement): sigma %.3f deg per axis, chosen on %u encoded frames "
                  "(sequences of %u, the filter seeing %u)\n",
                  static_cast<double>(n->measurement_sigma()) * 57.29577951308232, n->residuals(), n->window(),
                  n->observed());
    } else {
      std::printf("\nattitude noise: none in the file (the filter's default, %.1f deg)\n",
                  static_cast<double>(rbd::default_tracker_config().noise.measurement_sigma) * 57.29577951308232);
    }
    std::printf("\narena: %zu bytes (rbd::required_arena_bytes)\n", rbd::required_arena_bytes(m));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-inspect: %s\n", e.what());
    return 1;
  }
}
