#pragma once
// The surveyed reference step of the service (CALIB_REFERENCE; thesis
// 6.2.2: "fit polynomial functions to estimate the position of the
// end-effector. This requires sample known positions of the end-effector
// together with accurate encoders reading").
//
// The PLC holds the LED tool still at each taught pose and says which one
// (holding reference_pose = its number in the survey file); the box takes
// frames_per_pose frames with every LED found there, and records the median
// of each LED's pixels and of the encoders. A pose is the survey file's rows
// with the same joints, numbered in the file's order; the encoders at the
// pose must read the survey file's joints (pose_tolerance_m), or the PLC is
// at another pose than it says and the step is refused. Once every pose the
// PLC announced is recorded, points() pairs each recorded LED with its
// surveyed position for the arm-error fit (vision::fit_arm_polynomial). A
// robot comes back to a taught pose only within its positioning tolerance:
// the survey is of the pose as taught (the file's joints), so each surveyed
// position is moved by the forward kinematics from the file's joints to the
// joints the encoders read now (the arm's error changes little over that
// millimetre; the kinematics' change is exact).
//
// Plain data, no I/O: the cycle feeds it frames and reads its verdicts.
#include "tdh/service/service_config.hpp"
#include "tdh/vision/arm_reference.hpp"

#include <span>
#include <string>
#include <vector>

namespace tdh::service {

// One taught pose of the survey file: its joints and its surveyed LEDs.
struct SurveyPose {
  vision::Joints joints;
  std::vector<vision::ReferencePoint> leds;
  long line = 0;  // the file's line of its first row
};

// Groups the survey file's points into poses (consecutive rows with the same
// joints within 1e-6), in the file's order.
std::vector<SurveyPose> group_survey(const std::vector<vision::ReferencePoint>& points);

class ReferenceStep {
 public:
  ReferenceStep(std::vector<SurveyPose> survey, ReferenceConfig cfg, std::vector<double> led_heights_m,
                vision::TdhGeometry geometry);

  // A new step over the first `poses` poses of the survey (0: all).
  void start(int poses);
  void stop() { active_ = false; }
  bool active() const { return active_; }
  int poses() const { return static_cast<int>(survey_.size()); }
  int wanted() const { return wanted_; }

  enum class Verdict : std::uint8_t {
    ignored,   // not active, no pose announced, or the pose is already recorded
    counted,   // one more frame of the announced pose
    recorded,  // the pose is recorded (last_recorded() is its number)
    refused,   // the step cannot go on: why()
  };
  // One frame's LED detections (any order; exactly one per LED) at the
  // encoders' joints, with the pose number the PLC announced (0: moving).
  Verdict add(int pose, const vision::Joints& q, std::span<const vision::Vec2> left_px,
              std::span<const vision::Vec2> right_px);
  const std::string& why() const { return why_; }
  int last_recorded() const { return last_recorded_; }
  int recorded() const;
  // Every announced pose recorded.
  bool complete() const { return active_ && recorded() >= wanted_; }
  // The recorded poses' LEDs with their survey: recorded pixels and joints.
  std::vector<vision::ReferencePoint> points() const;

 private:
  struct Record {
    std::vector<vision::Joints> q;
    std::vector<std::vector<vision::Vec2>> left, right;  // per LED, per frame
    bool done = false;
    vision::Joints joints;
    std::vector<vision::Vec2> left_px, right_px;  // per LED (heights descending), medians
  };
  std::vector<SurveyPose> survey_;
  ReferenceConfig cfg_;
  std::vector<double> heights_desc_;  // the tool's LED heights, highest first (image order from the top)
  vision::TdhGeometry geometry_;
  bool active_ = false;
  int wanted_ = 0;
  int last_recorded_ = 0;
  std::vector<Record> records_;
  std::string why_;
};

}  // namespace tdh::service
