#pragma once
// The gripper marker: one LED on the gripper, like the calibration tool's,
// at a fixed offset from the gripper point, lit whenever the calibration
// tool is not. The thesis sees the end effector in both images (2.2.1) and
// tests the model's accuracy by where an LED on the gripper appears against
// where forward kinematics puts it (6.2.1); the marker runs that test on
// every frame it is in view, so a camera knocked in its mount (4.2.2) shows
// as that camera's offset between the marker found and the marker predicted,
// in any scene: it needs neither a textured deck nor a known pipe diameter.
//
// Prediction uses exactly the forward kinematics the calibration used for
// its LED positions (calibration_session.cpp: forward(q) plus the LED's
// offset, lowered by the model's arm sag as reference_position() does), at
// the encoder joints of the capture instant, through the active model.
//
// The offset is in the gripper arm's own horizontal frame, so the marker
// keeps its place on the gripper as the joints turn:
//   along  outwards along the gripper arm (from the theta3 joint to the gripper point)
//   side   horizontal, to the left of `along` (up x along)
//   up     above the gripper plane
#include "tdh/vision/frames.hpp"
#include "tdh/vision/kinematics.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <opencv2/core.hpp>

#include <cstdint>
#include <optional>
#include <string>

namespace tdh::vision {

struct MarkerOffset {
  double along_m = 0.0;
  double side_m = 0.12;  // beside the pipe when the gripper closes on it, not over its band
  double up_m = 0.10;
};

// The offset as a vector in {0} for joints q (turns with theta1 - theta3).
Vec3 marker_offset_base(const Joints& q, const MarkerOffset& offset);
// Where forward kinematics puts the marker in {0} (no arm error).
Vec3 nominal_marker_point(const TdhGeometry& geom, const Joints& q, const MarkerOffset& offset);
// The marker in {0} by the model's knowledge: the nominal point lowered by
// the model's arm sag when it has one (reference_position of a calibration sample).
Vec3 model_marker_point(const StereoModel& model, const TdhGeometry& geom, const Joints& q, const MarkerOffset& offset);

struct MarkerFinderConfig {
  // Around the prediction, in each image: 40 px holds a camera turned by
  // 2.5 deg (f = 875 px) and the gripper's error besides.
  double search_radius_px = 40.0;
  int min_contrast_dn = 40;        // blob peak over the window's median (its surroundings)
  int min_area_px = 2;             // above the half-contrast level
  int max_area_px = 150;           // larger: a reflection or the sky, not the LED
  double max_aspect = 2.5;         // bounding box long side / short side
  int edge_margin_px = 3;          // a prediction nearer the border than this is outside the image
  // The same LED in both images looks alike: its peak level and its area may
  // differ between the cameras by these factors at most (the peak, not the
  // contrast: the LED's own light is the same in both, its backdrop is not). A camera knocked in
  // its mount moves the LED's image but does not change it; a blob that
  // differs more is something else, taken while the LED is hidden in that
  // image (a racked stand in front of it, a glint on a pipe).
  double max_pair_peak_ratio = 1.6;
  double max_pair_area_ratio = 3.0;
};

// The pipe of the same frame, to refuse a marker predicted behind it.
struct MarkerPipe {
  Vec3 grab_point_m = Vec3::Zero();  // on the axis, {0}
  Vec3 axis_dir = Vec3::UnitZ();     // unit, {0}
  double diameter_m = 0.0;
};

enum class MarkerStatus : std::uint8_t {
  ok = 0,
  no_prediction,   // the model cannot project the point (behind a camera)
  outside_image,   // predicted outside (or at the border of) an image
  behind_pipe,     // the pipe stands between a camera and the marker
  not_visible,     // nothing bright and compact near the prediction
  ambiguous,       // more than one bright compact blob near the prediction
  unlike,          // a blob in each image, but not alike enough to be the same LED
};
const char* to_string(MarkerStatus s);

struct MarkerSide {
  MarkerStatus status = MarkerStatus::no_prediction;
  Vec2 predicted_px = Vec2::Zero();  // observed (distorted) pixels
  Vec2 found_px = Vec2::Zero();
  Vec2 offset_px = Vec2::Zero();     // found - predicted
  int contrast_dn = 0;               // peak over the surroundings (of the blob found, when one is)
  int peak_dn = 0;                   // of the blob found
  int area_px = 0;                   // of the blob found, above its half-contrast level
};

struct MarkerCheck {
  MarkerStatus status = MarkerStatus::no_prediction;  // the first refusal of either camera, ok when both found
  MarkerSide left, right;
  // Distance of the found pair to the model's epipolar line (ideal pixels):
  // a knocked camera breaks it for tilt and roll (thesis 4.2.2); NaN unless ok.
  double epipolar_px = NAN;
  Vec3 predicted_p0 = Vec3::Zero();  // the marker in {0} by the model
  std::string why;                   // the refusal, naming the camera
  bool ok() const { return status == MarkerStatus::ok; }
};

// Predicts the marker in both images of a model for joints q (no image read).
// ok, no_prediction or outside_image; behind_pipe when `pipe` hides it.
MarkerCheck predict_marker(const StereoModel& model, const TdhGeometry& geom, const Joints& q,
                           const MarkerOffset& offset, const MarkerFinderConfig& cfg,
                           const std::optional<MarkerPipe>& pipe = std::nullopt);

// predict_marker, then the marker found near each prediction in 8-bit mono images.
MarkerCheck check_marker(const cv::Mat& left, const cv::Mat& right, const StereoModel& model,
                         const TdhGeometry& geom, const Joints& q, const MarkerOffset& offset,
                         const MarkerFinderConfig& cfg, const std::optional<MarkerPipe>& pipe = std::nullopt);

// One image: the marker near `predicted_px` (fills found_px, offset_px, contrast_dn, status).
void find_marker(const cv::Mat& mono8, const MarkerFinderConfig& cfg, MarkerSide& side);

}  // namespace tdh::vision
