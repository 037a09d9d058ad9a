// Writes the synthetic test models (paper-size architecture, pseudo-random
// weights) and two synthetic frames for the tool tests:
//   make_test_models DIR  ->  DIR/test.f32.rbdm, DIR/test.int8.rbdm, DIR/frame{0,1}.png and .rgb (raw)
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "model_builder.h"
#include "model_fixtures.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_test_models DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  const rbd::exporter::ModelSpec spec = rbd_test::paper_size_spec(1);
  const std::string f32 = rbd::exporter::build_f32_model(spec);
  std::vector<std::vector<std::uint8_t>> frames;
  for (std::uint32_t k = 0; k < 16; ++k) frames.push_back(rbd_test::synthetic_frame(k));
  const std::string i8 = rbd::exporter::build_int8_model(spec, rbd::exporter::calibrate(f32, frames));
  std::ofstream(dir + "/test.f32.rbdm", std::ios::binary) << f32;
  std::ofstream(dir + "/test.int8.rbdm", std::ios::binary) << i8;
  for (int k = 0; k < 2; ++k) {
    std::vector<std::uint8_t> img = rbd_test::synthetic_frame(static_cast<std::uint32_t>(k));
    cv::Mat rgb(28, 28, CV_8UC3, img.data()), bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    cv::imwrite(dir + "/frame" + std::to_string(k) + ".png", bgr);
    std::ofstream(dir + "/frame" + std::to_string(k) + ".rgb", std::ios::binary)
        .write(reinterpret_cast<const char*>(img.data()), static_cast<std::streamsize>(img.size()));
  }
  std::printf("wrote %s/test.{f32,int8}.rbdm (%zu, %zu bytes) and frame{0,1}.{png,rgb}\n", dir.c_str(), f32.size(), i8.size());
  return 0;
}
