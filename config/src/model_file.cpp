#include "tdh/config/model_file.hpp"

#include "tdh/config/atomic_file.hpp"
#include "tdh/config/yaml_reader.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace tdh::config {

namespace {

using vision::Mat3;
using vision::Mat34;
using vision::Mat54;

// %.17g: the shortest width that round-trips every double.
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

template <typename M>
void write_matrix(std::ostringstream& os, const std::string& indent, const std::string& key, const M& m) {
  os << indent << key << ":\n";
  for (int r = 0; r < m.rows(); ++r) {
    os << indent << "  - [";
    for (int c = 0; c < m.cols(); ++c) os << (c ? ", " : "") << num(m(r, c));
    os << "]\n";
  }
}

void write_correction(std::ostringstream& os, const std::string& indent, const vision::DistortionCorrection& d) {
  os << indent << "fx: " << num(d.fx) << "\n"
     << indent << "fy: " << num(d.fy) << "\n"
     << indent << "cx: " << num(d.cx) << "\n"
     << indent << "cy: " << num(d.cy) << "\n"
     << indent << "k1: " << num(d.dist.k1) << "\n"
     << indent << "k2: " << num(d.dist.k2) << "\n";
}

void write_camera(std::ostringstream& os, const std::string& indent, const vision::PinholeCamera& c) {
  write_correction(os, indent, {c.fx, c.fy, c.cx, c.cy, c.dist});
  write_matrix(os, indent, "R", c.R);
  os << indent << "t: [" << num(c.t.x()) << ", " << num(c.t.y()) << ", " << num(c.t.z()) << "]\n";
}

// A rows x cols matrix written as a sequence of rows.
Eigen::MatrixXd read_matrix(const YamlReader& r, const std::string& key, int rows, int cols) {
  if (!r.has(key)) r.fail(key, "missing required key");
  const YAML::Node n = r.node()[key];
  const std::string shape = std::to_string(rows) + "x" + std::to_string(cols);
  if (!n.IsSequence() || static_cast<int>(n.size()) != rows) {
    r.fail(key, "expected a " + shape + " matrix as a list of " + std::to_string(rows) + " rows");
  }
  Eigen::MatrixXd m(rows, cols);
  for (int i = 0; i < rows; ++i) {
    const YAML::Node row = n[static_cast<std::size_t>(i)];
    if (!row.IsSequence() || static_cast<int>(row.size()) != cols) {
      r.fail(key, "row " + std::to_string(i + 1) + ": expected " + std::to_string(cols) + " numbers (" + shape +
                      " matrix)");
    }
    for (int j = 0; j < cols; ++j) {
      const YAML::Node e = row[static_cast<std::size_t>(j)];
      double v = 0.0;
      bool ok = e.IsScalar();
      if (ok) {
        try {
          v = e.as<double>();
        } catch (const YAML::Exception&) {
          ok = false;
        }
      }
      if (!ok || !std::isfinite(v)) {
        r.fail(key, "row " + std::to_string(i + 1) + ", column " + std::to_string(j + 1) +
                        ": expected a finite number, got '" + (e.IsScalar() ? e.Scalar() : std::string("a list")) +
                        "'");
      }
      m(i, j) = v;
    }
  }
  return m;
}

// A projection matrix whose left 3x3 block is singular maps every point to
// one line: not a camera.
void check_camera_matrix(const YamlReader& r, const std::string& key, const Mat34& h) {
  const double scale = h.leftCols<3>().norm();
  if (!(scale > 0.0) || std::abs(h.leftCols<3>().determinant()) < 1e-12 * scale * scale * scale) {
    r.fail(key, "degenerate projection matrix (its left 3x3 block is singular)");
  }
}

// [A | b] of an affine camera as its homogeneous 3x4; A must have rank 2, or
// every point projects to one line.
Mat34 read_affine_camera(const YamlReader& r, const std::string& key) {
  Mat34 h = Mat34::Zero();
  h.topRows<2>() = read_matrix(r, key, 2, 4);
  h(2, 3) = 1.0;
  Eigen::JacobiSVD<Eigen::Matrix<double, 2, 3>> svd(h.topLeftCorner<2, 3>());
  const auto s = svd.singularValues();
  if (!(s(0) > 0.0) || s(1) < 1e-9 * s(0)) r.fail(key, "degenerate affine camera (the rows of A are parallel)");
  return h;
}

vision::DistortionCorrection read_correction(const YamlReader& r, bool camera) {
  if (camera) {
    r.reject_unknown_keys({"fx", "fy", "cx", "cy", "k1", "k2", "R", "t"});
  } else {
    r.reject_unknown_keys({"fx", "fy", "cx", "cy", "k1", "k2"});
  }
  vision::DistortionCorrection d;
  d.fx = r.get<double>("fx", {1e-3, 1e6});
  d.fy = r.get<double>("fy", {1e-3, 1e6});
  d.cx = r.get<double>("cx", {-1e5, 1e5});
  d.cy = r.get<double>("cy", {-1e5, 1e5});
  d.dist.k1 = r.get<double>("k1", {-10.0, 10.0});
  d.dist.k2 = r.get<double>("k2", {-100.0, 100.0});
  return d;
}

vision::PinholeCamera read_camera(const YamlReader& r) {
  const vision::DistortionCorrection d = read_correction(r, true);
  vision::PinholeCamera c;
  c.fx = d.fx;
  c.fy = d.fy;
  c.cx = d.cx;
  c.cy = d.cy;
  c.dist = d.dist;
  c.R = read_matrix(r, "R", 3, 3);
  if (!((c.R.transpose() * c.R - Mat3::Identity()).norm() < 1e-9) || !(c.R.determinant() > 0.0)) {
    r.fail("R", "expected a rotation matrix (orthonormal, determinant +1)");
  }
  const auto t = r.get_doubles("t", 3);
  c.t = {t[0], t[1], t[2]};
  return c;
}

std::string read_file_or_fail(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, "", "cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

namespace {
// A YAML double-quoted scalar (serial numbers may look like numbers).
std::string quoted(const std::string& v) {
  std::string q = "\"";
  for (char c : v) {
    if (c == '"' || c == '\\') q += '\\';
    q += c;
  }
  return q + "\"";
}
}  // namespace

std::string format_model(const vision::StereoModel& m) { return format_model(m, ModelNotes{}); }

std::string format_model(const vision::StereoModel& m, const ModelNotes& notes) {
  std::ostringstream os;
  os << "# TDH Vision stereo model (thesis chapter 3). Written by tdh-calib; numbers have\n"
     << "# 17 significant digits so the model reloads bit-exactly.\n";
  os << "format: " << kModelFormat << "\n";
  os << "method: " << vision::to_string(m.method) << "\n";
  os << "image: {width: " << m.image.width << ", height: " << m.image.height << "}\n";
  const auto& f = m.figures;
  os << "figures:\n"
     << "  samples: " << f.samples << "\n"
     << "  rms_reproj_px: " << num(f.rms_reproj_px) << "\n"
     << "  inliers: " << f.inliers << "\n"
     << "  holdout_samples: " << f.holdout_samples << "\n"
     << "  mae_ed_m: " << num(f.mae_ed_m) << "\n"
     << "  std_ed_m: " << num(f.std_ed_m) << "\n"
     << "  max_ed_m: " << num(f.max_ed_m) << "\n";
  if (notes.cameras.known()) {
    // The camera pair this model belongs to (GigE Vision serial numbers).
    os << "cameras: {left_serial: " << quoted(notes.cameras.left) << ", right_serial: "
       << quoted(notes.cameras.right) << "}\n";
  }
  switch (m.method) {
    case vision::ModelMethod::dlt:
      os << "dlt:\n";
      write_matrix(os, "  ", "H_left", m.H_left);
      write_matrix(os, "  ", "H_right", m.H_right);
      break;
    case vision::ModelMethod::affine:
      // The 8 parameters of each camera, u = A X + b: the rows [A | b]; the
      // homogeneous row (0, 0, 0, 1) is implied.
      os << "affine:\n";
      write_matrix(os, "  ", "A_left", Eigen::Matrix<double, 2, 4>(m.H_left.topRows<2>()));
      write_matrix(os, "  ", "A_right", Eigen::Matrix<double, 2, 4>(m.H_right.topRows<2>()));
      break;
    case vision::ModelMethod::sdlt:
      os << "sdlt:\n";
      write_matrix(os, "  ", "H", m.H);
      break;
    case vision::ModelMethod::refined:
      os << "refined:\n  left:\n";
      write_camera(os, "    ", m.left);
      os << "  right:\n";
      write_camera(os, "    ", m.right);
      if (m.arm_sag) {
        // The arm sag the cameras were solved with (thesis 6.1.5).
        os << "  arm_sag: {reference_d2_m: " << num(m.arm_sag->reference_d2_m)
           << ", drop_per_m: " << num(m.arm_sag->drop_per_m) << "}\n";
      }
      break;
  }
  if (notes.arm_poly) {
    // The arm error fitted to surveyed reference points (thesis 6.2.2): the
    // sweep's positions were corrected by it (inverse_compensated() gives
    // the set-points that apply it).
    const auto& a = *notes.arm_poly;
    os << "arm_polynomial:\n"
       << "  order: " << a.order << "\n"
       << "  d2_mid_m: " << num(a.d2_mid_m) << "\n  d2_half_m: " << num(a.d2_half_m) << "\n"
       << "  lateral_mid_m: " << num(a.lateral_mid_m) << "\n  lateral_half_m: " << num(a.lateral_half_m) << "\n"
       << "  coefficients_m:\n";
    for (const auto& c : a.coeffs) os << "    - [" << num(c.x()) << ", " << num(c.y()) << ", " << num(c.z()) << "]\n";
    os << "  lean_per_m: [" << num(a.lean_per_m.x()) << ", " << num(a.lean_per_m.y()) << "]\n";
    if (a.has_varying_lean()) {
      os << "  lean_slopes_per_m: [" << num(a.lean_u_per_m.x()) << ", " << num(a.lean_u_per_m.y()) << ", "
         << num(a.lean_v_per_m.x()) << ", " << num(a.lean_v_per_m.y()) << "]\n";
    }
    os
       << "  poses: " << a.poses << "\n  points: " << a.points << "\n"
       << "  fit_rms_m: " << num(a.fit_rms_m) << "\n"
       << "  reference_mae_m: " << num(a.reference_mae_m) << "\n"
       << "  reference_max_m: " << num(a.reference_max_m) << "\n";
  }
  if (!notes.choice.empty()) {
    os << "choice:\n  candidate: " << notes.choice << "\n  reason: \"";
    for (char c : notes.choice_reason) os << (c == '"' || c == '\\' ? '\'' : c);
    os << "\"\n";
    if (std::isfinite(notes.arm_uncertainty_m)) os << "  arm_uncertainty_m: " << num(notes.arm_uncertainty_m) << "\n";
  }
  if (m.method != vision::ModelMethod::refined && (m.correction_left || m.correction_right)) {
    os << "distortion_correction:\n";
    if (m.correction_left) {
      os << "  left:\n";
      write_correction(os, "    ", *m.correction_left);
    }
    if (m.correction_right) {
      os << "  right:\n";
      write_correction(os, "    ", *m.correction_right);
    }
  }
  return os.str();
}

namespace {

ModelNotes read_notes(const YamlReader& root) {
  ModelNotes notes;
  if (auto cams = root.optional_child("cameras")) {
    cams->reject_unknown_keys({"left_serial", "right_serial"});
    notes.cameras.left = cams->get<std::string>("left_serial");
    notes.cameras.right = cams->get<std::string>("right_serial");
    if (notes.cameras.left.empty() || notes.cameras.right.empty()) {
      cams->fail(notes.cameras.left.empty() ? "left_serial" : "right_serial", "expected the camera's serial number");
    }
  }
  if (auto ap = root.optional_child("arm_polynomial")) {
    ap->reject_unknown_keys({"order", "d2_mid_m", "d2_half_m", "lateral_mid_m", "lateral_half_m", "coefficients_m",
                             "lean_per_m", "lean_slopes_per_m", "poses", "points", "fit_rms_m", "reference_mae_m", "reference_max_m"});
    vision::ArmPolynomial a;
    a.order = ap->get<int>("order", {0, 2});
    a.d2_mid_m = ap->get<double>("d2_mid_m", {-100.0, 100.0});
    a.d2_half_m = ap->get<double>("d2_half_m", {1e-6, 100.0});
    a.lateral_mid_m = ap->get<double>("lateral_mid_m", {-100.0, 100.0});
    a.lateral_half_m = ap->get<double>("lateral_half_m", {1e-6, 100.0});
    const auto terms = static_cast<std::size_t>(vision::ArmPolynomial::terms(a.order));
    const auto rows = ap->sequence("coefficients_m");
    if (rows.size() != terms) {
      ap->fail("coefficients_m", "expected " + std::to_string(terms) + " coefficient triples for order " +
                                     std::to_string(a.order));
    }
    for (const auto& row : rows) {
      if (!row.node().IsSequence() || row.node().size() != 3) {
        ap->fail("coefficients_m", "each coefficient is [x, y, z] in metres");
      }
      vision::Vec3 c;
      for (int i = 0; i < 3; ++i) {
        double x = 0.0;
        if (!YAML::convert<double>::decode(row.node()[static_cast<std::size_t>(i)], x) || !(std::abs(x) < 1.0)) {
          // An arm error of a metre is not an arm error but a wrong file.
          ap->fail("coefficients_m", "each coefficient is a number of metres within +-1 m");
        }
        c(i) = x;
      }
      a.coeffs.push_back(c);
    }
    const auto lean = ap->get_doubles("lean_per_m", 2);
    a.lean_per_m = {lean[0], lean[1]};
    if (ap->has("lean_slopes_per_m")) {
      // The lean's change with u and v: [du x, du y, dv x, dv y].
      const auto sl = ap->get_doubles("lean_slopes_per_m", 4);
      a.lean_u_per_m = {sl[0], sl[1]};
      a.lean_v_per_m = {sl[2], sl[3]};
    }
    // A lean of a metre per metre of height (45 deg) is a wrong file, not a tool.
    for (const auto& [key, v] : {std::pair{"lean_per_m", a.lean_per_m}, std::pair{"lean_slopes_per_m", a.lean_u_per_m},
                                 std::pair{"lean_slopes_per_m", a.lean_v_per_m}}) {
      if (!(v.cwiseAbs().maxCoeff() < 1.0)) ap->fail(key, "a lean is within +-1 m per m of height");
    }
    a.poses = ap->get_or<int>("poses", 0, {0, 100000});
    a.points = ap->get_or<long>("points", 0, {0, 1e9});
    a.fit_rms_m = ap->get_or<double>("fit_rms_m", 0.0, {0.0, 10.0});
    a.reference_mae_m = ap->get_or<double>("reference_mae_m", 0.0, {0.0, 10.0});
    a.reference_max_m = ap->get_or<double>("reference_max_m", 0.0, {0.0, 10.0});
    notes.arm_poly = a;
  }
  if (auto ch = root.optional_child("choice")) {
    ch->reject_unknown_keys({"candidate", "reason", "arm_uncertainty_m"});
    notes.choice = ch->get<std::string>("candidate");
    notes.choice_reason = ch->get_or<std::string>("reason", "");
    if (ch->has("arm_uncertainty_m")) notes.arm_uncertainty_m = ch->get<double>("arm_uncertainty_m", {0.0, 1.0});
  }
  return notes;
}

}  // namespace

ModelNotes parse_model_notes(const std::string& text, const std::string& name) {
  return read_notes(YamlReader::load_string(text, name));
}

ModelNotes load_model_notes(const std::string& path) { return parse_model_notes(read_file_or_fail(path), path); }

vision::StereoModel parse_model(const std::string& text, const std::string& name) {
  const YamlReader root = YamlReader::load_string(text, name);
  const int format = root.get<int>("format");
  if (format != kModelFormat) {
    root.fail("format", "unsupported model format " + std::to_string(format) + " (this build reads format " +
                            std::to_string(kModelFormat) + ")");
  }
  vision::StereoModel m;
  const std::string method = root.get_enum("method", {"dlt", "sdlt", "refined", "affine"});
  m.method = *vision::model_method_from_string(method);
  // Only the section of the model's own method may be present: a `dlt:`
  // block in an sdlt file is a mistake, not something to ignore silently.
  root.reject_unknown_keys(
      {"format", "method", "image", "figures", method, "distortion_correction", "arm_polynomial", "choice", "cameras"});
  read_notes(root);  // validated here too, so a model file is refused whole or read whole

  const YamlReader img = root.child("image");
  img.reject_unknown_keys({"width", "height"});
  m.image.width = img.get<int>("width", {16, 16384});
  m.image.height = img.get<int>("height", {16, 16384});

  const YamlReader fig = root.child("figures");
  fig.reject_unknown_keys({"samples", "rms_reproj_px", "inliers", "holdout_samples", "mae_ed_m", "std_ed_m", "max_ed_m"});
  m.figures.samples = fig.get<long>("samples", {0, 1e12});
  m.figures.rms_reproj_px = fig.get<double>("rms_reproj_px", {0.0, 1e9});
  m.figures.inliers = fig.get<long>("inliers", {0, 1e12});
  m.figures.holdout_samples = fig.get<long>("holdout_samples", {0, 1e12});
  m.figures.mae_ed_m = fig.get<double>("mae_ed_m", {0.0, 1e9});
  m.figures.std_ed_m = fig.get<double>("std_ed_m", {0.0, 1e9});
  m.figures.max_ed_m = fig.get<double>("max_ed_m", {0.0, 1e9});
  if (m.figures.inliers > m.figures.samples) fig.fail("inliers", "more inliers than samples");

  const YamlReader body = root.child(method);
  switch (m.method) {
    case vision::ModelMethod::dlt:
      body.reject_unknown_keys({"H_left", "H_right"});
      m.H_left = read_matrix(body, "H_left", 3, 4);
      m.H_right = read_matrix(body, "H_right", 3, 4);
      check_camera_matrix(body, "H_left", m.H_left);
      check_camera_matrix(body, "H_right", m.H_right);
      break;
    case vision::ModelMethod::affine: {
      body.reject_unknown_keys({"A_left", "A_right"});
      m.H_left = read_affine_camera(body, "A_left");
      m.H_right = read_affine_camera(body, "A_right");
      Eigen::Matrix<double, 4, 3> both;
      both << m.H_left.topLeftCorner<2, 3>(), m.H_right.topLeftCorner<2, 3>();
      Eigen::JacobiSVD<Eigen::Matrix<double, 4, 3>> svd(both);
      const auto s = svd.singularValues();
      if (s(2) < 1e-9 * s(0)) body.fail("A_right", "the two affine cameras view along one direction (no depth)");
      break;
    }
    case vision::ModelMethod::sdlt: {
      body.reject_unknown_keys({"H"});
      m.H = read_matrix(body, "H", 5, 4);
      // Five rows of a stereo projection must span the 4-D homogeneous
      // space, or no point can be triangulated (thesis eq. 4-9).
      Eigen::JacobiSVD<Mat54> svd(m.H);
      const auto s = svd.singularValues();
      if (!(s(0) > 0.0) || s(3) < 1e-12 * s(0)) body.fail("H", "degenerate SDLT matrix (rank below 4)");
      break;
    }
    case vision::ModelMethod::refined:
      body.reject_unknown_keys({"left", "right", "arm_sag"});
      m.left = read_camera(body.child("left"));
      m.right = read_camera(body.child("right"));
      if (auto sag = body.optional_child("arm_sag")) {
        sag->reject_unknown_keys({"reference_d2_m", "drop_per_m"});
        vision::ArmSag a;
        a.reference_d2_m = sag->get<double>("reference_d2_m", {-100.0, 100.0});
        // A sag of more than 0.5 m per m of retraction is no sag but wrong units.
        a.drop_per_m = sag->get<double>("drop_per_m", {-0.5, 0.5});
        m.arm_sag = a;
      }
      break;
  }
  if (auto corr = root.optional_child("distortion_correction")) {
    if (m.method == vision::ModelMethod::refined) {
      root.fail("distortion_correction", "a refined model estimates its own distortion; remove this section");
    }
    corr->reject_unknown_keys({"left", "right"});
    if (auto l = corr->optional_child("left")) m.correction_left = read_correction(*l, false);
    if (auto r = corr->optional_child("right")) m.correction_right = read_correction(*r, false);
  }
  return m;
}

vision::StereoModel load_model(const std::string& path) { return parse_model(read_file_or_fail(path), path); }

void save_model(const std::string& path, const vision::StereoModel& model) { save_model(path, model, ModelNotes{}); }

void save_model(const std::string& path, const vision::StereoModel& model, const ModelNotes& notes) {
  const std::string text = format_model(model, notes);
  // Never write a model this build would refuse to load.
  parse_model(text, path);
  write_file_atomic(path, text);
}

std::string format_distortion(const DistortionPair& d) {
  std::ostringstream os;
  os << "# Radial lens distortion per camera, measured separately (thesis 3.7):\n"
     << "# principal point cx, cy and focal lengths fx, fy in px; k1, k2 of Brown's model.\n"
     << "format: " << kModelFormat << "\n"
     << "left:\n";
  write_correction(os, "  ", d.left);
  os << "right:\n";
  write_correction(os, "  ", d.right);
  return os.str();
}

DistortionPair parse_distortion(const std::string& text, const std::string& name) {
  const YamlReader root = YamlReader::load_string(text, name);
  root.reject_unknown_keys({"format", "left", "right"});
  const int format = root.get<int>("format");
  if (format != kModelFormat) root.fail("format", "unsupported distortion file format " + std::to_string(format));
  return {read_correction(root.child("left"), false), read_correction(root.child("right"), false)};
}

DistortionPair load_distortion(const std::string& path) { return parse_distortion(read_file_or_fail(path), path); }

void save_distortion(const std::string& path, const DistortionPair& d) {
  const std::string text = format_distortion(d);
  parse_distortion(text, path);
  write_file_atomic(path, text);
}

}  // namespace tdh::config
