#include "tdh/vision/least_squares.hpp"

#include "calibration_fixture.hpp"
#include "tdh/vision/calibration.hpp"

#include <gtest/gtest.h>

#include <random>

namespace tdh::vision {
namespace {

using Vec4 = Eigen::Vector4d;

// A linear model v = phi^T theta with known theta and well-spread rows.
struct Linear4 {
  Vec4 theta{0.5, -2.0, 3.25, 10.0};
  std::mt19937 gen{3};
  std::uniform_real_distribution<double> u{-1.0, 1.0};
  Vec4 row() { return Vec4(u(gen), u(gen), u(gen), 1.0); }
};

void add_points(LsAccumulator<4>& acc, Linear4& m, int n) {
  for (int i = 0; i < n; ++i) {
    const Vec4 phi = m.row();
    acc.add_row(phi, phi.dot(m.theta));
    acc.add_point(phi.head<3>());
  }
}

TEST(IterativeLeastSquares, RecoversExactParametersFromNoiseFreeRows) {
  Linear4 m;
  LsAccumulator<4> acc;
  add_points(acc, m, 200);  // crosses several internal blocks of 64 rows
  const auto s = acc.solve();
  ASSERT_TRUE(s.ok()) << s.reason;
  EXPECT_LT((s.theta - m.theta).norm(), 1e-12);
  // rss comes from V^T V - 2 theta^T Phi^T V + theta^T Phi^T Phi theta, which
  // cancels: about 1e-16 of V^T V (~2e4 here) is the floor.
  EXPECT_LT(s.rss, 1e-9);
  EXPECT_EQ(s.rows, 200);
  EXPECT_EQ(s.points, 200);
}

TEST(IterativeLeastSquares, MergedAccumulatorsEqualTheOneShotAccumulator) {
  Linear4 m;
  std::normal_distribution<double> g(0.0, 0.01);
  std::vector<std::pair<Vec4, double>> rows;
  for (int i = 0; i < 150; ++i) {
    const Vec4 phi = m.row();
    rows.emplace_back(phi, phi.dot(m.theta) + g(m.gen));
  }
  LsAccumulator<4> all, first, second;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    all.add_row(rows[i].first, rows[i].second);
    all.add_point(rows[i].first.head<3>());
    LsAccumulator<4>& part = i < 97 ? first : second;  // split 97 + 53: neither a multiple of the block
    part.add_row(rows[i].first, rows[i].second);
    part.add_point(rows[i].first.head<3>());
  }
  first += second;
  EXPECT_EQ(first.rows(), all.rows());
  EXPECT_EQ(first.points(), all.points());
  EXPECT_LT((first.normal_matrix() - all.normal_matrix()).norm(), 1e-12 * all.normal_matrix().norm());
  const auto s1 = all.solve(), s2 = first.solve();
  ASSERT_TRUE(s1.ok() && s2.ok());
  EXPECT_LT((s1.theta - s2.theta).norm(), 1e-12);
  EXPECT_NEAR(s1.rss, s2.rss, 1e-9);
  // The noise of 0.01 shows up in the residual RMS.
  EXPECT_NEAR(s1.rms(), 0.01, 0.003);
}

TEST(IterativeLeastSquares, ResidualSumOfSquaresMatchesADirectComputation) {
  Linear4 m;
  LsAccumulator<4> acc;
  std::vector<std::pair<Vec4, double>> rows;
  std::normal_distribution<double> g(0.0, 0.1);
  for (int i = 0; i < 100; ++i) {
    const Vec4 phi = m.row();
    const double v = phi.dot(m.theta) + g(m.gen);
    acc.add_row(phi, v);
    acc.add_point(phi.head<3>());
    rows.emplace_back(phi, v);
  }
  const auto s = acc.solve();
  ASSERT_TRUE(s.ok());
  double rss = 0.0;
  for (const auto& [phi, v] : rows) rss += std::pow(v - phi.dot(s.theta), 2);
  EXPECT_NEAR(s.rss, rss, 1e-9 * rss);
}

TEST(IterativeLeastSquares, AColumnThatIsNeverExcitedIsIllConditioned) {
  LsAccumulator<4> acc;
  Linear4 m;
  for (int i = 0; i < 50; ++i) {
    Vec4 phi = m.row();
    phi(2) = 0.0;
    acc.add_row(phi, phi.dot(m.theta));
    acc.add_point(Vec3(m.u(m.gen), m.u(m.gen), m.u(m.gen)));
  }
  const auto s = acc.solve();
  EXPECT_EQ(s.status, LsStatus::ill_conditioned);
  EXPECT_NE(s.reason.find("parameter 3"), std::string::npos) << s.reason;
}

TEST(IterativeLeastSquares, TwoProportionalColumnsAreIllConditioned) {
  LsAccumulator<4> acc;
  Linear4 m;
  for (int i = 0; i < 50; ++i) {
    Vec4 phi = m.row();
    phi(1) = 2.0 * phi(0);
    acc.add_row(phi, phi.dot(m.theta));
    acc.add_point(Vec3(m.u(m.gen), m.u(m.gen), m.u(m.gen)));
  }
  const auto s = acc.solve();
  EXPECT_EQ(s.status, LsStatus::ill_conditioned);
  EXPECT_LT(s.reciprocal_condition, 1e-13);
}

TEST(IterativeLeastSquares, NanInTheDataIsInvalidInput) {
  Linear4 m;
  LsAccumulator<4> acc;
  add_points(acc, m, 20);
  acc.add_row(Vec4(1, 2, std::nan(""), 1), 0.0);
  EXPECT_EQ(acc.solve().status, LsStatus::invalid_input);
}

// The refusals on real DLT data, with the reasons a technician reads.
std::vector<CalibrationSample> clean_sweep(testing::SweepOptions o) {
  return testing::sweep(testing::make_rig(), o);
}

TEST(DltExcitation, FivePointsAreRefused) {
  testing::SweepOptions o;
  o.positions = 5;
  o.led_heights_m = {0.085};
  auto samples = clean_sweep(o);
  ASSERT_EQ(samples.size(), 5u);
  // Even at different heights, five points cannot fix eleven parameters.
  for (std::size_t i = 0; i < samples.size(); ++i) samples[i].p0.z() += 0.07 * static_cast<double>(i);
  const auto r = calibrate_dlt(samples, ImageSize{});
  EXPECT_EQ(r.status, LsStatus::too_few_points);
  EXPECT_NE(r.reason.find("only 5"), std::string::npos) << r.reason;
  EXPECT_EQ(calibrate_sdlt(samples, ImageSize{}).status, LsStatus::too_few_points);
}

TEST(DltExcitation, SixGoodPointsAreEnoughForTheExcitationChecks) {
  testing::SweepOptions o;
  o.positions = 2;
  o.led_heights_m = {0.085, 0.285, 0.385};
  const auto samples = clean_sweep(o);
  ASSERT_EQ(samples.size(), 6u);
  // Six points on two vertical bars are still coplanar: refused as such, not as "too few".
  EXPECT_EQ(calibrate_dlt(samples, ImageSize{}).status, LsStatus::coplanar_points);
}

TEST(DltExcitation, OneLedHeightIsRefusedWithTheRemedy) {
  testing::SweepOptions o;
  o.positions = 200;
  o.led_heights_m = {0.185};
  const auto r = calibrate_dlt(clean_sweep(o), ImageSize{});
  EXPECT_EQ(r.status, LsStatus::single_height);
  EXPECT_NE(r.reason.find("add LEDs at other heights"), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("left camera"), std::string::npos) << r.reason;
  EXPECT_EQ(calibrate_sdlt(clean_sweep(o), ImageSize{}).status, LsStatus::single_height);
  EXPECT_EQ(calibrate_dlt_hartley(clean_sweep(o), ImageSize{}).status, LsStatus::single_height);
}

TEST(DltExcitation, PointsOnATiltedPlaneAreRefusedAsCoplanar) {
  testing::SweepOptions o;
  o.positions = 200;
  auto samples = clean_sweep(o);
  // Put every LED on the plane z0 = 0.1 + 0.3 (y0 - 1.5): heights vary, but the set is flat.
  const auto rig = testing::make_rig();
  for (auto& s : samples) {
    s.p0.z() = 0.1 + 0.3 * (s.p0.y() - 1.5);
    s.left_px = *project(rig.left, torso_point(s));
    s.right_px = *project(rig.right, torso_point(s));
  }
  const auto r = calibrate_dlt(samples, ImageSize{});
  EXPECT_EQ(r.status, LsStatus::coplanar_points);
  EXPECT_NE(r.reason.find("plane"), std::string::npos) << r.reason;
}

TEST(DltExcitation, PointsOnOneVerticalBarAreRefusedAsCollinear) {
  testing::SweepOptions o;
  o.positions = 1;
  o.led_heights_m = {0.085, 0.135, 0.185, 0.235, 0.285, 0.335, 0.385};
  const auto r = calibrate_dlt(clean_sweep(o), ImageSize{});
  EXPECT_EQ(r.status, LsStatus::collinear_points);
}

TEST(PointSpread, MergeAndPrincipalSpreads) {
  PointSpread a, b, all;
  for (int i = 0; i < 10; ++i) {
    const Vec3 p(i * 0.1, 0.5 * (i % 2), 2.0);
    (i < 4 ? a : b).add(p);
    all.add(p);
  }
  a += b;
  EXPECT_EQ(a.count(), 10);
  EXPECT_LT((a.covariance() - all.covariance()).norm(), 1e-15);
  EXPECT_NEAR(a.principal_spreads()(2), 0.0, 1e-9);  // all at z = 2: a plane
  EXPECT_NEAR(a.spread_along(Vec3::UnitY()), 0.25, 1e-12);
  EXPECT_NEAR(a.mean().z(), 2.0, 1e-15);
}

}  // namespace
}  // namespace tdh::vision
