// Runs docs/examples/predict_example.cpp on the synthetic int8 model, so the
// documented example is compiled and executed by the test suite.
#include <string>

#include "model_builder.h"
#include "model_fixtures.h"

int predict(const std::uint8_t* model_bytes, std::size_t model_size, const std::uint8_t* frame0,
            const std::uint8_t* frame1, std::size_t image_bytes);

int main() {
  const rbd::exporter::ModelSpec spec = rbd_test::paper_size_spec(1);
  const std::string f32 = rbd::exporter::build_f32_model(spec);
  std::vector<std::vector<std::uint8_t>> frames;
  for (std::uint32_t k = 0; k < 8; ++k) frames.push_back(rbd_test::synthetic_frame(k));
  const rbd_test::AlignedModel model(rbd::exporter::build_int8_model(spec, rbd::exporter::calibrate(f32, frames)));
  return predict(model.data(), model.size, frames[0].data(), frames[1].data(), frames[0].size());
}
