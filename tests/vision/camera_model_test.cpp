#include "tdh/vision/camera_model.hpp"

#include <gtest/gtest.h>

namespace tdh::vision {
namespace {

PinholeCamera edge_distorted_camera(double k1, double k2) {
  PinholeCamera cam;
  cam.dist = {k1, k2};
  return cam;
}

TEST(Distortion, UndistortInvertsDistortToAMillipixelOverTheWholeImage) {
  for (double k1 : {-0.08, -0.02, 0.0, 0.02, 0.06}) {
    PinholeCamera cam = edge_distorted_camera(k1, 0.3 * k1);
    double worst = 0.0;
    for (int y = 0; y < 480; y += 8) {
      for (int x = 0; x < 640; x += 8) {
        Vec2 observed(x, y);
        Vec2 back = distort_pixel(cam, undistort_pixel(cam, observed));
        worst = std::max(worst, (back - observed).norm());
      }
    }
    EXPECT_LT(worst, 1e-3) << "k1=" << k1;
  }
}

TEST(Distortion, EdgeDisplacementHasThePhysicalSign) {
  PinholeCamera cam = edge_distorted_camera(0.02, 0.0);
  Vec2 corner(639, 479);
  Vec2 ideal = undistort_pixel(cam, corner);
  // Positive k1 (pincushion) pushes edge points outwards, so the ideal point is inside.
  EXPECT_LT((ideal - Vec2(cam.cx, cam.cy)).norm(), (corner - Vec2(cam.cx, cam.cy)).norm());
  EXPECT_NEAR((ideal - corner).norm(), 1.6, 0.5);  // "1-2 px at the edges" (DESIGN.md section 5)
  EXPECT_TRUE(undistort_pixel(cam, Vec2(cam.cx, cam.cy)).isApprox(Vec2(cam.cx, cam.cy)));
}

TEST(Projection, LinearProjectionMatrixAgreesWithUndistortedProjection) {
  PinholeCamera cam = camera_looking(Vec3(-0.265, -1.9, 0.0), Vec3(0, 1.0, 1.0), Vec3(1, 0, 0), 875, 870, 322, 241,
                                     {0.02, 0.0});
  Vec3 p(0.1, -0.2, 1.8);
  auto ideal = project_undistorted(cam, p);
  ASSERT_TRUE(ideal);
  Eigen::Vector3d h = cam.projection_matrix() * p.homogeneous();
  EXPECT_NEAR(h.x() / h.z(), ideal->x(), 1e-9);
  EXPECT_NEAR(h.y() / h.z(), ideal->y(), 1e-9);
  auto observed = project(cam, p);
  ASSERT_TRUE(observed);
  EXPECT_TRUE(undistort_pixel(cam, *observed).isApprox(*ideal, 1e-9));
  EXPECT_TRUE(cam.centre_torso().isApprox(Vec3(-0.265, -1.9, 0.0), 1e-12));
}

TEST(Projection, PointBehindTheCameraIsNotProjected) {
  PinholeCamera cam;
  EXPECT_FALSE(project(cam, Vec3(0, 0, -1)));
  EXPECT_FALSE(project_undistorted(cam, Vec3(0, 0, 0)));
}

}  // namespace
}  // namespace tdh::vision
