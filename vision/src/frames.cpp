#include "tdh/vision/frames.hpp"

#include <cmath>

namespace tdh::vision {

namespace {
Mat3 R01(double theta1_rad) {
  const double c = std::cos(theta1_rad), s = std::sin(theta1_rad);
  Mat3 r;
  r << c, 0, -s,  //
      s, 0, c,    //
      0, -1, 0;
  return r;
}
}  // namespace

Mat4 T01(double theta1_rad) {
  Mat4 t = Mat4::Identity();
  t.topLeftCorner<3, 3>() = R01(theta1_rad);
  return t;
}

Vec3 torso_to_base(double theta1_rad, const Vec3& p1) { return R01(theta1_rad) * p1; }
Vec3 base_to_torso(double theta1_rad, const Vec3& p0) { return R01(theta1_rad).transpose() * p0; }
Vec3 torso_dir_to_base(double theta1_rad, const Vec3& d1) { return R01(theta1_rad) * d1; }

}  // namespace tdh::vision
