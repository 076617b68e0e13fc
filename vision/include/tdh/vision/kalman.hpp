#pragma once
// Constant-velocity Kalman filter on the grab point (x0, y0) in the gripper
// plane. The pipe hangs from the travelling block and sways, so its grab point
// moves smoothly; a white-noise-acceleration model (state: position and
// velocity) tracks it and, unlike the moving average the thesis suggests
// (thesis 5.2.6), can be predicted forward to the time the PLC will act on the
// set-point, cancelling the loop's own latency instead of adding to it.
//
// Measurements farther than a Mahalanobis gate from the prediction are
// rejected as outliers (a mis-detection, a racked pipe mistaken for the one
// being tripped); after a run of them the filter re-initialises on the new
// measurements, because then it is the track that is wrong (a new pipe).
//
// Time comes in as an argument (seconds on any monotonic clock).
#include "tdh/vision/frames.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <optional>

namespace tdh::vision {

struct GrabFilterConfig {
  double accel_sigma_mps2 = 2.0;        // white-noise acceleration (process noise), 1 sigma
  double meas_sigma_m = 0.003;          // grab-point measurement noise, 1 sigma per axis
  double initial_vel_sigma_mps = 0.5;   // velocity uncertainty at initialisation
  double gate_chi2 = 13.8;              // Mahalanobis^2 gate, 2 dof (13.8: 99.9 %)
  int max_consecutive_outliers = 5;     // then re-initialise on the measurement
  double max_gap_s = 0.5;               // no accepted measurement for longer: track lost
  double max_prediction_s = 0.2;        // never predict farther ahead than this
};

enum class FilterUpdate : std::uint8_t {
  initialised = 0,  // first measurement, or the track had been lost
  accepted,         // within the gate, fused
  rejected_outlier, // outside the gate, ignored
  reinitialised,    // too many outliers in a row: restarted on this measurement
  rejected_time,    // measurement older than the filter's state (out of order) or not finite
};
const char* to_string(FilterUpdate u);

struct GrabEstimate {
  Vec2 position_m = Vec2::Zero();
  Vec2 velocity_mps = Vec2::Zero();
  Eigen::Matrix2d position_cov_m2 = Eigen::Matrix2d::Zero();
  double time_s = 0.0;  // the time the estimate refers to
};

struct FilterDiagnostics {
  Vec2 last_raw_m = Vec2::Zero();      // the last measurement as given (accepted or not)
  double last_raw_time_s = 0.0;
  double last_mahalanobis2 = 0.0;
  FilterUpdate last_update = FilterUpdate::initialised;
  std::uint64_t accepted = 0;
  std::uint64_t rejected = 0;
  std::uint64_t reinitialisations = 0;
  int consecutive_outliers = 0;
};

class GrabPointFilter {
 public:
  explicit GrabPointFilter(GrabFilterConfig cfg = {});

  // Fuses a measurement of the grab point taken at time_s (the frame's capture time).
  FilterUpdate update(double time_s, const Vec2& measured_m);

  // The state predicted to time_s (the publish time plus the expected latency).
  // nullopt when there is no track, or it was lost (no accepted measurement
  // within max_gap_s of time_s). The horizon is clamped to max_prediction_s.
  std::optional<GrabEstimate> predict(double time_s) const;

  bool has_track() const { return initialised_; }
  void reset();
  const FilterDiagnostics& diagnostics() const { return diag_; }
  const GrabFilterConfig& config() const { return cfg_; }

 private:
  using Vec4 = Eigen::Vector4d;
  using Mat4x4 = Eigen::Matrix4d;
  void initialise(double time_s, const Vec2& z);
  void propagate(double dt_s, Vec4& x, Mat4x4& P) const;

  GrabFilterConfig cfg_;
  bool initialised_ = false;
  double time_s_ = 0.0;          // time of the state
  double last_accept_s_ = 0.0;   // time of the last accepted measurement
  Vec4 x_ = Vec4::Zero();        // x, y, vx, vy
  Mat4x4 P_ = Mat4x4::Zero();
  FilterDiagnostics diag_;
};

}  // namespace tdh::vision
