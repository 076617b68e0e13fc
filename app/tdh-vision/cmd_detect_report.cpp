// `tdh-vision detect-report`: how the pipe detector holds in the field. For
// every scenario given (config/scenarios/field/*.yaml: the pipe's finish,
// the light, the deck, rain, blur, the pipe size), renders pairs of random
// workspace poses and clutter-only pairs with the true model, runs the pipe
// locator on them (one thread) and prints one Markdown row per condition:
// found share, grab-point error, false pipes, time per pair. With --out it
// writes DIR/README.md and example overlays (band edges, the fitted axis in
// both images, the grab point and the truth).
//   tdh-vision detect-report --scenario config/scenarios/field/*.yaml --out docs/detection
#include "subcommand.hpp"

#include "tdh/config/atomic_file.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/service/service_config.hpp"
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/stereo_renderer.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/vision/pipe_locator.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <sstream>

namespace {

namespace fs = std::filesystem;
using namespace tdh;
using sim::Vec3;
using vision::Vec2;

struct Options {
  std::vector<std::string> scenarios;
  std::string out;
  int pairs = 100;
  int clutter = 25;
  int examples = 2;
  unsigned seed = 2026;
  bool json = false;
  bool png = false;  // lossless examples (JPEG by default: a fraction of the size in the repository)
  std::string dump;  // write every pose's pair here (NAME_I_left.pgm, NAME_I_right.pgm)
  bool each = false;  // one line per pose on stderr: the outcome, its reason, the contrast and the error
  std::string config;  // the box's vision.yaml: its detect.pipe settings in place of the defaults
  vision::PipeLocatorConfig pipe;  // the locator's settings (the job's diameter is each scenario's)
};

// What one condition is judged on; the targets apply to `eligible` poses:
// the pipe in view of both cameras with at least 15 DN of contrast beside it.
struct Condition {
  std::string name, file, comment;
  double pipe_diameter_m = 0.073, job_diameter_m = 0.073;
  int poses = 0, eligible = 0, found = 0, found_eligible = 0;
  int other_size = 0;  // refused as a pipe of another diameter, naming both
  int clutter_frames = 0, false_pipes = 0, wrong = 0;
  double sum_err = 0.0, max_err = 0.0;
  std::vector<double> ms;
  std::map<std::string, int> misses;  // reason -> count, eligible poses only
  std::vector<std::string> example_files;
  double contrast_min = 1e9, contrast_max = 0.0;
};

constexpr double kWrongM = 0.015;  // a found grab point further off than this is wrong

vision::StereoModel true_model(const sim::World& w) {
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = w.rig.image;
  m.left = w.rig.left;
  m.right = w.rig.right;
  return m;
}

sim::PipeState hanging_pipe(double x0, double y0, double tilt_x, double tilt_y, double diameter, std::uint32_t id) {
  sim::PipeState p;
  p.segment.axis_dir = Vec3(std::tan(tilt_x), std::tan(tilt_y), 1.0).normalized();
  p.segment.length_m = 8.0;
  p.segment.diameter_m = diameter;
  p.segment.bottom_m = Vec3(x0, y0, 0.0) - 3.0 / p.segment.axis_dir.z() * p.segment.axis_dir;
  p.grab_point_m = Vec3(x0, y0, 0.0);
  p.id = id;
  return p;
}

// Pixel value at (x, y), or -1 outside the image.
int at(const cv::Mat& img, double x, double y) {
  const int xi = static_cast<int>(std::lround(x)), yi = static_cast<int>(std::lround(y));
  if (xi < 0 || yi < 0 || xi >= img.cols || yi >= img.rows) return -1;
  return img.at<std::uint8_t>(yi, xi);
}

// The band-to-deck contrast the truth gives: along the pipe's visible axis,
// the lower of the levels 4 px outside either silhouette edge minus the
// level on the axis; the median over the axis, the lower of the two images.
double truth_contrast(const sim::StereoPair& img, const sim::World& w, const sim::PipeState& p, double theta1) {
  double worst = 1e9;
  for (int side = 0; side < 2; ++side) {
    const vision::PinholeCamera& cam = side == 0 ? w.rig.left : w.rig.right;
    const cv::Mat& im = side == 0 ? img.left : img.right;
    std::vector<double> c;
    for (double t = -1.0; t <= 1.0; t += 0.05) {
      const Vec3 p0 = p.grab_point_m + t * p.segment.axis_dir;
      const Vec3 p1 = vision::base_to_torso(theta1, p0);
      const auto m = vision::project(cam, p1);
      const auto e = vision::project(cam, vision::base_to_torso(theta1, p0 + Vec3(0.5 * p.segment.diameter_m, 0, 0)));
      if (!m || !e) continue;
      const double hw = std::abs(e->x() - m->x());
      const int v = at(im, m->x(), m->y()), a = at(im, m->x() - hw - 4, m->y()), b = at(im, m->x() + hw + 4, m->y());
      if (v < 0 || a < 0 || b < 0) continue;
      c.push_back(std::min(a, b) - v);
    }
    if (c.size() < 5) return 0.0;
    std::nth_element(c.begin(), c.begin() + static_cast<long>(c.size() / 2), c.end());
    worst = std::min(worst, c[c.size() / 2]);
  }
  return worst;
}

// Left and right side by side at half size, in colour, with the band edges
// the scan found (red), the fitted axis (green), the grab point (yellow) and
// the true grab point (blue cross).
cv::Mat overlay(const sim::StereoPair& img, const vision::PipeLocator& loc, const vision::PipeResult& r,
                const sim::World& w, const sim::PipeState* truth, double theta1) {
  cv::Mat both;
  cv::Mat halves[2];
  for (int side = 0; side < 2; ++side) {
    const cv::Mat& im = side == 0 ? img.left : img.right;
    cv::Mat c;
    cv::cvtColor(im, c, cv::COLOR_GRAY2BGR);
    const vision::BandScan scan = vision::scan_dark_bands(im, side == 0 ? loc.widths_left() : loc.widths_right(), loc.config().scan);
    for (const vision::BandPoint& b : scan.points) {
      for (double s : {-0.5, 0.5}) {
        const cv::Point q(static_cast<int>(std::lround(b.centre_px.x() + s * b.width_px)), static_cast<int>(b.centre_px.y()));
        cv::circle(c, q, 1, cv::Scalar(0, 0, 255), cv::FILLED);
      }
    }
    const vision::PinholeCamera& cam = side == 0 ? w.rig.left : w.rig.right;
    auto px = [&](const Vec3& p0) -> std::optional<cv::Point> {
      const auto m = vision::project(cam, vision::base_to_torso(theta1, p0));
      if (!m) return std::nullopt;
      return cv::Point(static_cast<int>(std::lround(m->x())), static_cast<int>(std::lround(m->y())));
    };
    if (r.found() || r.status == vision::PipeStatus::low_confidence) {
      const auto a = px(r.axis_point_m - 1.5 * r.axis_direction), b = px(r.axis_point_m + 1.5 * r.axis_direction);
      if (a && b) cv::line(c, *a, *b, cv::Scalar(0, 220, 0), 1, cv::LINE_AA);
      if (const auto g = px(r.grab_point_m)) cv::circle(c, *g, 6, cv::Scalar(0, 230, 255), 2, cv::LINE_AA);
    }
    if (truth) {
      if (const auto g = px(truth->grab_point_m)) cv::drawMarker(c, *g, cv::Scalar(255, 128, 0), cv::MARKER_CROSS, 14, 1);
    }
    cv::resize(c, halves[side], cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  }
  cv::hconcat(halves[0], halves[1], both);
  return both;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}

std::string first_comment(const std::string& file) {
  // The scenario's first comment line after "Field scenario: ".
  std::ifstream f(file);
  std::string line, text;
  while (std::getline(f, line)) {
    if (line.rfind("#", 0) != 0) break;
    std::string t = line.substr(1);
    if (!t.empty() && t[0] == ' ') t.erase(0, 1);
    if (t.rfind("Field scenario: ", 0) == 0) t.erase(0, 16);
    if (t.rfind("The default world's rig", 0) == 0) break;
    text += (text.empty() ? "" : " ") + t;
  }
  return text;
}

std::string fmt(const char* f, double v);

Condition run_condition(const std::string& file, const Options& o, const fs::path& out_dir) {
  Condition c;
  c.file = file;
  const sim::World world = sim::load_world(file);
  const sim::PipesScenario pipes = sim::load_pipes(file);
  const sim::RenderOptions render = sim::load_render_options(file);
  c.name = world.name;
  c.comment = first_comment(file);
  c.pipe_diameter_m = pipes.pipe.diameter_m;
  c.job_diameter_m = pipes.pipe.diameter_m;
  {
    // The job's size, as vision.yaml would set it: detect.pipe.diameter_m.
    const auto root = config::YamlReader::load_file(file);
    if (auto d = root.optional_child("detect")) {
      if (auto p = d->optional_child("pipe")) c.job_diameter_m = p->get_or<double>("diameter_m", c.job_diameter_m, {0.02, 0.5});
    }
  }
  vision::PipeLocatorConfig cfg = o.pipe;
  cfg.pipe_diameter_m = c.job_diameter_m;
  const vision::PipeLocator locator(true_model(world), cfg);
  const sim::StereoRenderer renderer(world, render, world.seed);
  std::vector<sim::ClutterPipe> clutter = pipes.clutter.racked;
  for (const sim::ClutterPipe& p : sim::default_racked_pipes()) clutter.push_back(p);

  std::mt19937 rng(o.seed);
  const auto& area = world.validation.areas.back();
  std::uniform_real_distribution<double> ux(area.x_m[0], area.x_m[1]), uy(area.y_m[0], area.y_m[1]),
      ut1(world.validation.theta1_rad[0], world.validation.theta1_rad[1]), utilt(-0.05, 0.05), uc(-0.6, 0.3);
  const bool size_job = std::abs(c.pipe_diameter_m - c.job_diameter_m) > 1e-6;
  int examples_found = 0, examples_missed = 0;
  sim::StereoPair img;
  for (int i = 0; i < o.pairs; ++i) {
    const double theta1 = ut1(rng);
    const double x0 = ux(rng), y0 = uy(rng), tx = utilt(rng), ty = utilt(rng);
    const sim::PipeState pipe = hanging_pipe(x0, y0, tx, ty, c.pipe_diameter_m, static_cast<std::uint32_t>(i + 1));
    const Vec3 g1 = vision::base_to_torso(theta1, pipe.grab_point_m);
    const auto l = vision::project(world.rig.left, g1);
    const auto r = vision::project(world.rig.right, g1);
    if (!l || !r || !world.rig.image.contains(*l, 2.0) || !world.rig.image.contains(*r, 2.0)) {
      --i;  // not in view of both cameras: drawn again
      continue;
    }
    sim::WorldState s;
    s.true_joints.theta1_rad = theta1;
    s.pipes.push_back(pipe);
    s.racked = clutter;
    renderer.render(s, static_cast<std::uint64_t>(i), img);
    const auto t0 = std::chrono::steady_clock::now();
    const vision::PipeResult res = locator.locate(img.left, img.right, theta1, 0.0);
    c.ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    ++c.poses;
    const double contrast = truth_contrast(img, world, pipe, theta1);
    c.contrast_min = std::min(c.contrast_min, contrast);
    c.contrast_max = std::max(c.contrast_max, contrast);
    const bool eligible = contrast >= 15.0;
    c.eligible += eligible ? 1 : 0;
    if (res.found()) {
      const double e = (res.grab_point_m - pipe.grab_point_m).norm();
      ++c.found;
      if (e > kWrongM) ++c.wrong;
      if (!size_job) {
        if (eligible) ++c.found_eligible;
        if (eligible) {
          c.sum_err += e;
          c.max_err = std::max(c.max_err, e);
        }
      }
    } else {
      if (res.status == vision::PipeStatus::wrong_diameter) ++c.other_size;
      if (eligible && !size_job) {
        std::string why = res.reason.substr(0, res.reason.find(" ("));
        if (why.rfind("more than one plausible pipe", 0) == 0) why = "more than one plausible pipe";
        ++c.misses[why];
      }
    }
    if (!o.dump.empty()) {
      const std::string base = o.dump + "/" + c.name.substr(c.name.find('/') + 1) + "_" + std::to_string(i);
      cv::imwrite(base + "_left.pgm", img.left);
      cv::imwrite(base + "_right.pgm", img.right);
    }
    if (o.each) {
      // Where the true grab point is in both images, to find the pipe in a dumped pair.
      std::fprintf(stderr, "%s pose %d: %s, contrast %.0f DN, error %s, diameter %s, confidence %s, grab point at "
                   "(%.0f, %.0f) left, (%.0f, %.0f) right: %s\n", c.name.c_str(), i,
                   res.found() ? "found" : vision::to_string(res.status), contrast,
                   res.found() ? fmt("%.2f mm", 1e3 * (res.grab_point_m - pipe.grab_point_m).norm()).c_str() : "-",
                   res.diameter_m > 0.0 ? fmt("%.1f mm", 1e3 * res.diameter_m).c_str() : "-",
                   res.confidence > 0.0 ? fmt("%.3f", res.confidence).c_str() : "-", l->x(), l->y(), r->x(),
                   r->y(), res.reason.c_str());
    }
    const bool want = !out_dir.empty() && ((res.found() && examples_found < (o.examples + 1) / 2) ||
                                           (!res.found() && examples_missed < o.examples / 2));
    if (want) {
      const std::string base = c.name.substr(c.name.find('/') + 1);
      const std::string name = base + "_" + std::to_string(i) + (o.png ? ".png" : ".jpg");
      cv::imwrite((out_dir / name).string(), overlay(img, locator, res, world, &pipe, theta1), {cv::IMWRITE_JPEG_QUALITY, 85});
      c.example_files.push_back(name + "|" + (res.found() ? "found" : res.reason));
      (res.found() ? examples_found : examples_missed)++;
    }
  }
  for (int i = 0; i < o.clutter; ++i) {
    sim::WorldState s;
    s.true_joints.theta1_rad = uc(rng);
    s.racked = clutter;
    renderer.render(s, static_cast<std::uint64_t>(100000 + i), img);
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    ++c.clutter_frames;
    if (res.found()) ++c.false_pipes;
    if (o.each && res.found())
      std::fprintf(stderr, "%s clutter %d: a false pipe at (%.3f, %.3f)\n", c.name.c_str(), i, res.grab_point_m.x(),
                   res.grab_point_m.y());
  }
  return c;
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

std::string table(const std::vector<Condition>& cs) {
  std::ostringstream t;
  t << "| condition | pairs | eligible (>= 15 DN) | found | mean mm | max mm | wrong (> 15 mm) | false pipes / clutter frames | "
       "median ms | p99 ms | contrast DN | what the misses said |\n";
  t << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const Condition& c : cs) {
    const bool size_job = std::abs(c.pipe_diameter_m - c.job_diameter_m) > 1e-6;
    std::string misses;
    std::vector<std::pair<int, std::string>> m;
    for (const auto& [k, v] : c.misses) m.emplace_back(v, k);
    std::sort(m.rbegin(), m.rend());
    for (std::size_t i = 0; i < std::min<std::size_t>(2, m.size()); ++i) {
      misses += (misses.empty() ? "" : "; ") + std::to_string(m[i].first) + "x " + m[i].second;
    }
    t << "| " << c.name << " | " << c.poses << " | " << c.eligible << " | ";
    if (size_job) {
      t << "job " << fmt("%.1f", c.job_diameter_m * 1e3) << " mm, pipe " << fmt("%.1f", c.pipe_diameter_m * 1e3)
        << " mm: " << c.found << " found, " << c.other_size << " named as another size | - | - | ";
    } else {
      t << (c.eligible ? fmt("%.1f %%", 100.0 * c.found_eligible / c.eligible) : std::string("-")) << " | "
        << (c.found_eligible ? fmt("%.2f", 1e3 * c.sum_err / c.found_eligible) : std::string("-")) << " | "
        << (c.found_eligible ? fmt("%.2f", 1e3 * c.max_err) : std::string("-")) << " | ";
    }
    t << c.wrong << " | " << c.false_pipes << " / " << c.clutter_frames << " | " << fmt("%.2f", percentile(c.ms, 0.5)) << " | "
      << fmt("%.2f", percentile(c.ms, 0.99)) << " | " << fmt("%.0f", c.contrast_min) << "-" << fmt("%.0f", c.contrast_max)
      << " | " << (misses.empty() ? "-" : misses) << " |\n";
  }
  return t.str();
}

int run_report(Options o) {
  if (!o.config.empty()) {
    try {
      o.pipe = service::load_service_config(o.config).detect.pipe;
    } catch (const std::exception& e) {
      std::cerr << "tdh-vision detect-report: " << e.what() << "\n";
      return app::kExitUsage;
    }
  }
  fs::path out_dir;
  if (!o.out.empty()) {
    out_dir = o.out;
    std::error_code ec;
    fs::create_directories(out_dir, ec);
    if (ec) {
      std::cerr << "tdh-vision detect-report: cannot create " << o.out << ": " << ec.message() << "\n";
      return app::kExitUsage;
    }
    for (const auto& e : fs::directory_iterator(out_dir)) {
      if (e.path().extension() == ".jpg" || e.path().extension() == ".png") fs::remove(e.path(), ec);  // an earlier run's
    }
  }
  std::vector<Condition> cs;
  for (const std::string& f : o.scenarios) {
    try {
      cs.push_back(run_condition(f, o, out_dir));
    } catch (const std::exception& e) {
      std::cerr << "tdh-vision detect-report: " << e.what() << "\n";
      return app::kExitUsage;
    }
    std::fprintf(stderr, "%s: %d pairs\n", cs.back().name.c_str(), cs.back().poses);
  }
  int clutter = 0, false_pipes = 0;
  for (const Condition& c : cs) {
    clutter += c.clutter_frames;
    false_pipes += c.false_pipes;
  }
  const std::string tab = table(cs);
  if (o.json) {
    nlohmann::json j = nlohmann::json::array();
    for (const Condition& c : cs) {
      j.push_back({{"name", c.name},
                   {"pairs", c.poses},
                   {"eligible", c.eligible},
                   {"found", c.found},
                   {"found_eligible", c.found_eligible},
                   {"other_size", c.other_size},
                   {"wrong", c.wrong},
                   {"mean_error_m", c.found_eligible ? c.sum_err / c.found_eligible : 0.0},
                   {"max_error_m", c.max_err},
                   {"clutter_frames", c.clutter_frames},
                   {"false_pipes", c.false_pipes},
                   {"pipe_diameter_m", c.pipe_diameter_m},
                   {"job_diameter_m", c.job_diameter_m},
                   {"median_ms", percentile(c.ms, 0.5)},
                   {"p99_ms", percentile(c.ms, 0.99)}});
    }
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << tab << "\nfalse pipes on clutter-only frames: " << false_pipes << " of " << clutter << "\n";
  }
  if (out_dir.empty()) return app::kExitOk;
  std::ostringstream md;
  md << "# Pipe detection in the field\n\n"
        "Generated by `tdh-vision detect-report --pairs " << o.pairs << " --clutter " << o.clutter << " --out docs/detection "
        "--scenario config/scenarios/field/*.yaml` (the true model, one thread; times on the machine that ran it). "
        "Each condition renders random workspace poses of the pipe (grab point x0 in +-0.45 m, y0 1.5-2.0 m, "
        "tilt up to 0.05 rad, torso -27.8 to 5.6 deg) among the racked stands, and clutter-only pairs; its "
        "scenario file says what it varies.\n\n"
        "The detector keeps only relative cues (thesis 1.2.4): a band darker than the deck beside it on both sides "
        "(a local threshold finds it, its own level sets its edges, and a 12 DN contrast floor), of the width the model predicts for the configured "
        "diameter at that place, straight over many rows, matched along the epipolar lines and of the same 3-D "
        "diameter in both images. Clutter is told apart by its diameter, its place (the workspace) and the other "
        "image, never by how dark it is. A dark run with internal steps is read two ways, whole (a light pipe "
        "whose shading falls steeply to its dark limb) and split at its steps (a pipe beside a dark seam, bar or "
        "stand); the stereo stage tries the whole reading first. When neither finds a pipe, a light pass scans "
        "again with each local threshold at most 15 % below the deck (a light pipe beside a dark stand lies above "
        "a threshold set between the two), band pairs only. A centre line whose points bend away from it in parts "
        "(beyond their own noise) is two objects in line read as one, a pipe and a stand it crosses, never a pipe.\n\n"
        "*eligible*: poses where the pipe shows at least 15 DN of contrast against the deck beside it in both images "
        "(measured on the rendered pair at the true axis); found share and errors are over these. *wrong*: found "
        "with the grab point more than 15 mm off (all poses). Targets: at least 98 % found, mean at most 3 mm, max "
        "at most 15 mm, no false pipe on the clutter-only frames.\n\n";
  md << tab << "\nFalse pipes on clutter-only frames, all conditions: **" << false_pipes << " of " << clutter << "**.\n\n";
  md << "## Conditions and examples\n\nIn each example: left and right image at half size; red dots are the band "
        "edges the scan found, the green line the fitted axis, the yellow circle the grab point, the blue cross the "
        "true grab point.\n\n";
  for (const Condition& c : cs) {
    md << "### " << c.name << "\n\n" << c.comment << " (`" << fs::path(c.file).filename().string() << "`)\n\n";
    for (const std::string& e : c.example_files) {
      const std::string file = e.substr(0, e.find('|')), what = e.substr(e.find('|') + 1);
      md << "![" << c.name << "](" << file << ")\n\n*" << what << "*\n\n";
    }
  }
  try {
    config::write_file_atomic((out_dir / "README.md").string(), md.str());
  } catch (const std::exception& e) {
    std::cerr << "tdh-vision detect-report: " << e.what() << "\n";
    return app::kExitCommError;
  }
  return app::kExitOk;
}

const tdh::app::Subcommand reg{
    "detect-report", "Judge the pipe detector on the field scenarios: Markdown table and example overlays",
    [](CLI::App& sub) {
      auto o = std::make_shared<Options>();
      sub.add_option("--scenario", o->scenarios, "scenario files (config/scenarios/field/*.yaml)")->required()->check(CLI::ExistingFile);
      sub.add_option("--pairs", o->pairs, "workspace poses per condition")->check(CLI::Range(1, 100000));
      sub.add_option("--clutter", o->clutter, "clutter-only pairs per condition")->check(CLI::Range(0, 100000));
      sub.add_option("--examples", o->examples, "example overlays per condition (with --out)")->check(CLI::Range(0, 20));
      sub.add_option("--seed", o->seed, "pose seed");
      sub.add_option("--out", o->out, "write README.md and the example overlays here");
      sub.add_flag("--json", o->json, "print the figures as JSON instead of the table");
      sub.add_flag("--png", o->png, "write the examples as PNG (default JPEG)");
      sub.add_option("--config", o->config,
                     "the box's vision.yaml: judge its detect.pipe settings (the job's diameter stays each scenario's)")
          ->check(CLI::ExistingFile);
      sub.add_option("--dump", o->dump, "write every pose's rendered pair as PGM files into this directory");
      sub.add_flag("--each", o->each, "one line per pose on stderr: outcome, reason, contrast, error, the true grab point in both images");
      return [o] { return run_report(*o); };
    }};

}  // namespace
