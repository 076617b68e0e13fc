#pragma once
// Synthetic stereo rig and LED sweeps for the calibration, refinement,
// triangulation and evaluation tests. Replicates the default world of
// DESIGN.md section 5 (53 cm baseline, 1.90 m above the gripper plane, optical
// axes tilted 44 deg down, f = 875 px, 640x480, a small right-camera
// misalignment, LEDs at 8.5/18.5/28.5/38.5 cm over a sector y0 1.5-2.15 m,
// x0 +-0.4 m) without linking the simulator.
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/camera_model.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <random>
#include <vector>

namespace tdh::vision::testing {

inline constexpr double kDeg = M_PI / 180.0;

struct RigOptions {
  double k1_left = 0.0, k1_right = 0.0;
  double k2_left = 0.0, k2_right = 0.0;
  bool misaligned = true;  // right camera rotated by (0.15, 0.05, 0.3) deg, principal point (322, 241)
};

inline PinholeCamera rig_camera(double x_offset_m, Vec2 principal, RadialDistortion dist, Vec3 misalign_deg) {
  const Vec3 centre(x_offset_m, -1.90, 0.0);
  const double tilt = 44.0 * kDeg;
  PinholeCamera c = camera_looking(centre, Vec3(0.0, std::sin(tilt), std::cos(tilt)), Vec3::UnitX(), 875.0, 875.0,
                                   principal.x(), principal.y(), dist);
  const Mat3 m = (Eigen::AngleAxisd(misalign_deg.z() * kDeg, Vec3::UnitZ()) *
                  Eigen::AngleAxisd(misalign_deg.y() * kDeg, Vec3::UnitY()) *
                  Eigen::AngleAxisd(misalign_deg.x() * kDeg, Vec3::UnitX()))
                     .toRotationMatrix();
  c.R = m * c.R;
  c.t = -c.R * centre;
  return c;
}

inline StereoRig make_rig(const RigOptions& o = {}) {
  StereoRig rig;
  rig.left = rig_camera(-0.265, Vec2(319.5, 239.5), {o.k1_left, o.k2_left}, Vec3::Zero());
  rig.right = o.misaligned ? rig_camera(0.265, Vec2(322.0, 241.0), {o.k1_right, o.k2_right}, Vec3(0.15, 0.05, 0.3))
                           : rig_camera(0.265, Vec2(319.5, 239.5), {o.k1_right, o.k2_right}, Vec3::Zero());
  return rig;
}

struct SweepOptions {
  int positions = 1125;  // tool positions; 4 LEDs each -> 4500 samples
  std::vector<double> led_heights_m{0.085, 0.185, 0.285, 0.385};
  double x_min_m = -0.40, x_max_m = 0.40;
  double y_min_m = 1.50, y_max_m = 2.15;
  double pixel_sigma_px = 0.0;
  double outlier_fraction = 0.0;  // detections moved by 5-25 px in a random direction
  double theta1_min_rad = 0.0, theta1_max_rad = 0.0;  // torso angle at capture (points turn with it)
  unsigned seed = 7;
};

// Samples whose true pixels are inside both images. Points are generated at
// theta1 = 0 and then turned with the torso to the capture angle, so the
// pixels stay in view for any theta1.
inline std::vector<CalibrationSample> sweep(const StereoRig& rig, const SweepOptions& o) {
  std::mt19937 gen(o.seed);
  std::uniform_real_distribution<double> ux(o.x_min_m, o.x_max_m), uy(o.y_min_m, o.y_max_m);
  std::uniform_real_distribution<double> ut(o.theta1_min_rad, o.theta1_max_rad), u01(0.0, 1.0);
  std::uniform_real_distribution<double> umag(5.0, 25.0), uang(0.0, 2.0 * M_PI);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<CalibrationSample> out;
  int tries = 0;
  while (static_cast<int>(out.size()) < o.positions * static_cast<int>(o.led_heights_m.size()) &&
         tries++ < 100 * o.positions) {
    const double x = ux(gen), y = uy(gen);
    for (double h : o.led_heights_m) {
      const Vec3 p0_at_zero(x, y, h);
      const Vec3 p1 = base_to_torso(0.0, p0_at_zero);
      auto l = project(rig.left, p1);
      auto r = project(rig.right, p1);
      if (!l || !r || !rig.image.contains(*l) || !rig.image.contains(*r)) continue;
      CalibrationSample s;
      s.theta1_rad = ut(gen);
      s.p0 = torso_to_base(s.theta1_rad, p1);
      s.left_px = *l + o.pixel_sigma_px * Vec2(noise(gen), noise(gen));
      s.right_px = *r + o.pixel_sigma_px * Vec2(noise(gen), noise(gen));
      if (o.outlier_fraction > 0.0 && u01(gen) < o.outlier_fraction) {
        const double a = uang(gen), m = umag(gen);
        (u01(gen) < 0.5 ? s.left_px : s.right_px) += m * Vec2(std::cos(a), std::sin(a));
      }
      out.push_back(s);
    }
  }
  return out;
}

// The true rig as a refined StereoModel: the "oracle" model.
inline StereoModel oracle_model(const StereoRig& rig) {
  StereoModel m;
  m.method = ModelMethod::refined;
  m.image = rig.image;
  m.left = rig.left;
  m.right = rig.right;
  return m;
}

inline DistortionCorrection correction_of(const PinholeCamera& c) {
  DistortionCorrection d;
  d.fx = c.fx;
  d.fy = c.fy;
  d.cx = c.cx;
  d.cy = c.cy;
  d.dist = c.dist;
  return d;
}

}  // namespace tdh::vision::testing
