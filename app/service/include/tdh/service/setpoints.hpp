#pragma once
// The joint set-point registers of one grab point, one code path for the
// service loop and `tdh-vision link-test` (which commissions the PLC with
// the same values the service will publish):
//   - the TDH inverse kinematics of the grab point (x0, y0) in the gripper
//     plane with the robot's grab theta3 (vision::inverse, the closed-form
//     inverse of thesis eq. 2-1 with theta3 fixed, DESIGN.md 4); with a
//     surveyed arm error (thesis 6.2.2, the active model file's
//     arm_polynomial) the joints that put the REAL gripper there, forward
//     kinematics plus the fitted error (vision::inverse_compensated), not
//     those whose FK is the grab point;
//   - target_in_reach is set exactly when the IK has a solution inside the
//     joint limits;
//   - setpoint_theta1 / setpoint_d2 / setpoint_theta3 carry those joints
//     then, and the invalid code otherwise, so a PLC never drives towards a
//     point the robot cannot reach (the result is also not valid: pass
//     ik.ok() to Handshake::on_result).
#include "tdh/plc/register_image.hpp"
#include "tdh/service/service_config.hpp"
#include "tdh/vision/arm_reference.hpp"
#include "tdh/vision/kinematics.hpp"

namespace tdh::service {

// `arm`: the surveyed arm error to compensate (nullptr: none).
vision::IkResult solve_setpoints(const RobotConfig& robot, const vision::Vec2& grab_xy0_m,
                                 const vision::ArmPolynomial* arm = nullptr);

// `ik` nullptr: no grab point this frame (bit clear, set-points invalid).
void write_setpoints(plc::InputUpdate& u, const vision::IkResult* ik);

}  // namespace tdh::service
