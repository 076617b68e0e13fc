// `tdh-calib report`: the accuracy report of thesis 5.2 for a data directory
// written by `tdh-calib synth`: Tables 5-3 to 5-6 (MAE per axis, mean and STD
// of the Euclidean distance, maximum errors; areas R1/R2/R3; without and with
// lens distortion correction) for DLT, SDLT, the weak-perspective (affine)
// model of thesis 6.1.6, the refined model and the oracle (the true rig
// triangulating the same noisy pixels), with error colour maps and histograms
// (Figures 5-9 to 5-18).
//   tdh-calib report --data DIR --out docs/accuracy
#include "calib_common.hpp"
#include "plot.hpp"
#include "subcommand.hpp"

#include "tdh/config/atomic_file.hpp"
#include "tdh/config/yaml_reader.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>

namespace {

namespace fs = std::filesystem;
using tdh::vision::AccuracyFigures;
using tdh::vision::CalibrationSample;
using tdh::vision::PositionError;
using tdh::vision::StereoModel;

struct Options {
  std::string data, out;
};

struct Area {
  std::string name, file;
  std::array<double, 2> x_m{}, y_m{};
};

// One model of the report: its file name, its label, whether it is a linear
// model with the measured distortion correction (WLDC) or without (NLDC).
struct Candidate {
  std::string id, label;
  StereoModel model;
};

struct Result {
  AccuracyFigures fig;
  std::vector<PositionError> errors;
};

std::string cm(double m, int decimals = 3) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, m * 100.0);
  return buf;
}

std::string deg(double rad) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", rad * 180.0 / M_PI);
  return buf;
}

std::string size_cm(const Area& a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.0fx%.0f cm", (a.x_m[1] - a.x_m[0]) * 100.0, (a.y_m[1] - a.y_m[0]) * 100.0);
  return buf;
}

std::vector<Area> read_areas(const tdh::config::YamlReader& manifest) {
  std::vector<Area> out;
  for (const auto& a : manifest.child("validation").sequence("areas")) {
    Area area;
    area.name = a.get<std::string>("name");
    area.file = a.get<std::string>("file");
    const auto x = a.get_doubles("x_m", 2), y = a.get_doubles("y_m", 2);
    area.x_m = {x[0], x[1]};
    area.y_m = {y[0], y[1]};
    out.push_back(area);
  }
  if (out.empty()) manifest.fail("validation.areas", "no validation areas");
  return out;
}

// Markdown table: rows of figures, one column per (area, model) pair.
void figure_table(std::ostringstream& md, const std::vector<std::string>& headers,
                  const std::vector<const AccuracyFigures*>& cols, bool maxima) {
  md << "| cm |";
  for (const auto& h : headers) md << " " << h << " |";
  md << "\n|:---|";
  for (std::size_t i = 0; i < headers.size(); ++i) md << "---:|";
  md << "\n";
  auto row = [&](const char* name, double AccuracyFigures::*field) {
    md << "| " << name << " |";
    for (const auto* f : cols) md << " " << cm(f->*field) << " |";
    md << "\n";
  };
  if (!maxima) {
    row("MAE (x0)", &AccuracyFigures::mae_x_m);
    row("MAE (y0)", &AccuracyFigures::mae_y_m);
    row("MAE (z0)", &AccuracyFigures::mae_z_m);
    row("MAE (ED)", &AccuracyFigures::mae_ed_m);
    row("STD (ED)", &AccuracyFigures::std_ed_m);
  } else {
    row("MAXE (x0)", &AccuracyFigures::max_x_m);
    row("MAXE (y0)", &AccuracyFigures::max_y_m);
    row("MAXE (z0)", &AccuracyFigures::max_z_m);
    row("MAXE (ED)", &AccuracyFigures::max_ed_m);
  }
  md << "\n";
}

int run_report(const Options& o) {
  const fs::path data(o.data), out(o.out);
  const auto manifest = tdh::config::YamlReader::load_file((data / "data.yaml").string());
  const std::vector<Area> areas = read_areas(manifest);
  const StereoModel oracle = tdh::config::load_model((data / "truth.yaml").string());
  const tdh::config::DistortionPair dist = tdh::config::load_distortion((data / "dist.yaml").string());
  const std::string calib = (data / "calib.csv").string(), holdout = (data / "holdout.csv").string();

  // Every model comes from the same path as `tdh-calib solve`.
  std::vector<Candidate> models;
  auto solve = [&](const std::string& id, const std::string& label, tdh::vision::ModelMethod method,
                   bool corrected) {
    tdh::calib::SolveRequest req;
    req.samples_file = calib;
    req.method = method;
    if (corrected) req.distortion = dist;
    req.holdout_file = holdout;
    req.image = oracle.image;
    // The world's arm does not sag at full extension: the refined model's
    // sag estimate is pinned there, as the service pins it at the joint limit.
    req.refine.arm_sag_reference_d2_m =
        manifest.child("noise").get_or<double>("arm_sag_reference_d2_m", std::numeric_limits<double>::quiet_NaN());
    std::cerr << "tdh-calib report: solving " << label << "\n";
    models.push_back({id, label, tdh::calib::solve(req)});
  };
  solve("dlt", "DLT", tdh::vision::ModelMethod::dlt, false);
  solve("dlt_corrected", "DLT + dist. corr.", tdh::vision::ModelMethod::dlt, true);
  solve("sdlt", "SDLT", tdh::vision::ModelMethod::sdlt, false);
  solve("sdlt_corrected", "SDLT + dist. corr.", tdh::vision::ModelMethod::sdlt, true);
  solve("affine", "affine", tdh::vision::ModelMethod::affine, false);
  solve("affine_corrected", "affine + dist. corr.", tdh::vision::ModelMethod::affine, true);
  solve("refined", "refined", tdh::vision::ModelMethod::refined, false);
  StereoModel oracle_eval = oracle;
  tdh::calib::set_holdout_figures(oracle_eval, tdh::calib::read_calibration_samples(holdout));
  {
    // The oracle was not fitted; its residuals on the sweep show the noise floor.
    const auto sweep = tdh::calib::read_calibration_samples(calib);
    oracle_eval.figures.samples = static_cast<long>(sweep.size());
    oracle_eval.figures.inliers = oracle_eval.figures.samples;
    oracle_eval.figures.rms_reproj_px = tdh::vision::evaluate(oracle_eval, sweep).rms_reproj_px;
  }
  models.push_back({"oracle", "oracle (true rig)", oracle_eval});
  const std::size_t kDlt = 0, kDltC = 1, kSdlt = 2, kSdltC = 3, kAffine = 4, kAffineC = 5, kRefined = 6, kOracle = 7;

  // results[area][model]
  std::vector<std::vector<Result>> results;
  std::vector<std::vector<CalibrationSample>> val;
  for (const auto& a : areas) {
    val.push_back(tdh::calib::read_calibration_samples((data / a.file).string()));
    std::vector<Result> per_model;
    for (const auto& m : models) {
      Result r;
      r.errors = tdh::vision::triangulate_samples(m.model, val.back());
      r.fig = tdh::vision::summarize(r.errors, tdh::vision::reproject_samples(m.model, val.back()));
      per_model.push_back(std::move(r));
    }
    results.push_back(std::move(per_model));
  }

  fs::create_directories(out / "models");
  for (const auto& m : models) tdh::config::save_model((out / "models" / (m.id + ".yaml")).string(), m.model);

  // Plots: per area one colour map with every model on one scale, and the
  // histograms of the distortion-corrected linear models, refined and oracle.
  const std::vector<std::pair<std::size_t, cv::Scalar>> hist_series{{kDltC, {200, 110, 30}},
                                                                    {kSdltC, {40, 150, 250}},
                                                                    {kAffineC, {160, 40, 160}},
                                                                    {kRefined, {60, 160, 40}},
                                                                    {kOracle, {30, 30, 30}}};
  std::vector<std::string> map_files, hist_files;
  for (std::size_t ai = 0; ai < areas.size(); ++ai) {
    const Area& a = areas[ai];
    std::vector<tdh::calib::MapPanel> panels;
    std::vector<double> all_ed;
    for (std::size_t mi = 0; mi < models.size(); ++mi) {
      tdh::calib::MapPanel p;
      p.title = models[mi].label;
      for (std::size_t i = 0; i < val[ai].size(); ++i) {
        const auto& e = results[ai][mi].errors[i];
        if (!e.ok()) continue;
        p.x_m.push_back(val[ai][i].p0.x());
        p.y_m.push_back(val[ai][i].p0.y());
        p.error_m.push_back(e.ed_m);
        all_ed.push_back(e.ed_m);
      }
      panels.push_back(std::move(p));
    }
    std::sort(all_ed.begin(), all_ed.end());
    const double vmax = all_ed.empty() ? 0.01 : std::max(all_ed[static_cast<std::size_t>(0.99 * (all_ed.size() - 1))], 1e-4);
    const std::string map_file = "error_map_" + a.name + ".png";
    tdh::calib::write_png((out / map_file).string(),
                          tdh::calib::draw_error_maps(panels,
                                                      "Euclidean 3-D error over " + a.name + " (" + size_cm(a) +
                                                          "), LED at z0 = " +
                                                          cm(val[ai].front().p0.z(), 1) + " cm",
                                                      a.x_m[0], a.x_m[1], a.y_m[0], a.y_m[1], vmax));
    map_files.push_back(map_file);
    std::vector<tdh::calib::HistSeries> hs;
    for (const auto& [mi, colour] : hist_series) {
      tdh::calib::HistSeries s;
      s.name = models[mi].label;
      s.colour = colour;
      for (const auto& e : results[ai][mi].errors) {
        if (!e.ok()) continue;
        for (int k = 0; k < 3; ++k) s.values[k].push_back(std::abs(e.error_m(k)));
        s.values[3].push_back(e.ed_m);
      }
      hs.push_back(std::move(s));
    }
    const std::string hist_file = "error_histograms_" + a.name + ".png";
    tdh::calib::write_png((out / hist_file).string(),
                          tdh::calib::draw_error_histograms(hs, "Error distributions over " + a.name + " (" +
                                                                    size_cm(a) + ")"));
    hist_files.push_back(hist_file);
  }

  // The Markdown report.
  const auto noise = manifest.child("noise");
  std::ostringstream md;
  md << "# Accuracy report\n\n"
     << "Generated by `scripts/demo.sh`, which runs `tdh-calib synth --scenario " << manifest.get<std::string>("scenario")
     << " --out DIR` (seed " << manifest.get<long>("seed") << ") and then `tdh-calib report --data DIR --out " << o.out
     << "`. "
     << "The layout follows the thesis' section 5.2 (Tables 5-3 to 5-6, Figures 5-9 to 5-18), on simulated data "
     << "of the default world, so the true positions are known exactly.\n\n"
     << "## What was measured\n\n"
     << "- **Calibration**: the in-situ LED sweep at theta1 = 0 (" << manifest.child("calibration").get<long>("rows")
     << " LED detections, " << manifest.child("calibration").get<long>("leds")
     << " LEDs per frame), positions from the nominal forward kinematics of the quantised encoders; "
     << manifest.child("holdout").get<long>("rows") << " more detections held out for the automatic accuracy test.\n"
     << "- **Validation**: one LED at z0 = " << cm(manifest.child("validation").get<double>("led_height_m"), 1)
     << " cm moved over each area while the torso turns between "
     << deg(manifest.child("validation").get_doubles("theta1_rad", 2)[0]) << " and "
     << deg(manifest.child("validation").get_doubles("theta1_rad", 2)[1])
     << " deg; the errors are against the true positions.\n"
     << "- **Noise**: pixel noise sigma " << noise.get<double>("pixel_sigma_px") << " px, encoder resolution "
     << noise.get<double>("encoder_theta_resolution_rad") * 1e6 << " urad / "
     << noise.get<double>("encoder_d2_resolution_m") * 1e3 << " mm, timing jitter "
     << noise.get<double>("timing_jitter_s") * 1e3 << " ms, arm error up to "
     << noise.child("arm_error").get<double>("size_m") * 1e3 << " mm (" << noise.child("arm_error").get<std::string>("shape") << "), wrong detections "
     << noise.get<double>("outlier_fraction") * 100.0 << " %; lens k1 = "
     << noise.get_doubles("k1", 2)[0] << " (left), " << noise.get_doubles("k1", 2)[1] << " (right).\n"
     << "- **Models**: DLT (11 parameters per camera) and SDLT (18 parameters), each without (NLDC) and with (WLDC) "
     << "the separately measured lens distortion correction of thesis 3.7 (`dist.yaml`); the weak-perspective "
     << "(affine) model of thesis 6.1.6 (u = A X + b, 8 parameters per camera, eqs. 2-2 and 2-3 without the scale "
     << "factors), likewise NLDC and WLDC; the refined physical "
     << "model (distortion estimated in situ, robust loss); and the **oracle**, the true rig triangulating the same "
     << "noisy pixels: the floor any calibration can reach with this noise. The model files are in `models/`.\n\n";

  md << "## Summary: mean Euclidean error (cm)\n\n| model |";
  for (const auto& a : areas) md << " " << a.name << " (" << size_cm(a) << ") |";
  md << " holdout | reprojection RMS (px) |\n|:---|";
  for (std::size_t i = 0; i < areas.size() + 2; ++i) md << "---:|";
  md << "\n";
  for (std::size_t mi = 0; mi < models.size(); ++mi) {
    md << "| " << models[mi].label << " |";
    for (std::size_t ai = 0; ai < areas.size(); ++ai) md << " " << cm(results[ai][mi].fig.mae_ed_m) << " |";
    char rms[32];
    std::snprintf(rms, sizeof rms, "%.3f", models[mi].model.figures.rms_reproj_px);
    md << " " << cm(models[mi].model.figures.mae_ed_m) << " | " << rms << " |\n";
  }
  md << "\n";

  {
    // Reading the summary: how far each model is from the noise floor.
    md << "Relative to the oracle (mean Euclidean error / oracle's, worst area):";
    for (std::size_t mi = 0; mi < kOracle; ++mi) {
      double worst = 0.0;
      for (std::size_t ai = 0; ai < areas.size(); ++ai) {
        worst = std::max(worst, results[ai][mi].fig.mae_ed_m / results[ai][kOracle].fig.mae_ed_m);
      }
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.0f %%", worst * 100.0);
      md << (mi ? ", " : " ") << models[mi].label << " " << buf;
    }
    md << ".";
    const double sag_m = noise.child("arm_error").get<double>("size_m");
    if (sag_m > 0.0) {
      md << " The calibration positions come from the nominal forward kinematics while the arm really sags by up "
         << "to " << cm(sag_m, 1) << " cm (thesis 6.1.5). The linear models fit that bias into their matrices and "
         << "keep it; the refined model estimates the sag together with the cameras (linear in the retraction, "
         << "zero at full extension; thesis 6.2.2 suggests fitting such a polynomial), so it alone comes near the "
         << "oracle. With the arm error off (`tdh-calib synth --no-arm-sag`) every model comes within a few per cent "
         << "of the oracle; `tests/calib` asserts both, and what wrong detections and stronger lens distortion do to "
         << "each method.";
    }
    md << "\n\n";
  }
  {
    // Thesis 6.1.6: the pinhole model's mean error was 57 % of the weak
    // perspective's. Ours, per area, and what sets it.
    auto pct = [](double r) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.0f %%", r * 100.0);
      return std::string(buf);
    };
    md << "## Pinhole against weak perspective (thesis 6.1.6)\n\n"
       << "Mean Euclidean error of the DLT / mean Euclidean error of the affine model:";
    for (std::size_t ai = 0; ai < areas.size(); ++ai) {
      md << (ai ? ", " : " ") << areas[ai].name << " "
         << pct(results[ai][kDlt].fig.mae_ed_m / results[ai][kAffine].fig.mae_ed_m) << " (with distortion "
         << "correction " << pct(results[ai][kDltC].fig.mae_ed_m / results[ai][kAffineC].fig.mae_ed_m) << ")";
    }
    md << "; the thesis measured **57 %** on its rig.\n\n";
    // What sets it. The affine model's own error, the perspective it drops:
    // an affine model fitted to exact pixels of the true rig (no noise, no
    // lens distortion) at the calibration positions, triangulating exact
    // pixels of the validation positions. Against it the error every model
    // shares (pixel noise, arm sag), which the DLT's error is made of.
    tdh::vision::AffineAccumulator exact_l, exact_r;
    double depth_min = 1e9, depth_max = 0.0, depth_sum = 0.0;
    long depth_n = 0;
    tdh::config::for_each_sample(calib, [&](const tdh::config::SampleRow& row) {
      const auto s = tdh::calib::to_sample(row);
      const tdh::vision::Vec3 p1 = tdh::vision::base_to_torso(s.theta1_rad, s.p0);
      const auto l = tdh::vision::project_undistorted(oracle.left, p1);
      const auto r = tdh::vision::project_undistorted(oracle.right, p1);
      if (l && r) {
        exact_l.add(p1, *l);
        exact_r.add(p1, *r);
      }
      for (const auto* cam : {&oracle.left, &oracle.right}) {
        const double z = cam->to_camera(p1).z();
        depth_min = std::min(depth_min, z);
        depth_max = std::max(depth_max, z);
        depth_sum += z;
        ++depth_n;
      }
    });
    const auto exact = tdh::vision::solve_affine(exact_l, exact_r, oracle.image);
    if (!exact.ok()) throw tdh::calib::InputError(calib + ": affine model of the true rig: " + exact.reason);
    double own = 0.0, affine_worst = 0.0, dlt_worst = 0.0, ratio_sum = 0.0;
    for (std::size_t ai = 0; ai < areas.size(); ++ai) {
      std::vector<CalibrationSample> clean;
      for (const auto& v : val[ai]) {
        const tdh::vision::Vec3 p1 = tdh::vision::base_to_torso(v.theta1_rad, v.p0);
        const auto l = tdh::vision::project_undistorted(oracle.left, p1);
        const auto r = tdh::vision::project_undistorted(oracle.right, p1);
        if (!l || !r) continue;
        CalibrationSample c = v;
        c.left_px = *l;
        c.right_px = *r;
        clean.push_back(c);
      }
      own = std::max(own, tdh::vision::evaluate(exact.model, clean).mae_ed_m);
      affine_worst = std::max(affine_worst, results[ai][kAffine].fig.mae_ed_m);
      dlt_worst = std::max(dlt_worst, results[ai][kDlt].fig.mae_ed_m);
      ratio_sum += results[ai][kDlt].fig.mae_ed_m / results[ai][kAffine].fig.mae_ed_m;
    }
    const double ratio = ratio_sum / static_cast<double>(areas.size());
    const double depth_mean = depth_n > 0 ? depth_sum / static_cast<double>(depth_n) : 0.0;
    char depth[160];
    std::snprintf(depth, sizeof depth, "%.2f to %.2f m from the cameras (mean %.2f m, +-%.0f %%)", depth_min,
                  depth_max, depth_mean, depth_mean > 0.0 ? 50.0 * (depth_max - depth_min) / depth_mean : 0.0);
    // The thesis' pinhole error (Table 5-3, mean Euclidean, about 2 cm) and
    // its 57 % give the affine error it measured on its rig.
    const double thesis_pinhole_m = 0.02, thesis_ratio = 0.57;
    char times[32];
    std::snprintf(times, sizeof times, "%.1f", dlt_worst > 0.0 ? own / dlt_worst : 0.0);
    md << "Why " << (ratio < thesis_ratio ? "lower" : "higher") << " than the thesis. The weak perspective "
       << "takes every point at one depth, and the calibration sweep spans " << depth << ". What it cannot follow "
       << "of that is the affine model's own error: fitted to exact pixels of the true rig (no noise, no lens "
       << "distortion) it still errs by " << cm(own) << " cm (worst area), against " << cm(affine_worst)
       << " cm with the noise and the arm sag. The pinhole models have no such error: the DLT's " << cm(dlt_worst)
       << " cm are what every model shares, the pixel noise (sigma " << noise.get<double>("pixel_sigma_px")
       << " px) and the arm sag inherited from the calibration positions. So the ratio is about the shared "
       << "error over the affine model's own, " << cm(dlt_worst) << " / " << cm(own) << " cm here. The thesis' "
       << "pinhole models erred by about 2 cm (Table 5-3: LEDs found by template matching, an arm error of up to "
       << "6 cm, 6.1.5), and its 57 % puts its affine model at about " << cm(thesis_pinhole_m / thesis_ratio, 1)
       << " cm: a larger shared error, and an affine error " << (thesis_pinhole_m / thesis_ratio > own ? "larger" : "smaller")
       << " than ours, from a different depth range relative to the viewing distance or points further off the "
       << "optical axes. On our rig the weak perspective's own error alone is " << times << " times the DLT's "
       << "whole error.\n\n";
  }
  // The thesis' column order: largest area first, NLDC then WLDC.
  std::vector<std::size_t> order(areas.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = areas.size() - 1 - i;
  auto linear_tables = [&](const std::string& heading1, const std::string& heading2, std::size_t plain,
                           std::size_t corrected) {
    std::vector<std::string> headers;
    std::vector<const AccuracyFigures*> cols;
    for (std::size_t c : {plain, corrected}) {
      for (std::size_t ai : order) {
        headers.push_back(areas[ai].name + " " + size_cm(areas[ai]) + (c == plain ? " NLDC" : " WLDC"));
        cols.push_back(&results[ai][c].fig);
      }
    }
    md << "## " << heading1 << "\n\n";
    figure_table(md, headers, cols, false);
    md << "## " << heading2 << "\n\n";
    figure_table(md, headers, cols, true);
  };
  linear_tables("Table 5-3: accuracy using DLT", "Table 5-4: worst-case error using DLT", kDlt, kDltC);
  linear_tables("Table 5-5: accuracy using SDLT", "Table 5-6: worst-case error using SDLT", kSdlt, kSdltC);
  linear_tables("Accuracy using the affine (weak-perspective) model (thesis 6.1.6)",
                "Worst-case error using the affine (weak-perspective) model", kAffine, kAffineC);
  for (std::size_t mi : {kRefined, kOracle}) {
    std::vector<std::string> headers;
    std::vector<const AccuracyFigures*> cols;
    for (std::size_t ai : order) {
      headers.push_back(areas[ai].name + " " + size_cm(areas[ai]));
      cols.push_back(&results[ai][mi].fig);
    }
    md << "## Accuracy and worst-case error using the " << models[mi].label << " model\n\n";
    figure_table(md, headers, cols, false);
    figure_table(md, headers, cols, true);
  }
  md << "NLDC = no lens distortion correction, WLDC = with lens distortion correction, ED = Euclidean distance, "
     << "MAE = mean absolute error, MAXE = maximum error. The refined model and the oracle carry their own "
     << "distortion, so they have one column per area.\n\n";

  md << "The arm's error need not be a sag linear in the retraction: [arm_error.md](arm_error.md) (written by "
     << "`tdh-calib study`) sets every candidate against the oracle for each arm-error shape of the simulator, "
     << "without a survey (the model `tdh-calib solve --method auto` chooses) and with surveyed reference "
     << "points (`--reference`).\n\n";
  md << "## Figures\n\n";
  for (std::size_t ai = 0; ai < areas.size(); ++ai) {
    md << "### " << areas[ai].name << " (" << size_cm(areas[ai]) << ")\n\n"
       << "Error colour map (one point per validation position, colour = Euclidean error, one scale for all "
       << "models, clipped at the 99th percentile):\n\n"
       << "![error map " << areas[ai].name << "](" << map_files[ai] << ")\n\n"
       << "Error histograms (|x0|, |y0|, |z0| and Euclidean error):\n\n"
       << "![error histograms " << areas[ai].name << "](" << hist_files[ai] << ")\n\n";
  }
  tdh::config::write_file_atomic((out / "README.md").string(), md.str());
  std::cout << "wrote " << (out / "README.md").string() << ", " << map_files.size() + hist_files.size()
            << " plots and " << models.size() << " model files\n";
  return tdh::app::kExitOk;
}

const tdh::app::Subcommand reg{"report", "Accuracy report (Markdown + PNG plots) for a synth data directory",
                               [](CLI::App& sub) {
                                 auto o = std::make_shared<Options>();
                                 sub.add_option("--data", o->data, "directory written by tdh-calib synth")
                                     ->required()
                                     ->check(CLI::ExistingDirectory);
                                 sub.add_option("--out", o->out, "output directory (README.md, PNGs, models/)")
                                     ->required();
                                 return [o] { return run_report(*o); };
                               }};

}  // namespace
