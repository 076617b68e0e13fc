#pragma once
// The simulated world's static truth: the stereo rig as it really is, the
// robot as it really moves, the calibration tool, and the noise sources of
// DESIGN.md section 5. Loaded from the `world`, `calibration` and
// `validation` sections of a scenario YAML (config/scenarios/*.yaml); other
// sections (pipes, plc, ...) are read by their own components.
//
// The vision box never sees this: it sees pixels and encoder values. Tests and
// reports judge the box against it.
#include "tdh/vision/camera_model.hpp"
#include "tdh/vision/gripper_marker.hpp"
#include "tdh/vision/kinematics.hpp"

#include <array>
#include <string>
#include <vector>

namespace tdh::sim {

using vision::Joints;
using vision::Vec2;
using vision::Vec3;

// Physical description of the rig, from which the true camera models are built.
struct CameraSpec {
  double focal_px = 875.0;          // fx; fy = fx * aspect
  double aspect = 1.0;
  Vec2 principal_px{319.5, 239.5};
  vision::RadialDistortion dist;
  // Small rotation of this camera about its own x (tilt), y (pan), z (roll)
  // axes, applied after the nominal parallel pose: the misalignment that makes
  // y_l and y_r differ slightly (thesis 4.2.2).
  Vec3 misalign_deg{0.0, 0.0, 0.0};
};

struct RigSpec {
  vision::ImageSize image{640, 480};
  double baseline_m = 0.53;   // thesis 2.2.1
  double height_m = 1.90;     // camera centres above the gripper plane (thesis 2.2.2)
  double forward_m = 0.0;     // camera centres ahead of the torso axis
  double tilt_deg = 44.0;     // optical axes below the horizontal, parallel
  CameraSpec left;
  CameraSpec right;
};

// Builds the true rig in {1} from the spec.
vision::StereoRig build_rig(const RigSpec& spec);

// Systematic arm error (thesis 6.1.5): where the gripper (and the LED tool on
// it) really is against where forward kinematics of the encoders puts it.
// The thesis measured one shape, a drop largest at full retraction; a rig may
// have another, and the vision box must not assume any (DESIGN.md section 5).
// `size_m` is the largest error of the shape over the radial joint's range
// (the sector's edge for the twist):
//   sag_retraction  drop linear in the retraction, size_m at d2 = d2_min, 0 at d2_max
//   reach           drop linear in the gripper's horizontal distance from the
//                   torso axis, 0 at d2_min straight ahead, size_m d2 span further out
//   quadratic_d2    drop quadratic in the retraction, size_m at d2_min, 0 at d2_max
//   twist_theta3    the gripper arm twists about its own axis in proportion to
//                   theta3's turn from straight ahead (size_m sideways shift per
//                   metre of height at 45 deg); the tool's bar leans, the
//                   gripper point itself does not move
//   backlash_d2     play in the radial drive: the arm lags the encoder by
//                   size_m / 2 behind the direction of the last d2 motion
enum class ArmErrorShape { sag_retraction, reach, quadratic_d2, twist_theta3, backlash_d2 };
const char* to_string(ArmErrorShape s);

struct ArmError {
  ArmErrorShape shape = ArmErrorShape::sag_retraction;
  double size_m = 0.0;
  bool none() const { return size_m == 0.0; }
};

struct RobotSpec {
  vision::TdhGeometry geometry;
  double theta3_grab_rad = -1.5707963267948966;  // theta3 used by IK for grabbing
  ArmError arm_error;
  std::array<double, 3> max_velocity{0.6, 0.5, 1.0};      // rad/s, m/s, rad/s
  std::array<double, 3> max_acceleration{1.5, 1.0, 3.0};  // rad/s^2, m/s^2, rad/s^2
};

// Where the gripper really is for joint values q (FK plus the arm error).
// d2_direction: the sign of the radial joint's last motion (+1 outwards), for
// the backlash; the other shapes ignore it.
Vec3 true_gripper_point(const RobotSpec& robot, const Joints& q, double d2_direction = 1.0);
// Where a point `height_m` above the gripper on the tool's vertical bar really
// is (the twist leans the bar).
Vec3 true_tool_point(const RobotSpec& robot, const Joints& q, double height_m, double d2_direction = 1.0);

// The in-situ calibration tool: LEDs on a vertical bar at the gripper point,
// at these heights above the gripper plane, on a dark plate.
struct LedTool {
  std::vector<double> led_heights_m{0.085, 0.185, 0.285, 0.385};
  double led_radius_m = 0.006;
  double plate_width_m = 0.12;
  double plate_height_m = 0.42;
};

// Nominal (what forward kinematics of the encoders says) and true LED positions in {0}.
std::vector<Vec3> nominal_led_points(const RobotSpec& robot, const LedTool& tool, const Joints& q);
std::vector<Vec3> true_led_points(const RobotSpec& robot, const LedTool& tool, const Joints& q,
                                  double d2_direction = 1.0);

// The gripper marker (vision/gripper_marker.hpp): one LED on the gripper
// like the calibration tool's, lit whenever the tool's LEDs are not, drawn
// where the gripper really is (the arm error included). The scenario key
// world.gripper_marker: {enabled: true, offset_m: [along, side, up]}.
struct GripperMarkerSpec {
  bool enabled = true;
  vision::MarkerOffset offset;
};

// Where the marker really is: the true gripper point `true_gripper_p0` (the
// arm error at the gripper) plus its offset, the vertical part leaning with
// the arm as the tool's bar does.
Vec3 true_marker_point(const RobotSpec& robot, const GripperMarkerSpec& marker, const Joints& q,
                       const Vec3& true_gripper_p0);

struct NoiseSpec {
  double pixel_sigma_px = 0.15;          // detection noise on each image coordinate
  double encoder_theta_resolution_rad = 2.0 * 3.14159265358979 / 65536.0;  // 16-bit absolute
  double encoder_d2_resolution_m = 0.0001;
  double timing_jitter_s = 0.002;        // capture vs encoder sample time, 1 sigma
  double outlier_fraction = 0.0;         // wrong LED detections
  double outlier_min_px = 5.0;
  double outlier_max_px = 25.0;
  bool arm_sag = true;                   // apply robot.arm_error to the truth
};

// The in-situ calibration sweep (thesis 3.6.2): a sector at theta1 fixed,
// d2 over a range and theta3 over a range, in a raster.
struct CalibrationSweep {
  double theta1_rad = 0.0;
  std::array<double, 2> d2_m{0.55, 1.15};                    // 60 cm radial
  std::array<double, 2> theta3_rad{-1.9634954, -1.1780972};  // 45 deg about straight ahead
  int samples = 4500;         // frames used for the solve
  int holdout_samples = 3000; // frames for the automatic accuracy test
  // Surveyed reference poses (thesis 6.2.2): taught joint positions over the
  // sector whose LED positions were measured once with a total station.
  int reference_poses = 8;
  double survey_sigma_m = 0.001;  // survey noise per coordinate
};

// Validation areas (thesis Figure 5-8): a single LED at a fixed height moved
// over rectangles in {0} while the torso turns.
struct ValidationArea {
  std::string name;
  std::array<double, 2> x_m;
  std::array<double, 2> y_m;
};
struct ValidationSpec {
  double led_height_m = 0.085;
  std::array<double, 2> theta1_rad{-0.48520, 0.09774};  // -27.8 to 5.6 deg
  int samples_per_area = 3000;
  std::vector<ValidationArea> areas{{"R1", {-0.35, 0.35}, {1.5, 2.0}},
                                    {"R2", {-0.40, 0.40}, {1.5, 2.0}},
                                    {"R3", {-0.45, 0.45}, {1.5, 2.0}}};
};

struct World {
  std::string name = "default";
  unsigned seed = 1;
  RigSpec rig_spec;
  vision::StereoRig rig;  // built from rig_spec
  RobotSpec robot;
  LedTool tool;
  GripperMarkerSpec marker;
  NoiseSpec noise;
  CalibrationSweep sweep;
  ValidationSpec validation;
};

// The reference poses of the sweep sector, in the order the robot visits
// them: a k x k grid (k = ceil(sqrt(n))) inset by a tenth of the cell from
// the sector's edges, without its centre when that leaves n, taken round the
// centre so the radial joint comes to them from both directions.
std::vector<Joints> reference_poses(const CalibrationSweep& sweep);

// Reads the world, calibration and validation sections of a scenario file;
// every missing or wrong key is a tdh::config::ConfigError naming the file and key.
// Sections and keys that are absent keep the defaults above (the default world).
World load_world(const std::string& scenario_file);
World default_world();

}  // namespace tdh::sim
