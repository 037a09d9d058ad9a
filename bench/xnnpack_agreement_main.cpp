// xnnpack_agreement (ctest label unit): the shipped prism models' encoder and
// decoder as XNNPACK operator chains (xnnpack_networks.h) agree with the
// flight runtime layer by layer, each layer fed the runtime's own input:
// float32 within 1e-5 of the layer output's largest magnitude, int8 within
// one quantum. Also prints the whole chains and the decoded images' pixels.
//
//   xnnpack_agreement [--time N] [MODEL.rbdm ...]   (default: models/prism.{f32,int8}.rbdm)
//   --time N: also the median time of every layer over N runs, runtime and XNNPACK.
//   --upsample-deconvolution: up-sampling as XNNPACK deconvolutions (default: copies).
// The check runs with both up-samplings.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "runtime_path.h"
#include "xnnpack_networks.h"

int main(int argc, char** argv) {
  const std::string src = RBD_SOURCE_DIR;
  std::vector<std::string> models;
  int time_reps = 0;
  bool deconv = false;
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--time" && i + 1 < argc) {
      time_reps = std::atoi(argv[++i]);
    } else if (std::string(argv[i]) == "--upsample-deconvolution") {
      deconv = true;
    } else {
      models.emplace_back(argv[i]);
    }
  }
  if (models.empty()) models = {src + "/models/prism.f32.rbdm", src + "/models/prism.int8.rbdm"};
  bool all_ok = true;
  try {
    const std::string frame = rbd::bench::read_file(src + "/tests/golden/frames/prism_frame0.rgb");
    const std::string frame1 = rbd::bench::read_file(src + "/tests/golden/frames/prism_frame1.rgb");
    const auto* f0 = reinterpret_cast<const std::uint8_t*>(frame.data());
    const auto* f1 = reinterpret_cast<const std::uint8_t*>(frame1.data());
    for (const std::string& path : models) {
      rbd::bench::RuntimeModel rt(rbd::bench::read_file(path));
      if (!rt.error.empty()) {
        std::fprintf(stderr, "%s: %s\n", path.c_str(), rt.error.c_str());
        return 1;
      }
      if (frame.size() != static_cast<std::size_t>(rt.model.image_height) * rt.model.image_width * rt.model.image_channels) {
        std::fprintf(stderr, "frame size does not match %s\n", path.c_str());
        return 1;
      }
      using rbd::bench::xnn::Upsampling;
      const Upsampling other = deconv ? Upsampling::kCopies : Upsampling::kDeconvolution;
      rbd::bench::xnn::XnnModel xm(rt.model, deconv ? Upsampling::kDeconvolution : Upsampling::kCopies);
      rbd::bench::xnn::XnnModel xm_other(rt.model, other);
      std::string why;
      const auto a = rbd::bench::xnn::check_agreement(rt.predictor, rt.model, xm, f0, &why);
      const auto b = rbd::bench::xnn::check_agreement(rt.predictor, rt.model, xm_other, f0, &why);
      if (a.empty() || b.empty()) {
        std::fprintf(stderr, "%s: %s\n", path.c_str(), why.c_str());
        return 1;
      }
      std::printf("== %s\n%s", path.c_str(), rbd::bench::xnn::format_agreement(a).c_str());
      bool other_ok = true;
      for (const auto& n : a) all_ok = all_ok && n.ok;
      for (const auto& n : b) other_ok = other_ok && n.ok;
      std::printf("  with the up-sampling as %s instead: every layer within tolerance: %s\n",
                  deconv ? "copies" : "deconvolutions", other_ok ? "yes" : "NO");
      all_ok = all_ok && other_ok;
      if (time_reps > 0) {
        const auto t = rbd::bench::xnn::time_layers(rt.predictor, rt.model, xm, f0, time_reps, &why);
        if (t.empty()) {
          std::fprintf(stderr, "%s: %s\n", path.c_str(), why.c_str());
          return 1;
        }
        std::printf("%s", rbd::bench::xnn::format_layer_times(t).c_str());
      }
      // The whole paths: rotation of frame 0 and the decoded image of it.
      rbd::Mat3 Ro{}, Rx{};
      float zo[6], zx[6];
      if (rt.predictor.encode(f0, frame.size(), &Ro, zo) != rbd::Status::kOk || !xm.encode(f0, &Rx, zx)) {
        std::fprintf(stderr, "%s: encode failed\n", path.c_str());
        return 1;
      }
      double dR = 0;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) dR = std::max(dR, static_cast<double>(std::abs(Ro.m[r][c] - Rx.m[r][c])));
      std::printf("  encode(frame 0): max |R_xnnpack - R_runtime| %.3g\n", dR);
      if (rt.model.has_decoder) {
        std::vector<std::uint8_t> io(frame.size()), ix(frame.size());
        if (rt.predictor.decode(Ro, io.data(), io.size()) != rbd::Status::kOk || !xm.decode(Ro, ix.data())) {
          std::fprintf(stderr, "%s: decode failed\n", path.c_str());
          return 1;
        }
        int dmax = 0, ndiff = 0;
        for (std::size_t i = 0; i < io.size(); ++i) {
          const int d = std::abs(static_cast<int>(io[i]) - static_cast<int>(ix[i]));
          dmax = std::max(dmax, d);
          ndiff += d != 0 ? 1 : 0;
        }
        std::printf("  decode(R of frame 0): %d of %zu pixel bytes differ, by at most %d\n", ndiff, io.size(), dmax);
      }
      rbd::EstimatedState so{}, sx{};
      if (rt.predictor.estimate_state(f0, f1, frame.size(), &so) == rbd::Status::kOk && xm.estimate_state(f0, f1, &sx)) {
        std::printf("  estimate_state: omega runtime (%.4f %.4f %.4f), xnnpack (%.4f %.4f %.4f) rad/s\n", so.omega_body.x,
                    so.omega_body.y, so.omega_body.z, sx.omega_body.x, sx.omega_body.y, sx.omega_body.z);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "xnnpack_agreement: %s\n", e.what());
    return 1;
  }
  std::printf("%s\n", all_ok ? "xnnpack_agreement: every layer agrees within tolerance"
                             : "xnnpack_agreement: DISAGREEMENT beyond tolerance");
  return all_ok ? 0 : 1;
}
