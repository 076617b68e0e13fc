#pragma once
// Synthetic calibration and validation data from the simulated world: what the
// vision box would record during the in-situ LED sweep (thesis 3.6.2, 5.1.2)
// and during the accuracy test over the areas R1/R2/R3 (thesis 5.2), with
// every noise source of DESIGN.md section 5 switchable.
//
// Calibration rows: pixels are the projection of the TRUE LED positions (true
// rig, arm sag, capture-time joints) plus detection noise and outliers; the
// positions written are the NOMINAL forward kinematics of the QUANTISED
// encoder values, because that is all the box knows.
// Validation rows: one LED at a known true position in {0} while the torso
// turns; the theta1 written is the quantised encoder sample, which timing
// jitter offsets from the torso angle at capture.
#include "tdh/sim/world.hpp"

#include <cstdint>
#include <string>
#include <limits>
#include <vector>

namespace tdh::sim {

struct SynthRow {
  Vec3 p0 = Vec3::Zero();  // what the box records in {0}: nominal FK (calibration) or truth (validation)
  double theta1_rad = 0.0; // encoder theta1 as recorded
  double d2_m = std::numeric_limits<double>::quiet_NaN();  // encoder d2 (sweep rows; NaN for validation)
  double theta3_rad = std::numeric_limits<double>::quiet_NaN();  // encoder theta3 (sweep rows)
  Vec2 left_px = Vec2::Zero();
  Vec2 right_px = Vec2::Zero();
  Vec3 true_p0 = Vec3::Zero();       // where the LED really was at capture
  double true_theta1_rad = 0.0;      // torso angle at capture
  int led = 0;                       // index into the tool's LEDs (0 for validation)
  bool outlier_left = false;         // detection replaced by a wrong one
  bool outlier_right = false;
};

struct SynthArea {
  std::string name;
  std::vector<SynthRow> rows;
};

struct SynthOptions {
  std::uint64_t seed = 1;
  // Joint rates during capture, which timing jitter turns into position error:
  // the sweep moves theta3 along each raster line, validation turns the torso.
  double sweep_theta3_rate_radps = 0.3;
  double validation_theta1_rate_radps = 0.3;
  // Wrong detections normally only hit the calibration sweep (many LEDs,
  // reflections on the plate); the validation LED is tracked (thesis 5.2).
  bool outliers_in_validation = false;
};

struct SynthData {
  std::vector<SynthRow> calib;    // sweep.samples rows (LED detections) for the solve
  std::vector<SynthRow> holdout;  // sweep.holdout_samples rows, between the calibration raster points
  std::vector<SynthArea> validation;  // one per validation area, samples_per_area rows each
  // Surveyed reference points (thesis 6.2.2): the tool held at the sweep's
  // reference poses, every LED's position measured by independent means
  // (p0 = truth plus the survey's noise), pixels and encoders as recorded.
  std::vector<SynthRow> reference;
  long dropped = 0;               // LED projections outside an image (not recorded)
};

// Deterministic for a given world and options.seed.
SynthData synthesize(const World& world, const SynthOptions& options);

// The k1 that moves an image corner by `edge_px` pixels (radially) for this
// camera, so scenarios can ask for "3 px of edge distortion".
double k1_for_corner_distortion(const vision::PinholeCamera& cam, const vision::ImageSize& image, double edge_px);

}  // namespace tdh::sim
