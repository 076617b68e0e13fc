#pragma once
// TDH kinematics, thesis Table 2-1 (standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha)):
//   link 1: a = 0,  alpha = -pi/2, d = 0,  theta = theta1 (torso)
//   link 2: a = 0,  alpha = -pi/2, d = d2, theta = 0      (radial)
//   link 3: a = a3, alpha = -pi/2, d = 0,  theta = theta3 (gripper arm)
// Gripper point in {0} (derived from 0T3 = A1 A2 A3, thesis eq. 2-1):
//   x0 = cos(t1) a3 cos(t3) - sin(t1) (d2 - a3 sin(t3))
//   y0 = sin(t1) a3 cos(t3) + cos(t1) (d2 - a3 sin(t3))
//   z0 = 0   (the gripper moves in the plane of the base origin)
// The calibration tool's LEDs sit on a vertical bar at the gripper point, at
// heights above that plane.
#include "tdh/vision/frames.hpp"

#include <cstdint>

namespace tdh::vision {

struct Joints {
  double theta1_rad = 0.0;
  double d2_m = 0.0;
  double theta3_rad = 0.0;
};

struct JointLimits {
  double theta1_min_rad = -1.5708, theta1_max_rad = 1.5708;
  double d2_min_m = 0.3, d2_max_m = 1.4;
  double theta3_min_rad = -3.1416, theta3_max_rad = 0.0;
};

struct TdhGeometry {
  double a3_m = 1.0;
  JointLimits limits;
};

// 0T3 as a homogeneous matrix (full DH chain).
Mat4 forward_transform(const TdhGeometry& geom, const Joints& q);
// Gripper point in {0}; equals forward_transform(...).col(3).head<3>().
Vec3 forward(const TdhGeometry& geom, const Joints& q);

enum class IkStatus : std::uint8_t {
  ok = 0,
  unreachable,        // the target is closer to the torso axis than |a3 cos(theta3)|
  theta1_limit,       // solution exists but theta1 is outside its limits
  d2_limit,           // solution exists but d2 is outside its limits
  theta3_limit,       // the configured theta3 itself is outside its limits
  invalid_input,      // NaN or infinite target
};
const char* to_string(IkStatus s);

struct IkResult {
  IkStatus status = IkStatus::invalid_input;
  Joints joints;  // meaningful only when status == ok
  bool ok() const { return status == IkStatus::ok; }
};

// Closed-form IK for a target (x0, y0) in the gripper plane with theta3 fixed
// (the third joint is redundant for a 2-D target; DESIGN.md section 4).
// Takes the branch with the gripper ahead of the torso (d2 - a3 sin(t3) > 0).
// Never returns joints outside the limits: those give a status instead.
IkResult inverse(const TdhGeometry& geom, const Vec2& target_xy0, double theta3_rad);

}  // namespace tdh::vision
