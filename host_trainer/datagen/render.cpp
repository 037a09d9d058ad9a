#include "render.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

namespace rbd::datagen {

CameraConfig default_camera(double bounding_radius) {
  const double half_fov = 15.0 * M_PI / 180.0;
  return {half_fov, 1.08 * bounding_radius / std::sin(half_fov), Eigen::Vector3d(-0.4, 0.5, 1.0).normalized(), 0.3,
          0.7};
}

std::string describe(const CameraConfig& c) {
  std::ostringstream s;
  s.precision(6);
  s << "pinhole at (0, 0, " << c.distance << ") looking at the origin along -z, image x = inertial +x, image down = "
    << "inertial -y, half field of view " << c.half_fov_rad * 180.0 / M_PI << " deg; directional light towards ("
    << c.light_dir_inertial.x() << ", " << c.light_dir_inertial.y() << ", " << c.light_dir_inertial.z()
    << "), ambient " << c.ambient << ", diffuse " << c.diffuse << " (Lambert, flat), black background";
  return s.str();
}

Renderer::Renderer(const Mesh& mesh, const CameraConfig& camera, int image_size, int supersample)
    : mesh_(mesh), camera_(camera), size_(image_size), supersample_(supersample) {
  if (image_size < 4 || image_size > 4096 || supersample < 1 || supersample > 16) {
    throw std::invalid_argument("Renderer: image size must be in [4, 4096] and supersample in [1, 16]");
  }
  const int big = size_ * supersample_;
  focal_px_ = 0.5 * big / std::tan(camera_.half_fov_rad);
  inv_depth_.assign(static_cast<std::size_t>(big) * static_cast<std::size_t>(big), 0.0);
  big_rgb_.assign(static_cast<std::size_t>(big) * static_cast<std::size_t>(big) * 3u, 0u);
}

void Renderer::render(const Eigen::Quaterniond& inertial_q_body, std::uint8_t* rgb) {
  const int big = size_ * supersample_;
  std::fill(inv_depth_.begin(), inv_depth_.end(), 0.0);
  std::fill(big_rgb_.begin(), big_rgb_.end(), 0u);
  const Eigen::Matrix3d R = inertial_q_body.normalized().toRotationMatrix();
  const Eigen::Vector3d eye(0.0, 0.0, camera_.distance);
  const double half = 0.5 * big;

  for (const Triangle& tri : mesh_.triangles) {
    const Eigen::Vector3d n = R * tri.normal_body;
    const Eigen::Vector3d p0 = R * tri.vertex_body[0];
    // Back faces (normal pointing away from the eye) of these closed meshes are hidden.
    if (n.dot(eye - p0) <= 0.0) {
      continue;
    }
    // Screen positions (x right, y down) and inverse depth of the vertices.
    double sx[3];
    double sy[3];
    double iz[3];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d p = R * tri.vertex_body[static_cast<std::size_t>(k)];
      const double z = camera_.distance - p.z();  // depth along the view axis, > 0
      iz[k] = 1.0 / z;
      sx[k] = half + focal_px_ * p.x() * iz[k];
      sy[k] = half - focal_px_ * p.y() * iz[k];
    }
    const double area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0]);
    if (area == 0.0) {
      continue;
    }
    const Colour& base = uniform_colour_ != nullptr ? *uniform_colour_ : tri.colour;
    const double shade = camera_.ambient + camera_.diffuse * std::max(0.0, n.dot(camera_.light_dir_inertial));
    std::uint8_t c8[3];
    for (int ch = 0; ch < 3; ++ch) {
      const double v = std::min(1.0, std::max(0.0, base[ch] * shade));
      c8[ch] = static_cast<std::uint8_t>(std::lround(255.0 * v));
    }
    const int x_min = std::max(0, static_cast<int>(std::floor(std::min({sx[0], sx[1], sx[2]}))));
    const int x_max = std::min(big - 1, static_cast<int>(std::ceil(std::max({sx[0], sx[1], sx[2]}))));
    const int y_min = std::max(0, static_cast<int>(std::floor(std::min({sy[0], sy[1], sy[2]}))));
    const int y_max = std::min(big - 1, static_cast<int>(std::ceil(std::max({sy[0], sy[1], sy[2]}))));
    const double inv_area = 1.0 / area;
    for (int y = y_min; y <= y_max; ++y) {
      const double py = y + 0.5;
      for (int x = x_min; x <= x_max; ++x) {
        const double px = x + 0.5;
        // Barycentric weights from edge functions (sign follows the area).
        const double w0 = ((sx[2] - sx[1]) * (py - sy[1]) - (sy[2] - sy[1]) * (px - sx[1])) * inv_area;
        const double w1 = ((sx[0] - sx[2]) * (py - sy[2]) - (sy[0] - sy[2]) * (px - sx[2])) * inv_area;
        const double w2 = 1.0 - w0 - w1;
        if (w0 < 0.0 || w1 < 0.0 || w2 < 0.0) {
          continue;
        }
        // 1/z is affine in screen space: interpolate it directly.
        const double inv_z = w0 * iz[0] + w1 * iz[1] + w2 * iz[2];
        const std::size_t idx = static_cast<std::size_t>(y) * static_cast<std::size_t>(big) + static_cast<std::size_t>(x);
        if (inv_z > inv_depth_[idx]) {
          inv_depth_[idx] = inv_z;
          std::memcpy(&big_rgb_[3 * idx], c8, 3);
        }
      }
    }
  }

  if (supersample_ == 1) {
    std::memcpy(rgb, big_rgb_.data(), big_rgb_.size());
    return;
  }
  const cv::Mat src(big, big, CV_8UC3, big_rgb_.data());
  cv::Mat dst(size_, size_, CV_8UC3, rgb);
  cv::resize(src, dst, cv::Size(size_, size_), 0.0, 0.0, cv::INTER_AREA);
  if (dst.data != rgb) {
    throw std::logic_error("Renderer: OpenCV reallocated the output image");
  }
}

}  // namespace rbd::datagen
