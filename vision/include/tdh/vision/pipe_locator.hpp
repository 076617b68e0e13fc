#pragma once
// The pipe's 3-D axis and grab point from one stereo pair (DESIGN.md section
// 1, steps 1-4; thesis 4.3 and 4.4):
//   1. the dark band of the expected width in both images (detect_pipe.hpp);
//   2. per image, straight centre lines in ideal (undistorted) pixels by
//      sequential RANSAC: the projection of the axis is a straight line;
//   3. for each left/right line pair, stereo point pairs through the epipolar
//      constraint of the calibrated model (each point's epipolar line met
//      with the other image's centre line), triangulated in {1};
//   4. a robust 3-D line fit (RANSAC, then total least squares) over the
//      many points; checks of the 3-D diameter, the tilt and the workspace;
//   5. {1} -> {0} with theta1 at the capture instant (eq. 4-1) and the grab
//      point as the axis' crossing of the gripper plane z0 = h0 (Algorithm 4-1).
// Clutter of another diameter, or no pipe, gives "no pipe" with a reason,
// never a wrong grab point; two plausible pipes are ambiguous and refused.
#include "tdh/vision/detect_pipe.hpp"
#include "tdh/vision/geometry.hpp"
#include "tdh/vision/stereo_model.hpp"
#include "tdh/vision/triangulation.hpp"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace tdh::vision {

struct PipeLocatorConfig {
  double pipe_diameter_m = 0.073;
  double width_tolerance = 0.15;     // band width window around the model's prediction
  // The band widths searched, as shares of the configured diameter's: wide
  // enough to measure a stand of the neighbouring job sizes (60.3, 73.0,
  // 88.9, 114.3, 127.0 mm differ by 11-29 %) and name it, rather than miss
  // it; the 3-D diameter check decides what is the pipe.
  std::array<double, 2> size_search{0.8, 1.3};
  double diameter_tolerance = 0.06;  // |measured / expected - 1| of the 3-D diameter check
  // ...and at most this apart between the two images. Correct results are
  // within 0.010 in 99 % of 2,200 field poses (0.045 at most); 7 of the 19
  // results 5-40 mm off there were beyond 0.02 (a band that takes in part of
  // a stand beside it in one image only).
  double max_width_ratio_gap = 0.02;
  // ...and steady along the axis in each image: the median absolute
  // deviation of the width ratios (measured / predicted at the fitted depth)
  // at most this. Correct results: 0.013 at the 99th percentile of 8,600
  // field poses, 0.043 at most; the wrong ones it refuses were 0.03-0.36.
  double max_width_spread = 0.03;
  // Where a pipe can be seen, in the torso frame {1} (the cameras turn with
  // the torso): |x1|, forward z1 and height z0 = -y1. Bounds the expected band
  // widths and the stereo points.
  double lateral_m = 0.9;
  std::array<double, 2> forward_m{1.2, 2.3};
  std::array<double, 2> height_m{-1.6, 1.4};
  // Where a pipe is presented to the robot, in the base frame {0}: the grab
  // point must fall in this box on the gripper plane. The default world's
  // workspace (x0 within 0.45 m, y0 1.5-2.0 m; thesis area R3) with 10 cm
  // of margin; stands racked in the fingers beside it are not targets.
  std::array<double, 2> workspace_x0_m{-0.55, 0.55};
  std::array<double, 2> workspace_y0_m{1.4, 2.1};
  double max_tilt_rad = 0.35;        // axis from the vertical
  BandScanConfig scan;
  // The light pass: when the scan finds no pipe (no band, no stereo match,
  // too weak an axis), the images are scanned again with each local
  // threshold at most this share of the deck below it. A light pipe (0.7
  // of the deck) beside a dark stand lies above a threshold set between the
  // deck and the stand, and so is never a run; the capped threshold sits just
  // below the deck. Not the first pass: it lets more of a textured deck in,
  // and night scenes lost poses with it. Band pairs only: its single edges
  // (the weakest cue) made phantom pipes of stands beside the light. 1: off.
  double light_pass_drop_share = 0.15;
  // A pipe built from one band and the other image's single edges must be
  // dark along its whole axis in both images: below the scan's threshold,
  // or at least this share of the way from the deck to the pipe's own level
  // (its whole band's darkness). A light pipe beside darker stands lies above
  // a threshold set between the deck and the stands. 0: the threshold only.
  double axis_dark_to_own_level = 0.5;
  int max_lines_per_image = 5;
  int min_line_points = 25;          // band points on one centre line
  double line_inlier_px = 1.2;       // 2-D RANSAC inlier distance
  double max_image_slope = 0.6;      // |dx/dy| of a centre line
  double min_line_span_px = 80.0;    // rows covered by a centre line
  // A centre line whose points' residuals hold more than this share of the
  // band's width that is not point noise (Line2::bend_px; 1.2 mm at a 73 mm
  // pipe), or more than max_line_bend_px per 640 px of image width, is two
  // objects in line read as one, never a pipe. The offset between the two
  // does not grow with the pipe: without the pixel cap a drill pipe's band
  // (45 px wide) bent by 0.62 px gave a pipe 26 mm off.
  double max_line_bend = 0.016;
  double max_line_bend_px = 0.5;
  // In the whole reading of runs read two ways (BandReading), a centre line
  // must have a point on at least this share of the scanned rows it spans:
  // sparse lines there were the parts of a mud-patched stand read whole in
  // a few rows, and one made a phantom pipe 100 mm from the true one.
  double min_whole_line_density = 0.3;
  // ...and in the split reading at least this share: lower, as rain and night
  // break a pipe's band into short runs (0.3 lost storm and rainy-night
  // pipes), but a line read on fewer rows than this was the parts of a pipe
  // merged with the stand behind it, its slope off (one 25 mm off in the
  // specular scenario; no pipe lost over 8,030 field poses).
  double min_split_line_density = 0.2;
  double min_hidden_step_dn = 7.0;   // a single-edge band's hidden edge: mean step from pipe to clutter
  double end_tolerance_px = 14.0;    // a band's closed end seen at rows this far apart in the two images: not one pipe
  // One pipe is equally dark in both images (the cameras see the same side
  // of it): band levels differing by more than this factor are two objects.
  double max_darkness_ratio = 1.4;
  // ...compared as (darkness + this): a level added to the band and the deck
  // alike (a floodlight's flare, a sensor's black level, ambient light that
  // differs between the two views of a dim band) moves a dark band's ratio
  // far more than a light one's. At night, with 0.19 against 0.13 (1.46),
  // 11 of 339 eligible field poses' pipes were refused; as 0.29 against 0.23
  // (1.26) they are found, 0.3-0.5 mm off. A pipe beside a stand half as dark
  // (0.3 against 0.15) still differs (1.6). A pairing of another size that is
  // as dark only with the floor does not remove a pipe it shares a band with.
  double darkness_floor = 0.1;
  int ransac_iterations = 64;
  double inlier_3d_m = 0.006;        // 3-D RANSAC inlier distance
  int min_3d_points = 60;
  double ambiguity_m = 0.05;         // two candidates further apart than this: ambiguous...
  // A pipe of the job's size that shares a band with a pipe of another size
  // in the workspace, further than this from it: the band is explained
  // twice, and the result refused (a stand of the job's size beside the
  // other size's pipe made phantoms 37 and 175 mm off).
  double other_size_ambiguity_m = 0.02;
  // ...unless that pairing's other band covers this much less of the shared
  // band's rows than the pipe's own other band does (a stand that ends part
  // way down the pipe's band).
  double other_size_cover_gap = 0.25;
  // Below: reported as low_confidence, never as a grab point. Over 8,016
  // field poses (four pose seeds), none of the 77 results of 0.6-0.7 was
  // more than 15 mm off once bent lines are no bands (max_line_bend), and
  // the independent set's four were within 6.7 mm; of 0.5-0.6, 3 of 45 were.
  double min_confidence = 0.6;
  double rival_support = 0.2;        // ...when the weaker has at least this share of the stronger's points
};

enum class PipeStatus : std::uint8_t {
  found = 0,
  bad_image,          // empty, wrong size or unsupported pixel type
  overexposed,
  camera_black,
  no_contrast,
  no_band,            // no dark band of the expected width in one image
  no_stereo_match,    // bands in both images, but no pair is a pipe of the expected diameter in the workspace
  ambiguous,          // more than one plausible pipe
  parallel_to_plane,  // Algorithm 4-1: the axis does not cross the plane
  low_confidence,     // an axis was fitted but its support or its precision at the grab point is too weak to act on
  wrong_diameter,     // a straight vertical pipe crosses the plane in the workspace, of another diameter than configured
};
const char* to_string(PipeStatus s);

struct PipeResult {
  PipeStatus status = PipeStatus::no_band;
  std::string reason;               // human-readable, names the camera when one is at fault
  Vec3 axis_point_m = Vec3::Zero(); // a point of the axis in {0} (the grab point when found)
  Vec3 axis_direction = Vec3::UnitZ();  // unit, pointing up, in {0}
  Vec3 grab_point_m = Vec3::Zero(); // axis crossing z0 = plane height, {0}
  double confidence = 0.0;          // 0..1: inlier share, support, and the axis' standard error at the grab point
  long points = 0;                  // 3-D points on the fitted axis
  double rms_residual_m = 0.0;
  double diameter_m = 0.0;          // from the band widths and the fitted depth
  // How the measured diameter changes along the axis, as a fraction of it
  // per metre upwards (robust slope of the band widths over the widths a pipe
  // of the nominal diameter has at the fitted depth). A pipe is a cylinder:
  // 0 while the model holds. A camera rolled about its optical axis by a
  // turns the disparity by a * (row offset), so the fitted depth tilts along
  // the pipe and the taper is about a / baseline (3.3 % per metre per degree
  // at 0.53 m): the cue for a roll, which barely moves a point near the image
  // centre (thesis 4.2.2). NaN when the pipe is seen over less than 0.3 m.
  double taper_per_m = NAN;
  int band_points_left = 0;
  int band_points_right = 0;
  // Image quality, set whatever the status once both images were scanned:
  // the band-to-deck contrast (background beside the band minus its level,
  // median along the band, the lower of the two images; of the found pipe,
  // else of the clearest band) and each camera's exposure state.
  float contrast_dn = 0.0f;
  std::array<ExposureState, 2> exposure{ExposureState::ok, ExposureState::ok};
  // The pipe's two edges in each image (0: left, 1: right) as the band scan
  // measured them: observed pixels, sub-pixel, on the rows of the fitted
  // centre line's band points, every few rows (at most kEdgeSamples per
  // edge). Set whenever an axis was fitted (found, low_confidence,
  // parallel_to_plane); for the operator's view, not used by the fit.
  static constexpr std::size_t kEdgeSamples = 48;
  struct Edges {
    std::vector<Vec2> first, second;  // first: the edge at smaller x
  };
  std::array<Edges, 2> band_edges;
  // Other pipes of the configured diameter the pair shows, each where it
  // crosses the gripper plane ({0}) outside the workspace: the stands
  // racked in the fingers beside it (the uniqueness check's objects, at
  // most 5 cm apart merged). Set whenever both images had bands.
  std::vector<Vec3> stands_m;
  bool found() const { return status == PipeStatus::found; }
};

class PipeLocator {
 public:
  // Precomputes, once per model, the expected band width over each image from
  // the plausible region, the epipolar geometry and the camera centres.
  PipeLocator(const StereoModel& model, PipeLocatorConfig cfg = {});

  PipeResult locate(const cv::Mat& left, const cv::Mat& right, double theta1_rad, double plane_height_m) const;

  const WidthTable& widths_left() const { return widths_left_; }
  const WidthTable& widths_right() const { return widths_right_; }
  const PipeLocatorConfig& config() const { return cfg_; }

 private:
  struct Line2 {
    double a = 0.0, b = 0.0;  // x = a + b y, ideal pixels
    double y_min = 0.0, y_max = 0.0;
    // Whether the band runs out of the image at its top / bottom end (or
    // off a side border there); a closed end is the pipe's end or an occluder.
    bool top_open = true, bottom_open = true;
    // A closed end beyond which the band's centre stays dark (it runs into
    // something as dark): where it stops being read may not be its end.
    bool top_soft = false, bottom_soft = false;
    // The band's ends without a few stray inliers past rows without any (a
    // plank seam's dash on the line's extension: core_of in the .cpp), and the
    // same two flags for them. The two images' ends must agree as these
    // or as the outermost inliers.
    struct End {
      int point = -1;  // index into the image's points
      double y = 0.0;  // ideal pixels
      bool open = true, soft = false;
    };
    End core_top, core_bottom;
    // Median level across the band relative to the brightest block within
    // reach of it (the deck around it; set_darkness); 0 for a band made from
    // single edges (no level measured).
    float darkness = 0.0f;
    float contrast_dn = 0.0f;  // median background beside the band minus its level
    // The rms of the points' residuals that is not point noise (px): about
    // 0 for one straight band, half a pixel and more for two bands in line
    // read as one (PipeLocatorConfig::max_line_bend).
    double bend_px = 0.0;
    double width_px = 0.0;  // the median width of its points' bands
    std::vector<int> inliers;  // indices into the image's points
  };
  struct Candidate;
  // Which bands the single-edge fallback may read: none; only a pipe cut by
  // the border of one image (the light pass, otherwise band pairs only); or
  // every band with one edge in view.
  enum class EdgeFallback { none, border_only, all };

  // The passes of locate() on grey images; `overexposed`: set to the first
  // image judged overexposed (0 left, 1 right), left as it is otherwise.
  PipeResult search(const cv::Mat& left_gray, const cv::Mat& right_gray, double theta1_rad, double plane_height_m,
                    int& overexposed) const;
  PipeResult locate_in(const cv::Mat& left_gray, const cv::Mat& right_gray, double theta1_rad, double plane_height_m,
                       bool size_search, const BandScanConfig& scan, EdgeFallback single_edges, int& overexposed) const;
  // The stereo stage on one reading of both images' band scans; with
  // `single_edges` not none, the single-edge fallback when no band pair is a pipe;
  // centre lines with points on fewer than `min_line_density` of their rows
  // are no bands.
  PipeResult locate_scans(const BandScan (&scans)[2], const cv::Mat* const (&imgs)[2], double theta1_rad,
                          double plane_height_m, EdgeFallback single_edges, double min_line_density) const;
  // Lines with fewer points than `min_density` of the scanned rows they span are dropped.
  void fit_lines(const std::vector<Vec2>& ideal, std::vector<Line2>& lines, int max_lines, double min_density = 0.0) const;
  void mark_open_ends(const BandScan& scan, const cv::Mat& img, const BandScan& thresholds,
                      std::vector<Line2>& lines) const;
  static void set_darkness(const BandScan& scan, std::vector<Line2>& lines);
  // A band's width along its centre line, w0 + w1 y (observed rows); false
  // with fewer than two points.
  static bool width_along(const BandScan& scan, const Line2& line, double& w0, double& w1);
  // The single-edge fallback's pseudo band points in the other image: each
  // edge moved by half the width the good line has at its row, times the
  // gain from the good image's width to the other's (linear from the good
  // line's top to its bottom).
  // With `keep`, only the points whose (observed) centre it keeps.
  void edge_band_points(const Line2& line, const std::vector<EdgePoint>& edges, const cv::Mat& bad_img, double w0,
                        double w1, const double (&gain)[2], std::vector<BandPoint>& out,
                        std::vector<double>& hidden_step,
                        const std::function<bool(const Vec2&)>* keep = nullptr) const;
  bool dark_along_axis(const cv::Mat& left, const cv::Mat& right, const BandScan& scan_left, const BandScan& scan_right,
                       const LineFit& axis1, double level_share) const;
  bool evaluate(const std::vector<Vec2>& ideal_l, const std::vector<Vec2>& ideal_r, const BandScan& scan_l,
                const BandScan& scan_r, const Line2& ll, const Line2& lr, double theta1_rad, double plane_height_m, int per_image,
                Candidate& out) const;
  bool triangulate_ideal(const Vec2& l, const Vec2& r, Vec3& p1) const;
  // Where the other image sees the centre of a pipe of the job's diameter
  // that image `good` sees at ideal pixel g, w px wide: its depth from the
  // width (times depth_scale), then the other camera's projection (ideal
  // pixels).
  // With w_other, also the width it has there.
  bool seen_in_other(int good, const Vec2& g, double w, double depth_scale, Vec2& out, double* w_other) const;
  double expected_row_width(const Vec3& p1, const Vec3& axis1, double slope, int side) const;
  bool in_region(const Vec3& p1) const;

  StereoModel model_;
  PipeLocatorConfig cfg_;
  Mat34 P_left_, P_right_;
  Eigen::Matrix3d F_;
  Vec3 centre_left_, centre_right_;
  // Per camera, the inverse of P's left 3x3: a pixel's ray direction (when
  // ray_ok_, P being a camera's).
  Eigen::Matrix3d ray_of_pixel_[2];
  bool ray_ok_[2] = {false, false};
  LineTriangulator by_planes_;  // the stereo points of a band pair (dlt and refined models)
  // Per camera, the largest distance between an observed pixel and its ideal
  // one over the image and 100 px around it (+1 px): a cheap test on the
  // observed pixel that can only pass points the ideal one would.
  double max_distortion_px_[2] = {0.0, 0.0};
  WidthTable widths_left_;
  WidthTable widths_right_;
  WidthTable wide_left_;   // the size search's (PipeLocatorConfig::size_search)
  WidthTable wide_right_;
};

}  // namespace tdh::vision
