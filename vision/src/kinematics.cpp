#include "tdh/vision/kinematics.hpp"

#include <cmath>

namespace tdh::vision {

namespace {
// Standard DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha).
Mat4 dh(double a, double alpha, double d, double theta) {
  const double ct = std::cos(theta), st = std::sin(theta);
  const double ca = std::cos(alpha), sa = std::sin(alpha);
  Mat4 t;
  t << ct, -st * ca, st * sa, a * ct,  //
      st, ct * ca, -ct * sa, a * st,   //
      0, sa, ca, d,                    //
      0, 0, 0, 1;
  return t;
}
constexpr double kHalfPi = 1.57079632679489661923;
}  // namespace

Mat4 forward_transform(const TdhGeometry& geom, const Joints& q) {
  return dh(0.0, -kHalfPi, 0.0, q.theta1_rad) * dh(0.0, -kHalfPi, q.d2_m, 0.0) *
         dh(geom.a3_m, -kHalfPi, 0.0, q.theta3_rad);
}

Vec3 forward(const TdhGeometry& geom, const Joints& q) {
  const double c1 = std::cos(q.theta1_rad), s1 = std::sin(q.theta1_rad);
  const double u = geom.a3_m * std::cos(q.theta3_rad);          // across, in the torso's x1
  const double v = q.d2_m - geom.a3_m * std::sin(q.theta3_rad);  // ahead, in the torso's z1
  return {c1 * u - s1 * v, s1 * u + c1 * v, 0.0};
}

const char* to_string(IkStatus s) {
  switch (s) {
    case IkStatus::ok: return "ok";
    case IkStatus::unreachable: return "unreachable";
    case IkStatus::theta1_limit: return "theta1 limit";
    case IkStatus::d2_limit: return "d2 limit";
    case IkStatus::theta3_limit: return "theta3 limit";
    case IkStatus::invalid_input: return "invalid input";
  }
  return "unknown";
}

IkResult inverse(const TdhGeometry& geom, const Vec2& target, double theta3_rad) {
  IkResult r;
  if (!target.allFinite() || !std::isfinite(theta3_rad)) return r;
  const auto& lim = geom.limits;
  if (theta3_rad < lim.theta3_min_rad || theta3_rad > lim.theta3_max_rad) {
    r.status = IkStatus::theta3_limit;
    return r;
  }
  const double u = geom.a3_m * std::cos(theta3_rad);
  const double r2 = target.squaredNorm();
  if (r2 < u * u) {
    r.status = IkStatus::unreachable;
    return r;
  }
  const double v = std::sqrt(r2 - u * u);  // ahead branch
  const double d2 = v + geom.a3_m * std::sin(theta3_rad);
  double theta1 = std::atan2(target.y(), target.x()) - std::atan2(v, u);
  theta1 = std::remainder(theta1, 2.0 * M_PI);
  if (theta1 < lim.theta1_min_rad || theta1 > lim.theta1_max_rad) {
    r.status = IkStatus::theta1_limit;
    return r;
  }
  if (d2 < lim.d2_min_m || d2 > lim.d2_max_m) {
    r.status = IkStatus::d2_limit;
    return r;
  }
  r.status = IkStatus::ok;
  r.joints = {theta1, d2, theta3_rad};
  return r;
}

}  // namespace tdh::vision
