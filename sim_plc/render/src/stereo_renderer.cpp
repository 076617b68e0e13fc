#include "tdh/sim/stereo_renderer.hpp"

#include "tdh/vision/frames.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <random>

namespace tdh::sim {

namespace {

using vision::PinholeCamera;

// Something with an axis and a width, in {1}, ready to draw.
struct Tube {
  Vec3 a1;
  Vec3 b1;
  double half_width_m;
  double albedo;
  bool round;
  Vec3 side1;  // flat bars: the direction across the bar in {1}
  double depth_m = 0.0;
};

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// Clips the segment a + s (b - a), s in [0, 1], given in camera coordinates, to
// the half-spaces alpha + beta s >= 0 of the near plane and the widened view
// frustum. Returns false when nothing is left.
bool clip_to_view(const PinholeCamera& cam, const vision::ImageSize& img, const Vec3& a, const Vec3& b,
                  double margin_norm, double& s0, double& s1) {
  const Vec3 d = b - a;
  const double xl = (-0.5 - cam.cx) / cam.fx - margin_norm;
  const double xr = (img.width - 0.5 - cam.cx) / cam.fx + margin_norm;
  const double yt = (-0.5 - cam.cy) / cam.fy - margin_norm;
  const double yb = (img.height - 0.5 - cam.cy) / cam.fy + margin_norm;
  // Each row: alpha, beta of one constraint.
  const double cons[5][2] = {
      {a.z() - 0.05, d.z()},
      {a.x() - xl * a.z(), d.x() - xl * d.z()},
      {xr * a.z() - a.x(), xr * d.z() - d.x()},
      {a.y() - yt * a.z(), d.y() - yt * d.z()},
      {yb * a.z() - a.y(), yb * d.z() - d.y()},
  };
  s0 = 0.0;
  s1 = 1.0;
  for (const auto& c : cons) {
    const double alpha = c[0];
    const double beta = c[1];
    if (std::abs(beta) < 1e-15) {
      if (alpha < 0.0) return false;
      continue;
    }
    const double s = -alpha / beta;
    if (beta > 0.0) {
      s0 = std::max(s0, s);
    } else {
      s1 = std::min(s1, s);
    }
  }
  return s1 > s0;
}

struct Sample {
  Vec2 c;          // projected axis point, observed pixels
  double hw;       // half-width, px
  Vec2 side_img;   // image direction of the +side
  double ns, nv;   // light . side, light . towards-camera
};

class Painter {
 public:
  Painter(const PinholeCamera& cam, const vision::ImageSize& size, const StereoRenderer::CameraCache& cache,
          cv::Mat& img, const Vec3& light1)
      : cam_(cam), size_(size), cache_(cache), img_(img), light1_(light1), centre1_(cam.centre_torso()) {}

  void tube(const Tube& t) {
    const Vec3 a = cam_.to_camera(t.a1);
    const Vec3 b = cam_.to_camera(t.b1);
    double s0 = 0.0, s1 = 1.0;
    if (!clip_to_view(cam_, size_, a, b, 0.12, s0, s1)) return;
    const Vec3 p0 = t.a1 + s0 * (t.b1 - t.a1);
    const Vec3 p1 = t.a1 + s1 * (t.b1 - t.a1);
    const auto u0 = vision::project_undistorted(cam_, p0);
    const auto u1 = vision::project_undistorted(cam_, p1);
    if (!u0 || !u1) return;
    // A sample every 4 px: the chord of a distorted silhouette between samples
    // departs from the true curve by far less than 0.01 px.
    const int n = std::clamp(static_cast<int>(std::ceil((*u1 - *u0).norm() / 4.0)), 1, 400);
    const Vec3 axis = (t.b1 - t.a1).normalized();
    samples_.clear();
    for (int i = 0; i <= n; ++i) {
      const Vec3 p = p0 + (static_cast<double>(i) / n) * (p1 - p0);
      const Vec3 to_cam = (centre1_ - p).normalized();
      Vec3 side = t.round ? axis.cross(to_cam) : t.side1;
      if (side.norm() < 1e-9) return;
      side.normalize();
      const auto c = vision::project(cam_, p);
      const auto sp = vision::project(cam_, p + t.half_width_m * side);
      const auto sm = vision::project(cam_, p - t.half_width_m * side);
      if (!c || !sp || !sm) return;
      Sample s;
      s.c = *c;
      s.hw = 0.5 * (*sp - *sm).norm();
      s.side_img = *sp - *sm;
      s.ns = side.dot(light1_);
      s.nv = to_cam.dot(light1_);
      samples_.push_back(s);
    }
    for (int i = 0; i < n; ++i) segment(samples_[i], samples_[i + 1], t, i == n - 1);
  }

  void led(const Vec3& p1, double radius_m, double peak_dn, double bloom_dn) {
    const auto c = vision::project(cam_, p1);
    if (!c) return;
    const double z = cam_.to_camera(p1).z();
    const double r = cam_.fx * radius_m / z;
    const double sigma = std::max(1.2, r);
    const double reach = r + 4.0 * sigma;
    const int x0 = std::max(0, static_cast<int>(std::floor(c->x() - reach)));
    const int x1 = std::min(size_.width - 1, static_cast<int>(std::ceil(c->x() + reach)));
    const int y0 = std::max(0, static_cast<int>(std::floor(c->y() - reach)));
    const int y1 = std::min(size_.height - 1, static_cast<int>(std::ceil(c->y() + reach)));
    const double inv2s2 = 1.0 / (2.0 * sigma * sigma);
    for (int y = y0; y <= y1; ++y) {
      std::uint8_t* row = img_.ptr<std::uint8_t>(y);
      const float* gain = cache_.gain.data() + static_cast<std::size_t>(y) * size_.width;
      for (int x = x0; x <= x1; ++x) {
        const double dx = x - c->x();
        const double dy = y - c->y();
        const double d2 = dx * dx + dy * dy;
        const double d = std::sqrt(d2);
        const double core = std::clamp(r - d + 0.5, 0.0, 1.0);
        const double v = (peak_dn * core + bloom_dn * std::exp(-d2 * inv2s2)) * gain[x];
        row[x] = static_cast<std::uint8_t>(std::min(255.0, row[x] + v + 0.5));
      }
    }
  }

 private:
  void segment(const Sample& s0, const Sample& s1, const Tube& t, bool last) {
    const Vec2 dir = s1.c - s0.c;
    const double len2 = dir.squaredNorm();
    if (len2 < 1e-12) return;
    const double inv_len = 1.0 / std::sqrt(len2);
    const Vec2 nrm(-dir.y() * inv_len, dir.x() * inv_len);
    const double side_sign = s0.side_img.dot(nrm) >= 0.0 ? 1.0 : -1.0;
    const double reach = std::max(s0.hw, s1.hw) + 1.5;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min(s0.c.x(), s1.c.x()) - reach)));
    const int x1 = std::min(size_.width - 1, static_cast<int>(std::ceil(std::max(s0.c.x(), s1.c.x()) + reach)));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min(s0.c.y(), s1.c.y()) - reach)));
    const int y1 = std::min(size_.height - 1, static_cast<int>(std::ceil(std::max(s0.c.y(), s1.c.y()) + reach)));
    if (x0 > x1 || y0 > y1) return;
    const double ambient = 0.55;
    const double diffuse = 0.55;
    const double flat_shade = t.albedo * 255.0 * (ambient + diffuse * std::max(0.0, s0.nv));
    const double t_max = last ? 1.0 + 1e-9 : 1.0;
    const double hw_max = std::max(s0.hw, s1.hw) + 0.5;
    const double inv_len2 = 1.0 / len2;
    const double dtt = dir.x() * inv_len2;
    const double dhw = s1.hw - s0.hw;
    const float ns = static_cast<float>(s0.ns), nv = static_cast<float>(s0.nv);
    const double albedo_dn = t.albedo * 255.0;
    for (int y = y0; y <= y1; ++y) {
      std::uint8_t* row = img_.ptr<std::uint8_t>(y);
      const float* gain = cache_.gain.data() + static_cast<std::size_t>(y) * size_.width;
      const double dy = y - s0.c.y();
      // Along a row both tt and e are linear in x: only the columns where
      // 0 <= tt <= 1 and |e| <= the larger half-width are visited (the
      // bounding box of a steep segment is mostly outside it).
      double lo = x0 - 1.0, hi = x1 + 1.0;
      auto clamp_linear = [&](double alpha, double beta, double a_lo, double a_hi) {
        if (std::abs(beta) < 1e-12) {
          if (alpha < a_lo || alpha > a_hi) hi = lo - 1.0;
          return;
        }
        double u = (a_lo - alpha) / beta, v = (a_hi - alpha) / beta;
        if (u > v) std::swap(u, v);
        lo = std::max(lo, u);
        hi = std::min(hi, v);
      };
      clamp_linear((-s0.c.x() * dir.x() + dy * dir.y()) / len2, dir.x() / len2, 0.0, 1.0);
      clamp_linear(-s0.c.x() * nrm.x() + dy * nrm.y(), nrm.x(), -hw_max, hw_max);
      const int xa = std::max(x0, static_cast<int>(std::floor(lo)) - 1);
      const int xb = std::min(x1, static_cast<int>(std::ceil(hi)) + 1);
      // tt and e step linearly along the row.
      const double dx0 = xa - s0.c.x();
      double tt = (dx0 * dir.x() + dy * dir.y()) * inv_len2;
      double e = dx0 * nrm.x() + dy * nrm.y();
      // The half-width changes by well under a thousandth of itself across
      // one row of a segment: one reciprocal per row serves the shading.
      const double tt_mid = std::clamp(tt + 0.5 * (xb - xa) * dtt, 0.0, 1.0);
      const float lat_scale = static_cast<float>(side_sign / (s0.hw + tt_mid * dhw));
      for (int x = xa; x <= xb; ++x, tt += dtt, e += nrm.x()) {
        if (tt < 0.0 || tt >= t_max) continue;
        const double hw = s0.hw + tt * dhw;
        const double cov = std::clamp(hw - std::abs(e) + 0.5, 0.0, 1.0);
        if (cov <= 0.0) continue;
        double shade = flat_shade;
        if (t.round) {
          // Lambert shading across the cylinder, in float (a grey level needs no more).
          const float lat = std::clamp(static_cast<float>(e) * lat_scale, -1.0f, 1.0f);
          const float lit = lat * ns + std::sqrt(1.0f - lat * lat) * nv;
          shade = albedo_dn * (ambient + diffuse * std::max(0.0f, lit));
        }
        const double v = cov >= 1.0 ? shade * gain[x] : row[x] * (1.0 - cov) + shade * gain[x] * cov;
        row[x] = static_cast<std::uint8_t>(std::clamp(v + 0.5, 0.0, 255.0));
      }
    }
  }

  const PinholeCamera& cam_;
  const vision::ImageSize& size_;
  const StereoRenderer::CameraCache& cache_;
  cv::Mat& img_;
  Vec3 light1_;
  Vec3 centre1_;
  std::vector<Sample> samples_;
};

StereoRenderer::CameraCache make_cache(const vision::ImageSize& size, const PinholeCamera& cam,
                                       const RenderOptions& o) {
  StereoRenderer::CameraCache c;
  c.background.create(size.height, size.width, CV_8UC1);
  c.gain.resize(static_cast<std::size_t>(size.width) * size.height);
  const double rc2 = cam.cx * cam.cx + cam.cy * cam.cy;
  for (int y = 0; y < size.height; ++y) {
    std::uint8_t* row = c.background.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      const double dx = x - cam.cx;
      const double dy = y - cam.cy;
      const double g = 1.0 - o.vignetting * (dx * dx + dy * dy) / rc2;
      c.gain[static_cast<std::size_t>(y) * size.width + x] = static_cast<float>(g);
      // A backdrop brighter at the top (sky, derrick) with a faint low-frequency texture.
      const double level = o.background_dn * (0.9 + 0.15 * (1.0 - static_cast<double>(y) / size.height)) +
                           4.0 * std::sin(x / 37.0) * std::sin(y / 23.0);
      row[x] = static_cast<std::uint8_t>(std::clamp(level * g + 0.5, 0.0, 255.0));
    }
  }
  return c;
}

}  // namespace

std::vector<Bar> default_rig_clutter() {
  std::vector<Bar> bars;
  // The monkey board: a flat beam across the back of the view.
  bars.push_back({{-1.8, 2.75, 0.22}, {1.8, 2.75, 0.22}, 0.07, 0.22, false});
  // Its fingers, pointing towards the well between the racked pipes.
  for (double x = -1.5; x <= 1.51; x += 0.3) bars.push_back({{x, 2.75, 0.18}, {x, 2.45, 0.18}, 0.02, 0.35, true});
  return bars;
}

std::vector<ClutterPipe> default_racked_pipes() {
  std::vector<ClutterPipe> out;
  auto add = [&](double x, double y, double diameter, double albedo) {
    ClutterPipe c;
    c.segment.bottom_m = Vec3(x, y - 0.08, -3.0);
    c.segment.axis_dir = Vec3(0.0, 0.035, 1.0).normalized();  // leaning back into the fingers
    c.segment.length_m = 9.0;
    c.segment.diameter_m = diameter;
    c.segment.albedo = albedo;
    out.push_back(c);
  };
  // The fingerboard racks on both sides of the well: drill pipe as dark as
  // the target (further away, hence narrower in the image), lighter tubing.
  for (double x : {-2.4, -2.1, -1.8, 1.8, 2.1, 2.4}) {
    add(x, 3.0, 0.073, 0.12);
    add(x + 0.15, 3.25, 0.089, 0.35);
  }
  // Dark drill collars at the inner ends of the racks: wider than the pipe.
  add(-1.65, 3.45, 0.159, 0.12);
  add(1.65, 3.5, 0.159, 0.10);
  return out;
}

StereoRenderer::StereoRenderer(const World& world, RenderOptions options, unsigned seed)
    : world_(world), options_(options), seed_(seed), rig_clutter_(default_rig_clutter()) {
  left_cache_ = make_cache(world_.rig.image, world_.rig.left, options_);
  right_cache_ = make_cache(world_.rig.image, world_.rig.right, options_);
  // Sensor noise comes from one table drawn once; each frame reads it at an
  // offset derived from (seed, frame id, camera): as random as needed for
  // detection tests, and far cheaper than drawing 600k normals per pair.
  const std::size_t n = static_cast<std::size_t>(world_.rig.image.width) * world_.rig.image.height + 65536;
  noise_table_.resize(n);
  std::mt19937 rng(seed_);
  std::normal_distribution<double> nd(0.0, options_.noise_sigma_dn);
  for (auto& v : noise_table_) v = static_cast<std::int8_t>(std::clamp(std::lround(nd(rng)), -127L, 127L));
}

StereoPair StereoRenderer::render(const WorldState& state, std::uint64_t frame_id) const {
  StereoPair p;
  render(state, frame_id, p);
  return p;
}

void StereoRenderer::render(const WorldState& state, std::uint64_t frame_id, StereoPair& out) const {
  const std::uint64_t key = splitmix64(static_cast<std::uint64_t>(seed_) * 0x100000001B3ULL ^ frame_id);
  render_one(world_.rig.left, left_cache_, state, key, out.left);
  render_one(world_.rig.right, right_cache_, state, splitmix64(key), out.right);
}

void StereoRenderer::render_one(const vision::PinholeCamera& cam, const CameraCache& cache, const WorldState& state,
                                std::uint64_t noise_key, cv::Mat& img) const {
  const vision::ImageSize& size = world_.rig.image;
  if (img.rows != size.height || img.cols != size.width || img.type() != CV_8UC1) {
    img.create(size.height, size.width, CV_8UC1);
  }
  cache.background.copyTo(img);
  const double th1 = state.true_joints.theta1_rad;
  auto to1 = [th1](const Vec3& p0) { return vision::base_to_torso(th1, p0); };
  // Light from above, behind the cameras and a little to the left.
  const Vec3 light1 = to1(Vec3(-0.4, -0.5, 0.75).normalized());

  std::vector<Tube> tubes;
  auto add_pipe = [&](const PipeSegment& s) {
    tubes.push_back({to1(s.bottom_m), to1(s.top_m()), 0.5 * s.diameter_m, s.albedo, true, Vec3::Zero()});
  };
  for (const ClutterPipe& c : state.racked) add_pipe(c.segment);
  if (options_.draw_rig_clutter) {
    for (const Bar& b : rig_clutter_) {
      tubes.push_back({to1(b.a_m), to1(b.b_m), b.half_width_m, b.albedo, b.round, to1(Vec3::UnitZ())});
    }
  }
  if (state.led_tool_mounted) {
    // The dark plate behind the LEDs: from the gripper plane up, facing the cameras.
    const Vec3 g = state.true_gripper_p0;
    const LedTool& tool = world_.tool;
    tubes.push_back({to1(g), to1(g + Vec3(0, 0, tool.plate_height_m)), 0.5 * tool.plate_width_m, 0.06, false,
                     to1(Vec3::UnitX())});
  }
  for (const PipeState& p : state.pipes) {
    if (p.visible) add_pipe(p.segment);
  }
  for (Tube& t : tubes) t.depth_m = cam.to_camera(0.5 * (t.a1 + t.b1)).z();
  // Far to near; the stable sort keeps the plate behind a held pipe at equal depth.
  std::stable_sort(tubes.begin(), tubes.end(), [](const Tube& a, const Tube& b) { return a.depth_m > b.depth_m; });

  Painter painter(cam, size, cache, img, light1);
  for (const Tube& t : tubes) painter.tube(t);
  if (state.led_tool_mounted && state.leds_on) {
    for (const Vec3& p0 : state.true_led_points_m) {
      painter.led(to1(p0), world_.tool.led_radius_m, options_.led_peak_dn, options_.led_bloom_dn);
    }
  }

  if (options_.motion_blur_px >= 2.0) {
    const int k = static_cast<int>(std::lround(options_.motion_blur_px));
    cv::blur(img, img, cv::Size(k, 1));
  }
  if (options_.noise_sigma_dn > 0.0) {
    const std::size_t offset = noise_key % 65536;
    const std::int8_t* noise = noise_table_.data() + offset;
    for (int y = 0; y < size.height; ++y) {
      std::uint8_t* row = img.ptr<std::uint8_t>(y);
      const std::int8_t* nrow = noise + static_cast<std::size_t>(y) * size.width;
      for (int x = 0; x < size.width; ++x) {
        const int v = row[x] + nrow[x];
        row[x] = static_cast<std::uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
      }
    }
  }
}

}  // namespace tdh::sim
