#include "tdh/vision/camera_model.hpp"

#include <cmath>

namespace tdh::vision {

Mat3 PinholeCamera::K() const {
  Mat3 k;
  k << fx, 0, cx,  //
      0, fy, cy,   //
      0, 0, 1;
  return k;
}

Mat34 PinholeCamera::projection_matrix() const {
  Mat34 rt;
  rt.leftCols<3>() = R;
  rt.col(3) = t;
  return K() * rt;
}

Vec2 distort_normalized(const RadialDistortion& d, const Vec2& xn) {
  const double r2 = xn.squaredNorm();
  return xn * (1.0 + d.k1 * r2 + d.k2 * r2 * r2);
}

Vec2 undistort_normalized(const RadialDistortion& d, const Vec2& xd) {
  // Solve rd = ru (1 + k1 ru^2 + k2 ru^4) for ru along the ray of xd (radial
  // distortion keeps the direction), by Newton's method on the scalar radius.
  const double rd = xd.norm();
  if (rd == 0.0 || (d.k1 == 0.0 && d.k2 == 0.0)) return xd;
  double ru = rd;
  for (int i = 0; i < 20; ++i) {
    const double r2 = ru * ru;
    const double f = ru * (1.0 + d.k1 * r2 + d.k2 * r2 * r2) - rd;
    const double df = 1.0 + 3.0 * d.k1 * r2 + 5.0 * d.k2 * r2 * r2;
    if (df <= 1e-6) break;  // past the fold of the model: keep the last good radius
    const double step = f / df;
    ru -= step;
    if (std::abs(step) < 1e-14) break;
  }
  return xd * (ru / rd);
}

Vec2 distort_pixel(const PinholeCamera& cam, const Vec2& u) {
  const Vec2 xn((u.x() - cam.cx) / cam.fx, (u.y() - cam.cy) / cam.fy);
  const Vec2 xd = distort_normalized(cam.dist, xn);
  return {cam.fx * xd.x() + cam.cx, cam.fy * xd.y() + cam.cy};
}

Vec2 undistort_pixel(const PinholeCamera& cam, const Vec2& p) {
  const Vec2 xd((p.x() - cam.cx) / cam.fx, (p.y() - cam.cy) / cam.fy);
  const Vec2 xn = undistort_normalized(cam.dist, xd);
  return {cam.fx * xn.x() + cam.cx, cam.fy * xn.y() + cam.cy};
}

std::optional<Vec2> project_undistorted(const PinholeCamera& cam, const Vec3& p1) {
  const Vec3 pc = cam.to_camera(p1);
  if (!(pc.z() > 1e-3)) return std::nullopt;
  return Vec2(cam.fx * pc.x() / pc.z() + cam.cx, cam.fy * pc.y() / pc.z() + cam.cy);
}

std::optional<Vec2> project(const PinholeCamera& cam, const Vec3& p1) {
  const Vec3 pc = cam.to_camera(p1);
  if (!(pc.z() > 1e-3)) return std::nullopt;
  const Vec2 xd = distort_normalized(cam.dist, Vec2(pc.x() / pc.z(), pc.y() / pc.z()));
  return Vec2(cam.fx * xd.x() + cam.cx, cam.fy * xd.y() + cam.cy);
}

PinholeCamera camera_looking(const Vec3& centre1, const Vec3& forward1, const Vec3& right1, double fx, double fy,
                             double cx, double cy, RadialDistortion dist) {
  const Vec3 z = forward1.normalized();
  const Vec3 x = (right1 - right1.dot(z) * z).normalized();
  const Vec3 y = z.cross(x);  // image y points down when x is right and z forward
  PinholeCamera cam;
  cam.fx = fx;
  cam.fy = fy;
  cam.cx = cx;
  cam.cy = cy;
  cam.dist = dist;
  cam.R.row(0) = x.transpose();
  cam.R.row(1) = y.transpose();
  cam.R.row(2) = z.transpose();
  cam.t = -cam.R * centre1;
  return cam;
}

}  // namespace tdh::vision
