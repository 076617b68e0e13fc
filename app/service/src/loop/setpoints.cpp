#include "tdh/service/setpoints.hpp"

#include "tdh/plc/names.hpp"

namespace tdh::service {

namespace names = plc::names;

vision::IkResult solve_setpoints(const RobotConfig& robot, const vision::Vec2& grab_xy0_m,
                                 const vision::ArmPolynomial* arm) {
  if (arm) return vision::inverse_compensated(robot.geometry, *arm, grab_xy0_m, robot.theta3_grab_rad);
  return vision::inverse(robot.geometry, grab_xy0_m, robot.theta3_grab_rad);
}

void write_setpoints(plc::InputUpdate& u, const vision::IkResult* ik) {
  const bool ok = ik != nullptr && ik->ok();
  u.set_bit(names::status, names::bit_target_in_reach, ok);
  if (ok) {
    u.set(names::setpoint_theta1, ik->joints.theta1_rad);
    u.set(names::setpoint_d2, ik->joints.d2_m);
    u.set(names::setpoint_theta3, ik->joints.theta3_rad);
  } else {
    for (auto n : {names::setpoint_theta1, names::setpoint_d2, names::setpoint_theta3}) u.set_invalid(n);
  }
}

}  // namespace tdh::service
