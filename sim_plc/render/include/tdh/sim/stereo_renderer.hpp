#pragma once
// The stereo camera simulator (DESIGN.md section 5): from the world state at a
// capture instant and the TRUE camera models (with distortion), renders both
// 8-bit mono images:
//   - the pipe as a shaded cylinder with an anti-aliased silhouette and its
//     perspective width;
//   - the LED tool as bright spots with bloom on its dark plate;
//   - the gripper marker (world.gripper_marker) as one such spot at the true
//     gripper's offset, among the tubes by depth (a nearer pipe hides it),
//     whenever the tool's LEDs are not lit;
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
#include <string>
#include <vector>

namespace tdh::sim {

// What a rig varies and the default world does not (DESIGN.md section 5):
// the deck behind the pipe, the pipe's finish, the light, rain. Every field
// is off by default, so the default world renders as it always has; the
// `render` section of a scenario (config/scenarios/field/*.yaml) turns them on.
enum class DeckTexture : std::uint8_t { plain, planks, grating };

// The drill floor seen behind the pipe: a plane z0 = height_m under the
// gripper plane, textured in {0} (it stays put while the torso turns).
struct DeckOptions {
  bool enabled = false;          // false: the sky/derrick backdrop of the default world
  double height_m = -1.5;        // z0 of the deck
  double level_dn = 150.0;       // deck level at the image centre, before the light
  DeckTexture texture = DeckTexture::plain;
  double plank_width_m = 0.20;   // planks run along y0, seams between them
  double seam_width_m = 0.012;
  double seam_level = 0.45;      // seam / plank
  double plank_spread = 0.08;    // plank-to-plank level variation, relative
  double grating_pitch_m = 0.035;  // grating bars along x0 (gaps between them)
  double grating_gap_m = 0.012;
  double gap_level = 0.35;       // gap / bar
  int stains = 0;                // dark oil stains, seeded
  double stain_level = 0.6;
  int painted_lines = 0;         // bright painted lines, seeded
  double paint_level = 1.4;
};

// The target pipe's look. A level relative to the deck replaces its albedo.
struct PipeFinish {
  double level_to_deck = 0.0;    // pipe level / deck level, about; 0: the pipe's own albedo
  double specular_dn = 0.0;      // peak of a narrow highlight along the lit side
  double tool_joint_length_m = 0.0;  // 0: no tool joint
  double tool_joint_height_m = 0.4;  // its lower end, along the axis above the gripper plane
  double tool_joint_scale = 1.3;     // its diameter / the pipe's
  int patches = 0;               // mud or rust patches along the pipe, seeded per pipe
  double patch_level = 2.5;      // patch albedo / pipe albedo (mud lighter, rust less so)
};

struct LightOptions {
  double gradient = 0.0;         // gain 1 -/+ gradient from the left to the right edge (low sun)
  double shadow_factor = 1.0;    // the mast's hard shadow: light left inside it; 1: none
  double shadow_width_m = 0.35;  // on the deck, a band in {0} ...
  double shadow_angle_deg = 30.0;  // ... whose direction is this far from the x0 axis ...
  double shadow_offset_m = 2.0;    // ... through (0, offset) on the deck
  bool night = false;            // floodlight: dark corners, a hot spot
  double night_base = 0.35;      // light left far from the hot spot
  double hot_spot_gain = 1.25;   // light at the hot spot's centre
  Vec2 hot_spot{0.45, 0.40};     // its centre, as fractions of the image width and height
  double hot_spot_radius = 0.35; // its 1/e radius, as a fraction of the image width
  // The sun's cast shadows on the deck: every pipe, stand and bar above it
  // throws a dark strip away from the sun, its edges sharp at the caster and
  // blurred with the distance from it (the sun's disc). They cross the bands
  // of other pipes and meet the pipe where it reaches the deck.
  double sun_shadow_factor = 1.0;   // light left in a cast shadow; 1: no sun shadows
  double sun_elevation_deg = 40.0;  // above the deck
  double sun_azimuth_deg = 0.0;     // towards the sun in {0}, from +x0 towards +y0 (the cameras look along +y0)
  double sun_diameter_deg = 0.53;   // the sun's disc: the penumbra's growth with the distance from the caster
  double exposure_amplitude = 0.0;  // auto-exposure: gain 1 + a sin(2 pi t / period), per camera phase
  double exposure_period_s = 5.0;
  double frame_rate_hz = 30.0;   // frame id -> time, for the exposure swing
};

struct RainOptions {
  int streaks = 0;               // bright slanted streaks per image
  double level_dn = 35.0;        // their peak over what they cross
};

struct RenderOptions {
  double noise_sigma_dn = 2.0;       // sensor noise, 1 sigma, DN
  double vignetting = 0.25;          // relative light loss at the image corners
  double motion_blur_px = 0.0;       // horizontal box blur length; 0 = off
  double background_dn = 160.0;      // sky/derrick backdrop level at the image centre
  bool draw_rig_clutter = true;      // monkey board and fingers
  double led_peak_dn = 235.0;        // LED core level above the plate
  double led_bloom_dn = 60.0;        // bloom amplitude
  DeckOptions deck;
  PipeFinish finish;
  LightOptions light;
  RainOptions rain;

  bool field_effects() const;        // anything beyond the default world's look
};

// The `render` section of a scenario file (absent: the defaults above);
// ConfigError names the file and the key.
RenderOptions load_render_options(const std::string& scenario_file);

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
    // With a deck: the deck point behind each pixel in {1} (x1, z1; the deck
    // is the plane y1 = -height), its footprint (m per px), and the static light.
    std::vector<float> deck_x1, deck_z1, deck_footprint;
    std::vector<float> light;    // gradient and night, per pixel (empty: 1)
  };

 private:
  void render_one(const vision::PinholeCamera& cam, const CameraCache& cache, const WorldState& state,
                  std::uint64_t noise_key, std::uint64_t frame_id, int camera, cv::Mat& img) const;
  // A shadow caster above the deck, in {0}: its axis from a (at or above
  // the deck) along the unit direction d for len metres, radius r.
  struct Caster {
    Vec3 a, d;
    double len, r;
  };
  void paint_deck(const CameraCache& cache, double theta1_rad, const std::vector<Caster>& casters, cv::Mat& img) const;
  void apply_light(const CameraCache& cache, double theta1_rad, std::uint64_t frame_id, int camera, cv::Mat& img) const;
  void add_rain(std::uint64_t key, cv::Mat& img) const;

  World world_;
  RenderOptions options_;
  unsigned seed_;
  std::vector<Bar> rig_clutter_;
  CameraCache left_cache_;
  CameraCache right_cache_;
  std::vector<std::int8_t> noise_table_;
  std::vector<Vec3> stains_;       // deck stains: x0, y0, radius (m)
  std::vector<Vec3> paint_lines_;  // painted lines: along (0: y0, 1: x0), offset, width (m)
};

}  // namespace tdh::sim
