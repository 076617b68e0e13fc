#pragma once
// The stereo camera simulator (DESIGN.md section 5): from the world state at a
// capture instant and the TRUE camera models (with distortion), renders both
// 8-bit mono images:
//   - the pipe as a shaded cylinder with an anti-aliased silhouette and its
//     perspective width;
//   - the LED tool as bright spots with bloom on its dark plate;
//   - the monkey board, its fingers and the racked pipes as clutter (some as
//     dark as the pipe, with other widths);
//   - sensor noise, vignetting and optional motion blur.
// Deterministic for (seed, frame id, state).
//
// Geometry is projected, not ray-traced: each object's axis is clipped to
// the view, sampled every few pixels and projected exactly (distortion
// included); the silhouette is then filled row by row between the samples:
// per row only the columns a segment covers, fully covered ones four at a
// time (SSE2), the anti-aliased edge columns with analytic edge coverage.
// A pair of the default world with its clutter costs about 2.3 ms of CPU
// (bench/camera, BM_RenderPipePair and BM_RenderLedPair: 2.1-2.4 ms with the
// shared 2-core machine lightly loaded, 3.0-3.3 ms when it is busy; before
// the row-wise fill 4.1-4.4 and 5.5-6.3 ms in the same runs).
//
// The cameras are rigid in {1} and turn with the torso: a point is drawn at
// project(camera, base_to_torso(theta1_true, p0)).
#include "tdh/sim/world.hpp"
#include "tdh/sim/world_state.hpp"

#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

namespace tdh::sim {

struct RenderOptions {
  double noise_sigma_dn = 2.0;       // sensor noise, 1 sigma, DN
  double vignetting = 0.25;          // relative light loss at the image corners
  double motion_blur_px = 0.0;       // horizontal box blur length; 0 = off
  double background_dn = 160.0;      // sky/derrick backdrop level at the image centre
  bool draw_rig_clutter = true;      // monkey board and fingers
  double led_peak_dn = 235.0;        // LED core level above the plate
  double led_bloom_dn = 60.0;        // bloom amplitude
};

// A flat or round bar in {0}, for the static clutter of the rig.
struct Bar {
  Vec3 a_m;
  Vec3 b_m;
  double half_width_m = 0.02;
  double albedo = 0.3;
  bool round = true;  // shaded as a cylinder; else flat
};

// The rig's static clutter in view of the cameras: the monkey board and its
// fingers, behind the workspace.
std::vector<Bar> default_rig_clutter();
// Racked pipes standing in the fingerboard behind the well: some as dark as
// the pipe (73 mm, far, hence narrower), some lighter, some wider (collars).
std::vector<ClutterPipe> default_racked_pipes();

struct StereoPair {
  cv::Mat left;   // CV_8UC1, rig.image size
  cv::Mat right;
};

class StereoRenderer {
 public:
  StereoRenderer(const World& world, RenderOptions options = {}, unsigned seed = 1);

  // Renders into `out` (reallocated only when its size or type differs).
  void render(const WorldState& state, std::uint64_t frame_id, StereoPair& out) const;
  StereoPair render(const WorldState& state, std::uint64_t frame_id) const;

  const World& world() const { return world_; }
  const RenderOptions& options() const { return options_; }

  struct CameraCache {
    cv::Mat background;          // CV_8UC1: backdrop with vignetting
    std::vector<float> gain;     // vignetting gain per pixel
  };

 private:
  void render_one(const vision::PinholeCamera& cam, const CameraCache& cache, const WorldState& state,
                  std::uint64_t noise_key, cv::Mat& img) const;

  World world_;
  RenderOptions options_;
  unsigned seed_;
  std::vector<Bar> rig_clutter_;
  CameraCache left_cache_;
  CameraCache right_cache_;
  std::vector<std::int8_t> noise_table_;
};

}  // namespace tdh::sim
