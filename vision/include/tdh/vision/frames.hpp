#pragma once
// Frames of the TDH robot (DESIGN.md section 4, thesis section 2.4).
//   {0} base: origin at the robot base, x0 right, y0 forward, z0 up.
//   {1} torso: turns with theta1; at theta1 = 0, x1 = x0, y1 = -z0, z1 = y0
//       (so {1} is "x right, y down, z forward", like a camera looking ahead).
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace tdh::vision {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;

// 0T1(theta1), thesis eq. 4-2: [[c,0,-s,0],[s,0,c,0],[0,-1,0,0],[0,0,0,1]].
Mat4 T01(double theta1_rad);

// 0X = 0T1 1X (thesis eq. 4-1) and 1X = inv(0T1) 0X.
Vec3 torso_to_base(double theta1_rad, const Vec3& p1);
Vec3 base_to_torso(double theta1_rad, const Vec3& p0);
// Directions (no translation; 0T1 has none, but keep the intent explicit).
Vec3 torso_dir_to_base(double theta1_rad, const Vec3& d1);

}  // namespace tdh::vision
