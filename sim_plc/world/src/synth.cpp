#include "tdh/sim/synth.hpp"

#include "tdh/vision/frames.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace tdh::sim {

namespace {

double quantise(double v, double resolution) {
  return resolution > 0.0 ? std::round(v / resolution) * resolution : v;
}

class Noise {
 public:
  // Each data set draws from its own stream of the seed, so that changing the
  // size of one set does not change the others.
  Noise(const NoiseSpec& spec, std::uint64_t seed, std::uint32_t stream) : spec_(spec) {
    std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32), stream};
    rng_.seed(seq);
  }

  double jitter_s() { return spec_.timing_jitter_s > 0.0 ? normal_(rng_) * spec_.timing_jitter_s : 0.0; }

  // Detection noise, then (with the outlier probability) a wrong detection
  // 5-25 px away in a random direction: a reflection or a neighbouring LED.
  Vec2 detect(const Vec2& px, bool allow_outlier, bool& outlier) {
    Vec2 out = px;
    if (spec_.pixel_sigma_px > 0.0) out += Vec2(normal_(rng_), normal_(rng_)) * spec_.pixel_sigma_px;
    outlier = allow_outlier && spec_.outlier_fraction > 0.0 && uniform_(rng_) < spec_.outlier_fraction;
    if (outlier) {
      const double r = spec_.outlier_min_px + uniform_(rng_) * (spec_.outlier_max_px - spec_.outlier_min_px);
      const double a = uniform_(rng_) * 2.0 * M_PI;
      out += Vec2(std::cos(a), std::sin(a)) * r;
    }
    return out;
  }

  double uniform(double lo, double hi) { return lo + uniform_(rng_) * (hi - lo); }
  double normal() { return normal_(rng_); }

 private:
  NoiseSpec spec_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
};

struct Projected {
  bool visible = false;
  Vec2 left, right;
};

// A point in {0} seen with the torso at theta1: the cameras are rigid in {1}.
Projected project_both(const World& w, double theta1_rad, const Vec3& p0, double margin_px) {
  const Vec3 p1 = vision::base_to_torso(theta1_rad, p0);
  const auto l = vision::project(w.rig.left, p1);
  const auto r = vision::project(w.rig.right, p1);
  Projected out;
  if (!l || !r || !w.rig.image.contains(*l, margin_px) || !w.rig.image.contains(*r, margin_px)) return out;
  out.visible = true;
  out.left = *l;
  out.right = *r;
  return out;
}

// One raster over the sweep sector, d2 rows by theta3 columns, traversed as a
// snake (theta3 forward on even rows, backward on odd rows) like the robot's
// calibration program. `phase` in (0, 1) places the points inside each cell,
// so the holdout raster lies between the calibration points.
void sweep_raster(const World& w, const SynthOptions& opt, int rows_wanted, double phase, Noise& noise,
                  std::vector<SynthRow>& out, long& dropped) {
  const int leds = static_cast<int>(w.tool.led_heights_m.size());
  const int frames = (rows_wanted + leds - 1) / leds;
  if (frames <= 0) return;
  const int n_t3 = std::max(1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(frames)))));
  const int n_d2 = (frames + n_t3 - 1) / n_t3;
  const auto& s = w.sweep;
  const NoiseSpec& ns = w.noise;
  RobotSpec true_robot = w.robot;
  if (!ns.arm_sag) true_robot.arm_error.size_m = 0.0;
  const std::size_t first = out.size();
  int frame = 0;
  for (int i = 0; i < n_d2 && frame < frames; ++i) {
    const double d2 = s.d2_m[0] + (i + phase) / n_d2 * (s.d2_m[1] - s.d2_m[0]);
    const bool forward = i % 2 == 0;
    for (int jj = 0; jj < n_t3 && frame < frames; ++jj, ++frame) {
      const int j = forward ? jj : n_t3 - 1 - jj;
      const double t3 = s.theta3_rad[0] + (j + phase) / n_t3 * (s.theta3_rad[1] - s.theta3_rad[0]);
      // The encoders are sampled at q; the camera exposes dt later, while
      // theta3 keeps moving along the raster line.
      const Joints q{s.theta1_rad, d2, t3};
      const double dt = noise.jitter_s();
      const Joints q_capture{q.theta1_rad, q.d2_m,
                             q.theta3_rad + (forward ? 1.0 : -1.0) * opt.sweep_theta3_rate_radps * dt};
      const Joints q_encoder{quantise(q.theta1_rad, ns.encoder_theta_resolution_rad),
                             quantise(q.d2_m, ns.encoder_d2_resolution_m),
                             quantise(q.theta3_rad, ns.encoder_theta_resolution_rad)};
      const auto truth = true_led_points(true_robot, w.tool, q_capture);
      const auto nominal = nominal_led_points(w.robot, w.tool, q_encoder);
      for (int led = 0; led < leds; ++led) {
        if (static_cast<int>(out.size() - first) >= rows_wanted) return;
        const Projected px = project_both(w, q_capture.theta1_rad, truth[static_cast<std::size_t>(led)], 0.0);
        if (!px.visible) {
          ++dropped;
          continue;
        }
        SynthRow row;
        row.p0 = nominal[static_cast<std::size_t>(led)];
        row.theta1_rad = q_encoder.theta1_rad;
        row.d2_m = q_encoder.d2_m;
        row.theta3_rad = q_encoder.theta3_rad;
        row.true_p0 = truth[static_cast<std::size_t>(led)];
        row.true_theta1_rad = q_capture.theta1_rad;
        row.led = led;
        row.left_px = noise.detect(px.left, true, row.outlier_left);
        row.right_px = noise.detect(px.right, true, row.outlier_right);
        out.push_back(row);
      }
    }
  }
}

// The accuracy test of thesis 5.2: a single LED at a known position in the
// area while the torso turns; positions the cameras cannot see at the drawn
// torso angle are drawn again.
SynthArea validation_area(const World& w, const SynthOptions& opt, const ValidationArea& area, Noise& noise) {
  SynthArea out{area.name, {}};
  const auto& v = w.validation;
  const NoiseSpec& ns = w.noise;
  const long max_attempts = 200L * v.samples_per_area + 1000;
  long attempts = 0;
  while (static_cast<int>(out.rows.size()) < v.samples_per_area) {
    if (++attempts > max_attempts) {
      throw std::runtime_error("validation area " + area.name +
                               " is mostly outside the cameras' view over the theta1 range");
    }
    const Vec3 p0(noise.uniform(area.x_m[0], area.x_m[1]), noise.uniform(area.y_m[0], area.y_m[1]), v.led_height_m);
    const double theta1 = noise.uniform(v.theta1_rad[0], v.theta1_rad[1]);
    const double direction = noise.uniform(0.0, 1.0) < 0.5 ? -1.0 : 1.0;
    const double theta1_capture = theta1 + direction * opt.validation_theta1_rate_radps * noise.jitter_s();
    // 2 px margin: the tracker loses an LED touching the image border.
    const Projected px = project_both(w, theta1_capture, p0, 2.0);
    if (!px.visible) continue;
    SynthRow row;
    row.p0 = p0;
    row.theta1_rad = quantise(theta1, ns.encoder_theta_resolution_rad);
    row.true_p0 = p0;
    row.true_theta1_rad = theta1_capture;
    row.left_px = noise.detect(px.left, opt.outliers_in_validation, row.outlier_left);
    row.right_px = noise.detect(px.right, opt.outliers_in_validation, row.outlier_right);
    out.rows.push_back(row);
  }
  return out;
}

// The surveyed reference points: the robot stops at each taught pose (no
// motion blur, no timing error), the box records pixels and encoders, and
// every LED's position is surveyed with the survey's noise. The radial joint
// reaches each pose from the previous one, which sets the backlash's side.
void reference_points(const World& w, Noise& noise, std::vector<SynthRow>& out, long& dropped) {
  const NoiseSpec& ns = w.noise;
  RobotSpec true_robot = w.robot;
  if (!ns.arm_sag) true_robot.arm_error.size_m = 0.0;
  const double sigma = w.sweep.survey_sigma_m;
  double last_d2 = w.sweep.d2_m[0];  // the robot comes from the sweep's start
  for (const Joints& q : reference_poses(w.sweep)) {
    const double direction = q.d2_m >= last_d2 ? 1.0 : -1.0;
    last_d2 = q.d2_m;
    const Joints q_encoder{quantise(q.theta1_rad, ns.encoder_theta_resolution_rad),
                           quantise(q.d2_m, ns.encoder_d2_resolution_m),
                           quantise(q.theta3_rad, ns.encoder_theta_resolution_rad)};
    const auto truth = true_led_points(true_robot, w.tool, q, direction);
    for (std::size_t led = 0; led < truth.size(); ++led) {
      const Projected px = project_both(w, q.theta1_rad, truth[led], 0.0);
      if (!px.visible) {
        ++dropped;
        continue;
      }
      SynthRow row;
      row.p0 = truth[led];
      if (sigma > 0.0) {
        const double ex = noise.normal(), ey = noise.normal(), ez = noise.normal();
        row.p0 += Vec3(ex, ey, ez) * sigma;
      }
      row.theta1_rad = q_encoder.theta1_rad;
      row.d2_m = q_encoder.d2_m;
      row.theta3_rad = q_encoder.theta3_rad;
      row.true_p0 = truth[led];
      row.true_theta1_rad = q.theta1_rad;
      row.led = static_cast<int>(led);
      row.left_px = noise.detect(px.left, false, row.outlier_left);
      row.right_px = noise.detect(px.right, false, row.outlier_right);
      out.push_back(row);
    }
  }
}

}  // namespace

SynthData synthesize(const World& world, const SynthOptions& options) {
  SynthData data;
  Noise calib_noise(world.noise, options.seed, 0);
  Noise holdout_noise(world.noise, options.seed, 1);
  sweep_raster(world, options, world.sweep.samples, 0.25, calib_noise, data.calib, data.dropped);
  sweep_raster(world, options, world.sweep.holdout_samples, 0.75, holdout_noise, data.holdout, data.dropped);
  std::uint32_t stream = 2;
  for (const auto& area : world.validation.areas) {
    Noise n(world.noise, options.seed, stream++);
    data.validation.push_back(validation_area(world, options, area, n));
  }
  // Its own stream, after the areas': the other sets do not change with it.
  Noise survey_noise(world.noise, options.seed, 1000);
  reference_points(world, survey_noise, data.reference, data.dropped);
  return data;
}

double k1_for_corner_distortion(const vision::PinholeCamera& cam, const vision::ImageSize& image, double edge_px) {
  // Radial shift at normalised radius r is f k1 r^3 (k2 = 0); take the
  // farthest corner from the principal point.
  double r = 0.0;
  for (double x : {-0.5, image.width - 0.5}) {
    for (double y : {-0.5, image.height - 0.5}) {
      r = std::max(r, std::hypot((x - cam.cx) / cam.fx, (y - cam.cy) / cam.fy));
    }
  }
  const double f_px = 0.5 * (cam.fx + cam.fy);
  return edge_px / (f_px * r * r * r);
}

}  // namespace tdh::sim
