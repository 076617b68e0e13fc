#pragma once
// The physical pinhole camera with radial distortion (thesis 3.1 and 3.7).
// The camera is rigid in the torso frame {1}: a point 1X maps to the camera
// frame as cX = R 1X + t, then
//   normalised   xn = (cX.x / cX.z, cX.y / cX.z)
//   distorted    xd = xn (1 + k1 r^2 + k2 r^4),  r^2 = |xn|^2   (Brown's radial model)
//   pixel        u = fx xd.x + cx,  v = fy xd.y + cy
// Pixels: origin at the centre of the top-left pixel, x right, y down.
// The thesis' eq. 3-38 writes the inverse map with normalised ideal
// coordinates; we keep the forward model above (the one OpenCV uses) and
// invert it numerically, which is what eq. 3-38 approximates.
#include "tdh/vision/frames.hpp"

#include <Eigen/Core>

#include <optional>

namespace tdh::vision {

using Mat34 = Eigen::Matrix<double, 3, 4>;

struct ImageSize {
  int width = 640;
  int height = 480;
  bool contains(const Vec2& px, double margin = 0.0) const {
    return px.x() >= -0.5 + margin && px.y() >= -0.5 + margin && px.x() <= width - 0.5 - margin &&
           px.y() <= height - 0.5 - margin;
  }
};

struct RadialDistortion {
  double k1 = 0.0;
  double k2 = 0.0;
};

struct PinholeCamera {
  double fx = 875.0, fy = 875.0;  // px
  double cx = 319.5, cy = 239.5;  // px
  RadialDistortion dist;
  Mat3 R = Mat3::Identity();      // {1} -> camera rotation
  Vec3 t = Vec3::Zero();          // {1} -> camera translation, m

  Mat3 K() const;
  Mat34 projection_matrix() const;  // K [R | t]: the distortion-free DLT of this camera
  Vec3 centre_torso() const { return -R.transpose() * t; }  // camera centre in {1}
  Vec3 to_camera(const Vec3& p1) const { return R * p1 + t; }
};

// Radial distortion on normalised coordinates, and its inverse.
Vec2 distort_normalized(const RadialDistortion& d, const Vec2& xn);
// Inverts distort_normalized by Newton iterations; accurate to < 1e-9 in
// normalised units (1e-6 px) wherever the model is monotonic, which holds
// over the whole image for physical lenses (checked by the tests).
Vec2 undistort_normalized(const RadialDistortion& d, const Vec2& xd);

// Pixel <-> pixel, through the intrinsics.
Vec2 distort_pixel(const PinholeCamera& cam, const Vec2& undistorted_px);
Vec2 undistort_pixel(const PinholeCamera& cam, const Vec2& distorted_px);

// Projects a point in {1} to observed (distorted) pixels; nullopt when the
// point is not in front of the camera (depth <= 1 mm).
std::optional<Vec2> project(const PinholeCamera& cam, const Vec3& p1);
// The same without distortion (ideal pixels).
std::optional<Vec2> project_undistorted(const PinholeCamera& cam, const Vec3& p1);

// A camera at centre `centre1` (in {1}) looking along `forward1`, with image
// x along `right1` (orthogonalised). Used to build rigs from physical poses.
PinholeCamera camera_looking(const Vec3& centre1, const Vec3& forward1, const Vec3& right1, double fx, double fy,
                             double cx, double cy, RadialDistortion dist);

struct StereoRig {
  PinholeCamera left;
  PinholeCamera right;
  ImageSize image;
};

}  // namespace tdh::vision
