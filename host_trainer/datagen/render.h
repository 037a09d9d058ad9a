// A deterministic triangle rasteriser for the datasets.
//
// Camera: pinhole at (0, 0, distance) in the inertial frame, looking at the
// origin along -z, image x to the right = inertial +x, image rows downwards
// = inertial -y. The distance is chosen per body from its bounding sphere so
// the whole body is in view at every orientation. Lighting: one fixed
// directional light plus ambient (Lambert, flat per triangle), black
// background. Each frame is rasterised at `supersample` x the output size
// (pixel centres, depth buffer on 1/z), then area-averaged down with OpenCV
// (INTER_AREA on uint8 with an integer factor: exact integer arithmetic).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "mesh.h"

namespace rbd::datagen {

struct CameraConfig {
  double half_fov_rad;     // half of the (square) field of view
  double distance;         // camera centre to the body's centre of mass
  Eigen::Vector3d light_dir_inertial;  // unit vector from the surface towards the light
  double ambient;
  double diffuse;
};

// The camera used for a body with this bounding radius: half field of view
// 15 deg, distance = 1.08 r / sin(15 deg) (the bounding sphere fills 93% of
// the image), light from the upper left in front (-0.4, 0.5, 1)/|.|,
// ambient 0.3, diffuse 0.7.
CameraConfig default_camera(double bounding_radius);

// Readable description for meta.json.
std::string describe(const CameraConfig& camera);

class Renderer {
 public:
  // image_size: output H = W; supersample >= 1.
  Renderer(const Mesh& mesh, const CameraConfig& camera, int image_size, int supersample);

  // Renders the body at attitude inertial_q_body into `rgb` (H*W*3 bytes,
  // row-major, RGB order).
  void render(const Eigen::Quaterniond& inertial_q_body, std::uint8_t* rgb);

  // When set, every triangle is drawn in this colour (shape-only renders,
  // used by tests for the symmetries of the box).
  void set_uniform_colour(const Colour* colour) { uniform_colour_ = colour; }

  int image_size() const { return size_; }

 private:
  const Mesh& mesh_;
  CameraConfig camera_;
  int size_;
  int supersample_;
  double focal_px_;  // in supersampled pixels
  const Colour* uniform_colour_ = nullptr;
  std::vector<double> inv_depth_;      // supersampled 1/z buffer
  std::vector<std::uint8_t> big_rgb_;  // supersampled image
};

}  // namespace rbd::datagen
