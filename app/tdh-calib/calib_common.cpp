#include "calib_common.hpp"

#include "tdh/vision/refine.hpp"

#include <cmath>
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

}  // namespace

vision::CalibrationSample to_sample(const config::SampleRow& r) {
  return vision::CalibrationSample{r.p0, r.theta1_rad, r.left_px, r.right_px, r.d2_m};
}

std::vector<vision::CalibrationSample> read_calibration_samples(const std::string& file) {
  std::vector<vision::CalibrationSample> out;
  config::for_each_sample(file, [&](const config::SampleRow& r) { out.push_back(to_sample(r)); });
  return out;
}

void set_holdout_figures(vision::StereoModel& model, const std::vector<vision::CalibrationSample>& holdout) {
  const vision::AccuracyFigures f = vision::evaluate(model, holdout);
  model.figures.holdout_samples = f.n;
  model.figures.mae_ed_m = f.mae_ed_m;
  model.figures.std_ed_m = f.std_ed_m;
  model.figures.max_ed_m = f.max_ed_m;
}

vision::StereoModel solve(const SolveRequest& req) {
  using vision::ModelMethod;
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
