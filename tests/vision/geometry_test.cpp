#include "tdh/vision/geometry.hpp"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace tdh::vision {
namespace {

TEST(LineFit, PointsOnALineGiveThatLineExactly) {
  const Vec3 p0(0.3, 1.8, 0.5), d = Vec3(0.05, -0.02, 1.0).normalized();
  std::vector<Vec3> pts;
  for (int i = 0; i < 20; ++i) pts.push_back(p0 + (0.1 * i - 0.7) * d);
  const LineFit f = fit_line(pts);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f.n, 20);
  EXPECT_NEAR(f.direction.norm(), 1.0, 1e-12);
  EXPECT_LT((f.direction - d).norm(), 1e-12);  // sign: direction.z >= 0
  EXPECT_LT(f.rms_residual_m, 1e-12);
  // The centroid is on the line.
  const Vec3 off = f.point - p0;
  EXPECT_LT((off - off.dot(d) * d).norm(), 1e-12);
}

TEST(LineFit, RmsResidualIsTheOrthogonalNoise) {
  std::mt19937 gen(5);
  std::normal_distribution<double> n(0.0, 0.002);
  std::vector<Vec3> pts;
  for (int i = 0; i < 2000; ++i) {
    // Vertical pipe axis at (0.1, 1.7); noise only across the axis.
    pts.emplace_back(0.1 + n(gen), 1.7 + n(gen), 0.001 * i);
  }
  const LineFit f = fit_line(pts);
  ASSERT_TRUE(f.ok());
  EXPECT_NEAR(f.rms_residual_m, 0.002 * std::sqrt(2.0), 0.0002);
  EXPECT_GT(f.direction.z(), 0.9999);
}

TEST(LineFit, TwoPointsAreEnoughAndOneIsNot) {
  const std::vector<Vec3> one{Vec3(1, 2, 3)};
  EXPECT_EQ(fit_line(one).status, LineFitStatus::too_few_points);
  const std::vector<Vec3> two{Vec3(1, 2, 3), Vec3(1, 2, 5)};
  const LineFit f = fit_line(two);
  ASSERT_TRUE(f.ok());
  EXPECT_LT((f.direction - Vec3::UnitZ()).norm(), 1e-12);
  EXPECT_LT((f.point - Vec3(1, 2, 4)).norm(), 1e-12);
}

TEST(LineFit, CoincidentPointsAndNanAreReported) {
  const std::vector<Vec3> same(5, Vec3(0.2, 1.5, 0.3));
  EXPECT_EQ(fit_line(same).status, LineFitStatus::degenerate);
  std::vector<Vec3> bad{Vec3(0, 0, 0), Vec3(0, 0, std::nan(""))};
  EXPECT_EQ(fit_line(bad).status, LineFitStatus::invalid_input);
}

TEST(Algorithm41, IntersectsTheGripperPlane) {
  // Pipe axis through (0.1, 1.8, 1.0) leaning by (0.02, 0.03) per metre of height.
  const Vec3 p(0.1, 1.8, 1.0), d(0.02, 0.03, 1.0);
  const PlaneIntersection r = intersect_plane_z(p, d, 0.0);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r.point.x(), 0.08, 1e-12);
  EXPECT_NEAR(r.point.y(), 1.77, 1e-12);
  EXPECT_EQ(r.point.z(), 0.0);
  // The same from two points, as the thesis writes Step 3.
  const PlaneIntersection r2 = intersect_plane_z_two_points(p, p + 0.5 * d, 0.0);
  ASSERT_TRUE(r2.ok());
  EXPECT_LT((r2.point - r.point).norm(), 1e-12);
  // Direction sign does not matter.
  EXPECT_LT((intersect_plane_z(p, -d, 0.0).point - r.point).norm(), 1e-12);
}

TEST(Algorithm41, ParallelLineHasNoSolution) {
  const PlaneIntersection r = intersect_plane_z(Vec3(0, 1.8, 0.4), Vec3(1, 0.2, 0), 0.0);
  EXPECT_EQ(r.status, PlaneIntersectionStatus::parallel);
  EXPECT_EQ(intersect_plane_z_two_points(Vec3(0, 1.8, 0.4), Vec3(1, 2, 0.4), 0.0).status,
            PlaneIntersectionStatus::parallel);
}

TEST(Algorithm41, LineInThePlaneHasInfinitelyManySolutions) {
  EXPECT_EQ(intersect_plane_z(Vec3(0, 1.8, 0.25), Vec3(1, 0.2, 0), 0.25).status, PlaneIntersectionStatus::in_plane);
  EXPECT_EQ(intersect_plane_z_two_points(Vec3(0, 1.8, 0.25), Vec3(1, 2, 0.25), 0.25).status,
            PlaneIntersectionStatus::in_plane);
}

TEST(Algorithm41, ToleranceDecidesNearlyParallelLines) {
  const Vec3 p(0, 1.8, 0.4), d(1.0, 0.0, 1e-12);
  EXPECT_EQ(intersect_plane_z(p, d, 0.0).status, PlaneIntersectionStatus::parallel);
  PlaneTolerance strict;
  strict.min_sin_angle = 1e-15;
  const PlaneIntersection r = intersect_plane_z(p, d, 0.0, strict);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r.point.x(), -0.4e12, 1e3);
}

TEST(Algorithm41, InvalidInputIsReported) {
  EXPECT_EQ(intersect_plane_z(Vec3(0, 0, 1), Vec3::Zero(), 0.0).status, PlaneIntersectionStatus::invalid_input);
  EXPECT_EQ(intersect_plane_z(Vec3(0, 0, std::nan("")), Vec3::UnitZ(), 0.0).status,
            PlaneIntersectionStatus::invalid_input);
  EXPECT_EQ(intersect_plane_z_two_points(Vec3(1, 1, 1), Vec3(1, 1, 1), 0.0).status,
            PlaneIntersectionStatus::invalid_input);
}

}  // namespace
}  // namespace tdh::vision
