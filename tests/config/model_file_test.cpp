#include "tdh/config/atomic_file.hpp"
#include "tdh/config/model_file.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>

#include <unistd.h>

namespace tdh::config {
namespace {

namespace fs = std::filesystem;
using vision::ModelMethod;
using vision::StereoModel;

// Values with full 53-bit mantissas, so a print with fewer than 17 digits fails.
double odd(int i) { return std::sqrt(2.0 + i) / 3.0 * (i % 2 ? -1.0 : 1.0); }

StereoModel sample_model(ModelMethod method) {
  StereoModel m;
  m.method = method;
  m.image = {640, 480};
  m.figures = {4500, 0.1534567890123456, 4380, 3000, 0.0123456789012345, 0.0061, 0.041};
  int k = 0;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) {
      m.H_left(r, c) = odd(k++) + (r == c ? 5.0 : 0.0);
      m.H_right(r, c) = odd(k++) + (r == c ? 5.0 : 0.0);
    }
  }
  for (int r = 0; r < 5; ++r) {
    for (int c = 0; c < 4; ++c) m.H(r, c) = odd(k++) + (r == c ? 5.0 : 0.0);
  }
  m.left.fx = 875.12345678901234;
  m.left.fy = 874.98765432109876;
  m.left.cx = 319.5 + odd(1);
  m.left.cy = 239.5 + odd(2);
  m.left.dist = {0.0181234567890123, -0.00123456789};
  m.left.R = Eigen::AngleAxisd(0.77, vision::Vec3(0.1, 0.9, 0.3).normalized()).toRotationMatrix();
  m.left.t = {odd(3), odd(4), odd(5)};
  m.right = m.left;
  m.right.R = Eigen::AngleAxisd(-0.71, vision::Vec3(0.2, 0.1, 0.9).normalized()).toRotationMatrix();
  m.right.t = {odd(6), odd(7), odd(8)};
  if (method == ModelMethod::affine) {
    // An affine camera's homogeneous row.
    m.H_left.row(2) << 0.0, 0.0, 0.0, 1.0;
    m.H_right.row(2) << 0.0, 0.0, 0.0, 1.0;
  }
  if (method != ModelMethod::refined) {
    m.correction_left = vision::DistortionCorrection{875.1, 874.9, 319.7, 239.4, {0.018, 0.001}};
    m.correction_right = vision::DistortionCorrection{876.1, 875.9, 322.1, 241.2, {0.02, odd(9)}};
  }
  return m;
}

std::string error_of(const std::string& text) {
  try {
    parse_model(text, "model.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return {};
}

class ModelFileMethods : public ::testing::TestWithParam<ModelMethod> {};

TEST_P(ModelFileMethods, RoundTripsBitExactly) {
  const StereoModel m = sample_model(GetParam());
  const StereoModel b = parse_model(format_model(m), "model.yaml");
  EXPECT_EQ(b.method, m.method);
  EXPECT_EQ(b.image.width, 640);
  EXPECT_EQ(b.image.height, 480);
  EXPECT_EQ(b.figures.samples, m.figures.samples);
  EXPECT_EQ(b.figures.inliers, m.figures.inliers);
  EXPECT_EQ(b.figures.holdout_samples, m.figures.holdout_samples);
  EXPECT_EQ(b.figures.rms_reproj_px, m.figures.rms_reproj_px);
  EXPECT_EQ(b.figures.mae_ed_m, m.figures.mae_ed_m);
  EXPECT_EQ(b.figures.std_ed_m, m.figures.std_ed_m);
  EXPECT_EQ(b.figures.max_ed_m, m.figures.max_ed_m);
  switch (m.method) {
    case ModelMethod::dlt:
    case ModelMethod::affine:
      EXPECT_EQ(b.H_left, m.H_left);
      EXPECT_EQ(b.H_right, m.H_right);
      break;
    case ModelMethod::sdlt: EXPECT_EQ(b.H, m.H); break;
    case ModelMethod::refined:
      for (auto [x, y] : {std::pair{&b.left, &m.left}, std::pair{&b.right, &m.right}}) {
        EXPECT_EQ(x->fx, y->fx);
        EXPECT_EQ(x->fy, y->fy);
        EXPECT_EQ(x->cx, y->cx);
        EXPECT_EQ(x->cy, y->cy);
        EXPECT_EQ(x->dist.k1, y->dist.k1);
        EXPECT_EQ(x->dist.k2, y->dist.k2);
        EXPECT_EQ(x->R, y->R);
        EXPECT_EQ(x->t, y->t);
      }
      break;
  }
  if (m.method != ModelMethod::refined) {
    ASSERT_TRUE(b.correction_left && b.correction_right);
    EXPECT_EQ(b.correction_right->dist.k2, m.correction_right->dist.k2);
    EXPECT_EQ(b.correction_left->cx, m.correction_left->cx);
  }
  // Formatting the reloaded model gives the same bytes.
  EXPECT_EQ(format_model(b), format_model(m));
}

INSTANTIATE_TEST_SUITE_P(AllMethods, ModelFileMethods,
                         ::testing::Values(ModelMethod::dlt, ModelMethod::sdlt, ModelMethod::refined,
                                           ModelMethod::affine));

TEST(ModelFile, AnAffineModelHasEightParametersPerCameraAndRefusesADegenerateOne) {
  const std::string good = format_model(sample_model(ModelMethod::affine));
  // u = A X + b: two rows [A | b] per camera, the homogeneous row implied.
  EXPECT_NE(good.find("affine:\n  A_left:\n    - ["), std::string::npos) << good;
  EXPECT_EQ(good.find("H_left"), std::string::npos);
  const std::string a_left = good.substr(good.find("A_left:"), good.find("A_right:") - good.find("A_left:"));
  EXPECT_EQ(std::count(a_left.begin(), a_left.end(), '['), 2);
  EXPECT_EQ(std::count(a_left.begin(), a_left.end(), ','), 6);
  // Three rows are a DLT's, not an affine camera's.
  StereoModel three = sample_model(ModelMethod::dlt);
  std::string text = format_model(three);
  text.replace(text.find("method: dlt"), 11, "method: affine");
  text.replace(text.find("dlt:\n  H_left"), 13, "affine:\n  A_left");
  text.replace(text.find("H_right"), 7, "A_right");
  EXPECT_NE(error_of(text).find("affine.A_left: expected a 2x4 matrix"), std::string::npos) << error_of(text);
  // Parallel rows of A: every point projects to one line.
  StereoModel flat = sample_model(ModelMethod::affine);
  flat.H_left.row(1) = 2.0 * flat.H_left.row(0);
  EXPECT_NE(error_of(format_model(flat)).find("affine.A_left: degenerate affine camera"), std::string::npos);
  // Both cameras along one direction: no depth.
  StereoModel same = sample_model(ModelMethod::affine);
  same.H_right.topLeftCorner<2, 3>() = same.H_left.topLeftCorner<2, 3>();
  EXPECT_NE(error_of(format_model(same)).find("view along one direction"), std::string::npos);
}

TEST(ModelFile, StartsWithFormatOneAndOnlyTheMethodsSection) {
  const std::string text = format_model(sample_model(ModelMethod::sdlt));
  EXPECT_NE(text.find("\nformat: 1\n"), std::string::npos);
  EXPECT_NE(text.find("\nmethod: sdlt\n"), std::string::npos);
  EXPECT_EQ(text.find("\ndlt:"), std::string::npos);
  EXPECT_EQ(text.find("\nrefined:"), std::string::npos);
}

TEST(ModelFile, NamesTheWrongKey) {
  const std::string good = format_model(sample_model(ModelMethod::refined));
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const auto pos = t.find(from);
    EXPECT_NE(pos, std::string::npos) << from;
    return t.replace(pos, from.size(), to);
  };
  EXPECT_NE(error_of(replaced("format: 1", "format: 2")).find("model.yaml: format: unsupported model format 2"),
            std::string::npos);
  EXPECT_NE(error_of(replaced("format: 1\n", "")).find("format: missing required key"), std::string::npos);
  EXPECT_NE(error_of(replaced("method: refined", "method: magic")).find("method: 'magic' is not one of"),
            std::string::npos);
  EXPECT_NE(error_of(replaced("width: 640", "width: wide")).find("image.width: expected a number"),
            std::string::npos);
  EXPECT_NE(error_of(replaced("    fx: ", "    fx: -")).find("refined.left.fx: value"), std::string::npos);
  EXPECT_NE(error_of(replaced("  samples: 4500", "  samples: 4500.5")).find("figures.samples: expected an integer"),
            std::string::npos);
  EXPECT_NE(error_of(replaced("    k1: ", "    kk1: ")).find("refined.left.kk1: unknown key"), std::string::npos);
  EXPECT_NE(error_of(replaced("  rms_reproj_px: ", "  rms_reproj_px: nan #")).find("figures.rms_reproj_px"),
            std::string::npos);
  EXPECT_NE(error_of(good + "dlt:\n  H_left: []\n").find("dlt: unknown key"), std::string::npos);
  // A mapping as a key (the model_file fuzz target's finding) is an error of
  // the file, not an exception from the YAML library.
  EXPECT_NE(error_of(replaced("  samples: 4500", "  ? samples: 4500\n  : 1")).find("figures: line"),
            std::string::npos);
}

TEST(ModelFile, ArmSagOfARefinedModelRoundTripsAndIsValidated) {
  StereoModel m = sample_model(ModelMethod::refined);
  m.arm_sag = vision::ArmSag{1.4, 0.0088641234567890123};
  const std::string text = format_model(m);
  const StereoModel b = parse_model(text, "model.yaml");
  ASSERT_TRUE(b.arm_sag);
  EXPECT_EQ(b.arm_sag->reference_d2_m, 1.4);
  EXPECT_EQ(b.arm_sag->drop_per_m, m.arm_sag->drop_per_m);
  EXPECT_FALSE(parse_model(format_model(sample_model(ModelMethod::refined)), "model.yaml").arm_sag);
  m.arm_sag = vision::ArmSag{1.5, 0.25};
  const std::string simple = format_model(m);
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = simple;
    const auto pos = t.find(from);
    EXPECT_NE(pos, std::string::npos) << from;
    return t.replace(pos, from.size(), to);
  };
  // 2 m of drop per m of retraction is a unit error, not a sag.
  EXPECT_NE(error_of(replaced("drop_per_m: 0.25", "drop_per_m: 2")).find("refined.arm_sag.drop_per_m"),
            std::string::npos);
  EXPECT_NE(error_of(replaced("reference_d2_m", "ref_d2")).find("refined.arm_sag.ref_d2: unknown key"),
            std::string::npos);
}

TEST(ModelFile, ASurveyedArmErrorWithAVaryingLeanRoundTripsAndIsValidated) {
  const StereoModel m = sample_model(ModelMethod::refined);
  tdh::config::ModelNotes notes;
  vision::ArmPolynomial p;
  p.order = 1;
  p.coeffs = {vision::Vec3(0.001, -0.002, -0.006), vision::Vec3(0, 0, -0.005), vision::Vec3(0.0004, 0, 0)};
  p.lean_per_m = vision::Vec2(0.002, -0.001);
  p.lean_u_per_m = vision::Vec2(0.0003, 0.0001);
  p.lean_v_per_m = vision::Vec2(-0.0305, 0.0012);
  notes.arm_poly = p;
  const std::string text = format_model(m, notes);
  const auto b = tdh::config::parse_model_notes(text, "model.yaml");
  ASSERT_TRUE(b.arm_poly);
  EXPECT_EQ(b.arm_poly->lean_u_per_m, p.lean_u_per_m);
  EXPECT_EQ(b.arm_poly->lean_v_per_m, p.lean_v_per_m);
  EXPECT_EQ(b.arm_poly->error_m(0.1, 0.9, 0.2, 0.3), p.error_m(0.1, 0.9, 0.2, 0.3));
  // Without slopes the key is not written, and an older file reads as a constant lean.
  p.lean_u_per_m = p.lean_v_per_m = vision::Vec2::Zero();
  notes.arm_poly = p;
  EXPECT_EQ(format_model(m, notes).find("lean_slopes_per_m"), std::string::npos);
  std::string t = text;
  const auto at = t.find("lean_slopes_per_m: [");
  ASSERT_NE(at, std::string::npos);
  t.replace(at, t.find('\n', at) - at, "lean_slopes_per_m: [0.0003, 0.0001, -1.5, 0.0012]");
  EXPECT_NE(error_of(t).find("arm_polynomial.lean_slopes_per_m"), std::string::npos) << error_of(t);
}

TEST(ModelFile, TheCameraPairsSerialsRoundTripAndAreValidated) {
  const StereoModel m = sample_model(ModelMethod::dlt);
  EXPECT_EQ(format_model(m).find("cameras:"), std::string::npos);  // none known: none written
  tdh::config::ModelNotes notes;
  notes.cameras = {"0021430001", "TDH\"SIM-R"};  // a leading zero and a quote survive
  const std::string text = format_model(m, notes);
  const tdh::config::ModelNotes b = tdh::config::parse_model_notes(text, "model.yaml");
  EXPECT_EQ(b.cameras.left, "0021430001");
  EXPECT_EQ(b.cameras.right, "TDH\"SIM-R");
  EXPECT_TRUE(b.cameras == notes.cameras);
  EXPECT_NO_THROW(parse_model(text, "model.yaml"));
  EXPECT_FALSE(tdh::config::parse_model_notes(format_model(m), "model.yaml").cameras.known());
  notes.cameras = {"L1", "R1"};
  std::string t = format_model(m, notes);
  t.replace(t.find("right_serial: \"R1\""), 18, "right_serial: \"\"");
  EXPECT_NE(error_of(t).find("cameras.right_serial"), std::string::npos) << error_of(t);
  t = format_model(m, notes);
  t.replace(t.find("left_serial"), 11, "left_serail");
  EXPECT_NE(error_of(t).find("cameras.left_serail: unknown key"), std::string::npos) << error_of(t);
}

TEST(ModelFile, RejectsMatricesOfTheWrongShapeOrRank) {
  const std::string good = format_model(sample_model(ModelMethod::dlt));
  std::string t = good;
  const auto row = t.find("  H_right:\n") + std::string("  H_right:\n").size();
  const auto end = t.find('\n', row);
  // A row with 3 numbers.
  std::string three = t;
  three.replace(row, end - row, "    - [1, 2, 3]");
  EXPECT_NE(error_of(three).find("dlt.H_right: row 1: expected 4 numbers"), std::string::npos);
  std::string text = t;
  text.replace(row, end - row, "    - [1, 2, x, 4]");
  EXPECT_NE(error_of(text).find("dlt.H_right: row 1, column 3: expected a finite number, got 'x'"),
            std::string::npos);
  StereoModel flat = sample_model(ModelMethod::dlt);
  flat.H_left.leftCols<3>().row(2) = flat.H_left.leftCols<3>().row(0);
  EXPECT_NE(error_of(format_model(flat)).find("dlt.H_left: degenerate"), std::string::npos);
  StereoModel bad_r = sample_model(ModelMethod::refined);
  bad_r.right.R(0, 0) += 0.01;
  EXPECT_NE(error_of(format_model(bad_r)).find("refined.right.R: expected a rotation matrix"), std::string::npos);
}

TEST(ModelFile, FailedSaveLeavesThePreviousModel) {
  const fs::path dir = fs::temp_directory_path() / ("tdh_model_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "model.yaml").string();
  const StereoModel good = sample_model(ModelMethod::dlt);
  save_model(path, good);
  const std::string before = read_file(path);
  StereoModel broken = good;
  broken.H_left(1, 1) = std::nan("");
  EXPECT_THROW(save_model(path, broken), ConfigError);
  EXPECT_EQ(read_file(path), before);
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1);  // no temporary file left behind
  EXPECT_EQ(load_model(path).H_left, good.H_left);
  fs::remove_all(dir);
}

TEST(DistortionFile, RoundTripsAndValidates) {
  DistortionPair d;
  d.left = {875.0, 875.5, 319.5, 239.5, {0.018, 0.0}};
  d.right = {875.0, 875.0, 322.0, 241.0, {0.02, -0.001}};
  const DistortionPair b = parse_distortion(format_distortion(d), "dist.yaml");
  EXPECT_EQ(b.left.fy, 875.5);
  EXPECT_EQ(b.right.cx, 322.0);
  EXPECT_EQ(b.right.dist.k2, -0.001);
  try {
    parse_distortion("format: 1\nleft: {fx: 875, fy: 875, cx: 1, cy: 1, k1: 0, k2: 0}\n", "dist.yaml");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("dist.yaml: right: missing required key"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tdh::config
