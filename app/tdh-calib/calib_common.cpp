#include "calib_common.hpp"

#include "tdh/vision/refine.hpp"
#include "tdh/vision/select.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace tdh::calib {

namespace {

std::string describe(const vision::Vec3& p) {
  std::ostringstream os;
  os << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return os.str();
}

// Observed pixels far outside the image are a unit or column mix-up, not a
// detection: catch them here rather than as a strange model.
void check_in_image(const config::SamplesCsvReader& reader, const config::SampleRow& row,
                    const vision::ImageSize& image) {
  const double margin = -0.05 * std::max(image.width, image.height);  // tolerate detections just off the edge
  for (auto [px, side] : {std::pair{row.left_px, "left"}, std::pair{row.right_px, "right"}}) {
    if (!image.contains(px, margin)) {
      std::ostringstream os;
      os << "the " << side << " pixel (" << px.x() << ", " << px.y() << ") lies outside the " << image.width << "x"
         << image.height << " image";
      throw config::ConfigError(reader.file(), "line " + std::to_string(reader.line()), os.str());
    }
  }
}

// Chunked second pass for the streamed linear models: reprojection residuals
// and the in-front check, O(chunk) memory.
struct ResidualPass {
  double sum_r2 = 0.0;
  long points = 0;
  long behind = 0;
  long first_behind_line = 0;
  vision::Vec3 first_behind_p0 = vision::Vec3::Zero();
};

void residual_chunk(const vision::StereoModel& model, const std::vector<vision::CalibrationSample>& chunk,
                    const std::vector<long>& lines, ResidualPass& pass) {
  const auto res = vision::reproject_samples(model, chunk);
  for (std::size_t i = 0; i < res.size(); ++i) {
    if (!res[i].valid) {
      if (pass.behind++ == 0) {
        pass.first_behind_line = lines[i];
        pass.first_behind_p0 = chunk[i].p0;
      }
      continue;
    }
    pass.sum_r2 += res[i].left_residual_px.squaredNorm() + res[i].right_residual_px.squaredNorm();
    pass.points += 2;
  }
}

// A copy's median: the callers read their values in order afterwards.
double median_of(std::vector<double> v) { return vision::median_of(v); }

}  // namespace

SweepTool tool_of_sweep(const std::vector<config::SampleRow>& rows) {
  // Tolerances: the CSV's printed precision and a 16-bit angle encoder are
  // far below them; an arm error or a true (not nominal) position far above.
  constexpr double kLengthTol = 0.0005;  // m
  constexpr double kAngleTol = 0.001;    // rad
  constexpr double kHeightGap = 0.005;   // m between two LEDs' heights at least
  constexpr std::size_t kMaxLeds = 16;
  SweepTool t;
  std::ostringstream why;
  why.precision(4);
  std::vector<double> a3, z;
  for (const auto& r : rows) {
    if (!std::isfinite(r.d2_m)) continue;
    // {0} position of the gripper minus the prismatic joint's part: the arm,
    // pointing at theta1 - theta3.
    const vision::Vec2 arm(r.p0.x() + std::sin(r.theta1_rad) * r.d2_m, r.p0.y() - std::cos(r.theta1_rad) * r.d2_m);
    if (std::isfinite(r.theta3_rad)) {
      const double d = std::remainder(std::atan2(arm.y(), arm.x()) - (r.theta1_rad - r.theta3_rad), 2.0 * M_PI);
      if (std::abs(d) > kAngleTol) {
        why << "a row's x0,y0 points " << d * 1000.0 << " mrad away from its theta3";
        t.why = why.str();
        return t;
      }
    }
    a3.push_back(arm.norm());
    z.push_back(r.p0.z());
  }
  t.rows = static_cast<long>(a3.size());
  if (a3.empty()) {
    t.why = "no row carries d2";
    return t;
  }
  t.a3_m = median_of(a3);
  for (double x : a3) {
    if (std::abs(x - t.a3_m) > kLengthTol) {
      why << "a row's x0,y0 is " << std::abs(x - t.a3_m) * 1000.0 << " mm off the arm length " << t.a3_m
          << " m the other rows give";
      t.why = why.str();
      return t;
    }
  }
  std::sort(z.begin(), z.end());
  std::vector<double> group{z.front()};
  auto close_group = [&] {
    if (group.back() - group.front() > kLengthTol) return false;
    t.led_heights_m.push_back(median_of(group));
    return true;
  };
  for (std::size_t i = 1; i < z.size(); ++i) {
    if (z[i] - z[i - 1] > kHeightGap) {
      if (!close_group()) break;
      group.clear();
    }
    group.push_back(z[i]);
  }
  if (group.back() - group.front() > kLengthTol || !close_group() || t.led_heights_m.size() > kMaxLeds) {
    t.led_heights_m.clear();
    t.why = "the rows' z0 do not fall on a few LED heights";
    return t;
  }
  t.consistent = true;
  return t;
}

vision::CalibrationSample to_sample(const config::SampleRow& r) {
  return vision::CalibrationSample{r.p0, r.theta1_rad, r.left_px, r.right_px, r.d2_m};
}

std::vector<vision::CalibrationSample> read_calibration_samples(const std::string& file) {
  std::vector<vision::CalibrationSample> out;
  config::for_each_sample(file, [&](const config::SampleRow& r) { out.push_back(to_sample(r)); });
  return out;
}

void set_holdout_figures(vision::StereoModel& model, const std::vector<vision::CalibrationSample>& holdout,
                         const std::optional<vision::ArmPolynomial>& arm) {
  const vision::AccuracyFigures f =
      vision::evaluate(model, arm ? vision::apply_arm_correction(holdout, *arm) : holdout);
  model.figures.holdout_samples = f.n;
  model.figures.mae_ed_m = f.mae_ed_m;
  model.figures.std_ed_m = f.std_ed_m;
  model.figures.max_ed_m = f.max_ed_m;
}

vision::StereoModel solve(const SolveRequest& req, SolveNotes* notes) {
  using vision::ModelMethod;
  if (req.choose || req.reference_file) {
    // Every sample in memory: the choice refits the candidates on blocks of
    // the sweep; the reference polynomial corrects the positions first.
    if (req.distortion) {
      throw InputError("--distortion applies to a linear model asked for by name; --method auto and --reference "
                       "compare models with their distortion estimated in situ");
    }
    if (!req.choose && req.method == ModelMethod::affine) {
      throw InputError("--reference corrects the sweep for the box's models (dlt, sdlt, refined, auto); the affine "
                       "model is a comparison of thesis 6.1.6");
    }
    std::vector<vision::CalibrationSample> samples;
    std::vector<config::SampleRow> rows;
    {
      config::SamplesCsvReader reader(req.samples_file);
      while (auto row = reader.next()) {
        check_in_image(reader, *row, req.image);
        samples.push_back(to_sample(*row));
        if (req.reference_file) rows.push_back(*row);
      }
      if (reader.rows() == 0) throw config::ConfigError(req.samples_file, "", "no data rows after the header");
    }
    std::optional<vision::ArmPolynomial> poly;
    std::vector<vision::ReferencePoint> ref;
    if (req.reference_file) {
      // The reference points' nominal positions come from the same
      // kinematics and tool as the sweep's, read from the sweep.
      vision::TdhGeometry geometry = req.geometry;
      std::vector<double> led_heights = req.led_heights_m;
      const SweepTool tool = tool_of_sweep(rows);
      rows.clear();
      rows.shrink_to_fit();
      if (tool.consistent) {
        std::ostringstream os;
        os.precision(4);
        if (req.a3_given && std::abs(req.geometry.a3_m - tool.a3_m) > 0.0005) {
          os << "--a3 " << req.geometry.a3_m << " m disagrees with " << req.samples_file << ", whose x0,y0 are the "
             << "forward kinematics of its joints with a3 = " << tool.a3_m << " m";
          throw InputError(os.str());
        }
        if (req.led_heights_given) {
          for (double h : tool.led_heights_m) {
            const bool listed = std::any_of(led_heights.begin(), led_heights.end(),
                                            [&](double x) { return std::abs(x - h) <= 0.0005; });
            if (!listed) {
              os << "--led-heights does not list " << h << " m, a height of the LEDs in " << req.samples_file;
              throw InputError(os.str());
            }
          }
        }
        geometry.a3_m = tool.a3_m;
        led_heights = tool.led_heights_m;
      } else if (notes) {
        notes->warnings.push_back(req.samples_file + ": the arm and tool cannot be read from it (" + tool.why +
                                  "); the reference poses use a3 = " + std::to_string(geometry.a3_m) +
                                  " m and the LED heights " + (req.led_heights_given ? "given" : "of the default tool"));
      }
      ref = read_reference_points(*req.reference_file, led_heights);
      const vision::ReferenceFit fit = vision::fit_arm_polynomial(ref, geometry);
      if (!fit.ok) throw InputError(*req.reference_file + ": " + fit.reason);
      long missing = 0;
      for (const auto& s : samples) missing += std::isfinite(s.d2_m) ? 0 : 1;
      if (missing > 0) {
        throw InputError(req.samples_file + ": " + std::to_string(missing) +
                         " samples carry no d2, so the surveyed arm error cannot correct them");
      }
      poly = fit.poly;
      samples = vision::apply_arm_correction(samples, *poly);
      if (notes) notes->model.arm_uncertainty_m = fit.lopo_rms_m;
    }
    vision::StereoModel model;
    SolveNotes local;
    SolveNotes& out = notes ? *notes : local;
    const std::string what = "cannot solve a model from " + req.samples_file + ": ";
    if (req.choose) {
      vision::ChoiceOptions co;
      co.refine = req.refine;
      co.try_arm_term = !poly && req.refine.estimate_arm_sag;
      auto choice = vision::choose_model(samples, req.image, co);
      if (!choice.ok) throw InputError(what + choice.reason);
      model = choice.model;
      out.model.choice = std::string(vision::to_string(choice.chosen)) + (poly ? "+reference" : "");
      out.model.choice_reason = choice.why;
      if (model.arm_sag) {
        // As the service records it: the term's jackknife standard error at the sweep's full retraction.
        double d2_min = model.arm_sag->reference_d2_m;
        for (const auto& s : samples) d2_min = std::min(d2_min, s.d2_m);
        out.model.arm_uncertainty_m =
            choice.candidates[static_cast<std::size_t>(vision::CandidateKind::refined_arm)].arm_jackknife_per_m *
            (model.arm_sag->reference_d2_m - d2_min);
      }
      out.choice = std::move(choice);
    } else if (req.method == ModelMethod::refined) {
      vision::RefineOptions ro = req.refine;
      if (poly) ro.estimate_arm_sag = false;
      auto r = vision::refine_stereo(samples, req.image, ro);
      if (!r.ok()) throw InputError(what + r.reason);
      model = r.model;
    } else {
      auto r = req.method == ModelMethod::dlt ? vision::calibrate_dlt(samples, req.image)
                                              : vision::calibrate_sdlt(samples, req.image);
      if (!r.ok()) throw InputError(what + r.reason);
      model = r.model;
      model.figures.samples = static_cast<long>(samples.size());
      model.figures.inliers = model.figures.samples;
      model.figures.rms_reproj_px = vision::evaluate(model, samples).rms_reproj_px;
    }
    model.image = req.image;
    // The in-front check of the single-method path, on the positions fitted.
    ResidualPass pass;
    std::vector<long> lines(samples.size());
    for (std::size_t i = 0; i < lines.size(); ++i) lines[i] = static_cast<long>(i) + 2;
    residual_chunk(model, samples, lines, pass);
    if (pass.behind > 0) {
      throw InputError(req.samples_file + ": line " + std::to_string(pass.first_behind_line) + ": point " +
                       describe(pass.first_behind_p0) + " lies behind a camera of the solved model (" +
                       std::to_string(pass.behind) + " such points); check that positions are in {0} in metres " +
                       "and theta1 in radians");
    }
    ReferenceAccuracy acc;
    if (poly) {
      vision::ReferenceBound bound;
      bound.floor_m = req.reference_bound_m;
      bound.survey_sigma_m = req.survey_sigma_m;
      acc = reference_accuracy(model, ref, bound);
      poly->reference_mae_m = acc.mae_m;
      poly->reference_max_m = acc.max_m;
      if (acc.refused) {
        std::ostringstream os;
        os.precision(3);
        os << *req.reference_file << ": line " << acc.refused_line << ": the survey disagrees with the images by "
           << acc.refused_error_m * 1000.0 << " mm (bound " << acc.refused_allowance_m * 1000.0 << " mm: "
           << acc.refused_sigmas << " times the " << acc.refused_sigma_m * 1000.0
           << " mm the images and the survey explain there, at least " << bound.floor_m * 1000.0
           << " mm): a mistyped or mismeasured coordinate; reference refused";
        throw InputError(os.str());
      }
      out.model.arm_poly = poly;
    }
    if (req.holdout_file) set_holdout_figures(model, read_calibration_samples(*req.holdout_file), poly);
    if (poly && model.figures.holdout_samples > 0) {
      // The reference points and the FK hold-out measure the same model; if
      // the references are clearly worse than the hold-out and the survey's
      // noise explain, the arm's error is not what the polynomial says.
      const double hold_rms = std::hypot(model.figures.mae_ed_m, model.figures.std_ed_m);
      const double expected = std::hypot(hold_rms, std::sqrt(3.0) * req.survey_sigma_m);
      if (acc.rms_m > 2.0 * expected) {
        std::ostringstream os;
        os.precision(3);
        os << "reference points RMS " << acc.rms_m * 1000.0 << " mm against " << hold_rms * 1000.0
           << " mm on the FK hold-out (survey " << req.survey_sigma_m * 1000.0
           << " mm): the arm error is not modelled by the polynomial";
        out.warnings.push_back(os.str());
      }
    }
    return model;
  }
  const bool linear = req.method != ModelMethod::refined;
  if (!linear && req.distortion) {
    throw InputError("--distortion applies to the linear models (dlt, sdlt, affine); a refined model estimates "
                     "its own distortion in situ");
  }
  std::optional<vision::DistortionCorrection> cl, cr;
  if (req.distortion) {
    cl = req.distortion->left;
    cr = req.distortion->right;
  }
  // Pass 1: the linear models are accumulated row by row (thesis 3.3.3, O(1)
  // memory); the refinement needs the points themselves.
  vision::StereoCalibrationAccumulator acc(cl, cr);
  std::vector<vision::CalibrationSample> kept;
  std::vector<long> kept_lines;
  {
    config::SamplesCsvReader reader(req.samples_file);
    while (auto row = reader.next()) {
      check_in_image(reader, *row, req.image);
      const auto s = to_sample(*row);
      if (linear) {
        acc.add(s);
      } else {
        kept.push_back(s);
        kept_lines.push_back(reader.line());
      }
    }
    if (reader.rows() == 0) throw config::ConfigError(req.samples_file, "", "no data rows after the header");
  }

  vision::StereoModel model;
  const std::string what = std::string(req.method == ModelMethod::affine ? "cannot solve an " : "cannot solve a ") +
                           vision::to_string(req.method) + " model from " + req.samples_file + ": ";
  if (req.method == ModelMethod::dlt) {
    auto r = vision::solve_dlt(acc, req.image);
    if (!r.ok()) throw InputError(what + r.reason);
    model = r.model;
  } else if (req.method == ModelMethod::sdlt) {
    auto r = vision::solve_sdlt(acc, req.image);
    if (!r.ok()) throw InputError(what + r.reason);
    model = r.model;
  } else if (req.method == ModelMethod::affine) {
    // From the DLTs' sums: the affine rows are a subset of theirs.
    auto r = vision::solve_affine(acc, req.image);
    if (!r.ok()) throw InputError(what + r.reason);
    model = r.model;
  } else {
    auto r = vision::refine_stereo(kept, req.image, req.refine);
    if (!r.ok()) throw InputError(what + r.reason);
    model = r.model;
  }
  model.image = req.image;

  // Pass 2: every calibration point must lie in front of both cameras of the
  // solved model; one that does not means wrong frames or units (a mirrored
  // set can even be fitted exactly, by cameras looking the other way). An
  // affine camera has no depth sign: this check cannot fail for it.
  ResidualPass pass;
  if (linear) {
    config::SamplesCsvReader reader(req.samples_file);
    std::vector<vision::CalibrationSample> chunk;
    std::vector<long> lines;
    while (auto row = reader.next()) {
      chunk.push_back(to_sample(*row));
      lines.push_back(reader.line());
      if (chunk.size() == 4096) {
        residual_chunk(model, chunk, lines, pass);
        chunk.clear();
        lines.clear();
      }
    }
    residual_chunk(model, chunk, lines, pass);
    model.figures.samples = acc.samples();
    model.figures.inliers = acc.samples();
    model.figures.rms_reproj_px = pass.points > 0 ? std::sqrt(pass.sum_r2 / static_cast<double>(pass.points)) : 0.0;
  } else {
    residual_chunk(model, kept, kept_lines, pass);
  }
  if (pass.behind > 0) {
    throw InputError(req.samples_file + ": line " + std::to_string(pass.first_behind_line) + ": point " +
                     describe(pass.first_behind_p0) + " lies behind a camera of the solved model (" +
                     std::to_string(pass.behind) + " such points); check that positions are in {0} in metres " +
                     "and theta1 in radians");
  }
  if (req.holdout_file) set_holdout_figures(model, read_calibration_samples(*req.holdout_file));
  return model;
}

vision::StereoModel oracle_model(const vision::StereoRig& rig) {
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = rig.image;
  m.left = rig.left;
  m.right = rig.right;
  return m;
}

config::DistortionPair true_distortion(const vision::StereoRig& rig) {
  auto corr = [](const vision::PinholeCamera& c) {
    return vision::DistortionCorrection{c.fx, c.fy, c.cx, c.cy, c.dist};
  };
  return {corr(rig.left), corr(rig.right)};
}

}  // namespace tdh::calib
