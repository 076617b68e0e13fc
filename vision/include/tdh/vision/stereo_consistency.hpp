#pragma once
// Is the stereo pair still the rig the model was calibrated on? A camera
// knocked by shock or vibration (thesis 1.4, 4.2.2) moves its image against
// the other; the pipe detector cannot see this from the pipe, because its
// stereo points are made through the epipolar constraint and so have zero
// residual by construction. This cue looks at the whole scene instead:
// corners spread over the left image (deck, clutter, the pipe's ends) are
// matched in the right image without the constraint, by normalised
// cross-correlation over a band that follows the model's epipolar curve and
// reaches `band_half_width_px` across it. The signed distance of each match
// from its epipolar line, in the right camera's ideal pixels, is the residual:
// about zero on the calibrated rig, and on a knocked one
//   tilt (about x)  a near-constant offset, f tan(angle): 4.6 px per 0.3 deg
//                   at f = 875 px;
//   roll (about z)  an offset growing with the column, x sin(angle): the
//                   signed median stays near zero, the median |d| grows;
//   pan  (about y)  mostly a change of disparity, which the constraint does
//                   not see; its across-line part is x y angle / f, a saddle
//                   that reaches a few pixels only at the image corners for
//                   degrees of pan.
// A rotation knock moves the image by the same pixels whatever the depth, so
// the residual needs no depth of the matched points.
//
// The figures are relative and geometric only: corners are taken relative to
// the image's strongest, a match must be a clear peak of its band (relative
// dissimilarity) and survive the left-right check. Nothing depends on a grey
// level, so a renderer's or a lens's brightness does not tune the verdict.
//
// Cost: a small pyramid, one corner map at half resolution, a band search at
// quarter resolution and its reverse (the left-right check), then +-2 px
// windows at the finer levels; see bench/knock (BM_StereoConsistency).
#include "tdh/vision/stereo_model.hpp"
#include "tdh/vision/triangulation.hpp"

#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace tdh::vision {

struct StereoConsistencyConfig {
  // Corners: the image is cut into grid_cols x grid_rows cells and each cell
  // gives at most corners_per_cell corners, so the points spread over the
  // whole image (a roll is only seen with columns far from the centre).
  int grid_cols = 8;
  int grid_rows = 6;
  int corners_per_cell = 4;
  double corner_quality = 0.02;     // minimum eigenvalue / the image's strongest
  int corner_min_distance_px = 8;
  // Matching: a coarse search of the whole band at pyramid level
  // coarse_level, then a window of +-2 px at each finer level.
  int coarse_level = 2;             // 2: quarter resolution
  int patch_radius_px = 6;          // full-resolution template: (2r+1)^2
  // The search reaches this far across the epipolar line. A 2 deg tilt moves
  // the image by 875 tan(2 deg) = 31 px: a band narrower than the knocks to
  // be seen would lose the matches exactly when they matter.
  double band_half_width_px = 40.0;
  double min_depth_m = 1.5;         // plausible depths of the scene: the disparity range
  double max_depth_m = 0.0;         // 0: to infinity
  double min_ncc = 0.80;            // best normalised cross-correlation at full resolution
  // Clear peak: (1 - best) / (1 - second) at most this, the second being the
  // best of the band outside the peak's neighbourhood.
  double max_dissimilarity_ratio = 0.5;
  double left_right_tolerance_px = 1.0;  // the right match, searched back, lands this close
  // Verdict: the matches must agree. A false match (a repeated structure
  // whose true match is hidden, the corner where a near edge crosses a far
  // one, a pipe's silhouette, which is not the same line of the pipe in the
  // two views) has a residual of its own; true ones share the knock's field.
  // The field of a small turn of either camera is, across the image, about
  // an offset (times 1 + y^2) plus terms linear in the columns (tilt and roll
  // of the left or the right camera; thesis 4.2.2; see StereoConsistency). A
  // consensus of that form, for turns up to max_knock_deg, is searched
  // (RANSAC over triples); a match agrees with it within
  // inlier_px + inlier_fraction x |the field's offset| (the flow of a pan and
  // second-order terms, a few percent of a tilt's).
  int min_matches = 8;              // agreeing matches needed for a verdict
  double min_agreeing_fraction = 0.6;  // of all matches
  double inlier_px = 1.0;
  double inlier_fraction = 0.05;
  double max_knock_deg = 5.0;
};

enum class ConsistencyStatus : std::uint8_t {
  ok = 0,
  bad_input,        // not 8-bit mono, not the model's size, left and right differ
  few_corners,      // the left image has too little texture
  few_matches,      // corners, but too few clear, consistent matches
  disagreeing,      // matches, but too few of them agree on one field
  model_unusable,   // the model has no epipolar geometry (a singular matrix)
};
const char* to_string(ConsistencyStatus s);

struct ConsistencyMatch {
  Vec2 left_px;        // observed
  Vec2 right_px;       // observed, sub-pixel
  double ncc = 0.0;
  double residual_px = 0.0;  // signed distance to the epipolar line, right ideal px; + below it
  bool agrees = false;       // with the consensus field
};

struct StereoConsistency {
  ConsistencyStatus status = ConsistencyStatus::bad_input;
  std::string reason;            // empty when ok: why there is no verdict
  int corners = 0;               // corners tried in the left image
  int no_clear_peak = 0;         // rejected: weak or ambiguous correlation
  int left_right_failed = 0;     // rejected: the right match does not lead back
  int outside = 0;               // rejected: band or window leaves the image
  int matched = 0;               // matches that passed every test
  int agreeing = 0;              // of which agree with the consensus field
  int cells_covered = 0;         // grid cells holding at least one agreeing match
  // Over the agreeing matches:
  double median_abs_px = 0.0;    // median |residual|: the figure for EpipolarMonitor::add
  double median_signed_px = 0.0;
  double spread_px = 0.0;        // 1.4826 x median absolute deviation of the signed residuals
  // The consensus field d = offset (1 + y^2) + slope x_m + disparity_term
  // (x_l - x_r - their median over the matches), with y the right row, x_m the mean of the match's two columns and x_l, x_r the columns,
  // all from the image centre in units of the focal length. A tilt shows in
  // the offset (f tan(angle)), a roll in the slope (about f x the roll of
  // the left camera minus that of the right) and in the disparity term (half
  // their sum, when the matches' depths differ enough to tell it apart).
  double field_offset_px = 0.0;
  double field_slope_px = 0.0;
  double field_disparity_px = 0.0;
  std::vector<ConsistencyMatch> matches;  // all matched, agreeing or not
  bool has_verdict() const { return status == ConsistencyStatus::ok; }
};

// Precomputes what depends on the model only (matrices, camera centres,
// fundamental matrix); measure() is then const and may run on any thread.
class StereoConsistencyCheck {
 public:
  explicit StereoConsistencyCheck(const StereoModel& model, StereoConsistencyConfig cfg = {});

  // One stereo pair, both CV_8UC1 of the model's size (see to_mono8).
  StereoConsistency measure(const cv::Mat& left, const cv::Mat& right) const;

  // The signed distance (right ideal px) of an observed right pixel from the
  // epipolar line of an observed left pixel; + below the line.
  double epipolar_residual_px(const Vec2& left_observed_px, const Vec2& right_observed_px) const;

  const StereoConsistencyConfig& config() const { return cfg_; }

 private:
  struct Camera {
    Mat34 P;               // normalised: |third row of M| = 1, det M > 0
    Eigen::Vector4d C;     // homogeneous centre (w = 0 for an affine camera)
    Eigen::Matrix3d Minv;  // finite cameras
    bool finite = true;
    CameraSide side = CameraSide::left;
  };
  // Observed pixels of `to` along the ray of observed pixel px of `from`,
  // from the nearest plausible depth to the farthest, in order.
  std::vector<Vec2> epipolar_curve(const Camera& from, const Camera& to, const Vec2& px) const;

  void consensus(StereoConsistency& out, const ImageSize& sz) const;

  StereoModel model_;
  double model_focal_px_ = 875.0;
  StereoConsistencyConfig cfg_;
  Camera left_, right_;
  Eigen::Matrix3d F_;  // x_r^T F x_l = 0 on ideal pixels
  bool usable_ = true;
};

// One-shot form of the above.
StereoConsistency measure_stereo_consistency(const cv::Mat& left, const cv::Mat& right, const StereoModel& model,
                                             const StereoConsistencyConfig& cfg = {});

}  // namespace tdh::vision
