#pragma once
// The box's auto-exposure of a GigE Vision pair: one exposure time and gain
// for both cameras (the stereo pair sees the same pipe at the same grey
// levels, and the detector's "equally dark in both images" cue keeps
// holding), steered so that the deck's grey level, the median of the image
// (the deck fills most of the view), sits at a target, without clipping the
// highlights. Thesis 1.4: the light on a rig changes from floodlit night to
// low sun on wet steel, beyond what one fixed exposure covers.
//
// The sensor is linear: the level scales with exposure_us * 10^(gain/20).
// A change multiplies that by target / level, bounded by max_step, and is
// spent on exposure time first (less noise) and on gain once the exposure is
// at its longest; going darker, gain is taken back first. Only images taken
// with the settings last asked for are judged (the driver tags each image
// with the settings read back from the camera), and changes are at least
// interval_s apart, so the loop never acts on an image that does not show
// its last step yet.
//
// The deck's level alone can leave a pipe too faint to find: a light pipe
// (new, painted, wet) on a dark deck, or a dark deck under a bright sky
// that holds the median up. So the pipe's own level counts too: when the
// detector found the pipe in this pair and its band stands out from the
// deck beside it by less than min_pipe_contrast_dn, the pair is made
// brighter (the contrast grows with it, the sensor being linear), up to
// max_level_dn for the deck; and a step darker towards the deck's target is
// cut short where it would take the pipe's contrast under that floor.
#include <optional>
#include <string>

namespace tdh::drivers::camera {

struct AutoExposureConfig {
  bool enabled = false;
  double target_level_dn = 110.0;  // the deck's median grey level aimed at
  double tolerance_dn = 15.0;      // no change while within target +- this
  double max_saturated = 0.02;     // more samples at >= 250 DN than this share: darker
  double min_exposure_us = 100.0;
  double max_exposure_us = 20000.0;
  double max_gain_db = 0.0;        // 0: exposure time only
  double max_step = 2.0;           // one change multiplies the brightness by at most this (or divides)
  double interval_s = 0.2;         // at least this between two changes
  // The pipe's band against the deck beside it (the detector's contrast):
  // below this, brighter, though the deck goes over its target (0: off).
  double min_pipe_contrast_dn = 20.0;
  double max_level_dn = 200.0;     // ... but the deck's level never above this
  // A camera that does not take the asked settings (rounded, clamped) for
  // this long: the loop carries on from what the images show it took.
  double settle_timeout_s = 1.0;
};

struct ExposureSetting {
  double exposure_us = 0.0;
  double gain_db = 0.0;
  bool operator==(const ExposureSetting&) const = default;
};

// One frame pair's measure.
struct ExposureMeasure {
  double capture_time_s = 0.0;
  // The settings each camera took its image with (read back from it).
  ExposureSetting left, right;
  double level_dn[2] = {0.0, 0.0};   // median grey level of each image
  double saturated[2] = {0.0, 0.0};  // share of samples at >= 250 DN
  double pipe_contrast_dn = -1.0;    // the found pipe's band against the deck; < 0: no pipe found
};

class AutoExposure {
 public:
  AutoExposure(AutoExposureConfig cfg, ExposureSetting start);
  // The change to make after this frame pair, if any.
  std::optional<ExposureSetting> update(const ExposureMeasure& m);
  const ExposureSetting& setting() const { return cur_; }
  // Why the last update() made no change (for the journal and tests):
  // "disabled", "settling", "rate", "on target", "at limit", "clipped",
  // "pipe contrast" (darker would take the pipe under min_pipe_contrast_dn).
  const std::string& holding() const { return holding_; }
  // The pair's level and saturation the last judged frame showed.
  double last_level_dn() const { return last_level_; }
  const AutoExposureConfig& config() const { return cfg_; }

 private:
  AutoExposureConfig cfg_;
  ExposureSetting cur_;
  double asked_s_ = -1e9;   // capture time of the frame that led to the last change
  double mismatch_since_s_ = -1.0;
  double last_level_ = 0.0;
  std::string holding_;
};

}  // namespace tdh::drivers::camera
