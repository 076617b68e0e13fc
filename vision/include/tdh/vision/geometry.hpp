#pragma once
// 3-D lines from many points and their intersection with the gripper plane
// (thesis 4.4, Algorithm 4-1). Pure geometry in whatever frame the caller uses
// (the pipe axis is intersected in {0}, where the plane is z0 = h0).
#include "tdh/vision/frames.hpp"

#include <cstdint>
#include <span>

namespace tdh::vision {

enum class LineFitStatus : std::uint8_t {
  ok = 0,
  too_few_points,  // fewer than 2 points
  degenerate,      // all points (numerically) at one position: no direction
  invalid_input,   // NaN or infinite coordinates
};
const char* to_string(LineFitStatus s);

struct LineFit {
  LineFitStatus status = LineFitStatus::too_few_points;
  Vec3 point = Vec3::Zero();      // centroid of the points, on the line
  Vec3 direction = Vec3::UnitZ(); // unit; sign chosen so that direction.z() >= 0
  double rms_residual_m = 0.0;    // RMS orthogonal distance of the points to the line
  long n = 0;
  bool ok() const { return status == LineFitStatus::ok; }
};

// Total least-squares line: the centroid and the principal eigenvector of the
// scatter matrix minimise the sum of squared orthogonal distances. This
// generalises Step 1-2 of Algorithm 4-1 from two points to N. `min_extent_m`
// is the smallest principal spread that counts as a direction.
LineFit fit_line(std::span<const Vec3> points, double min_extent_m = 1e-9);

enum class PlaneIntersectionStatus : std::uint8_t {
  ok = 0,
  parallel,  // line parallel to the plane and off it: no solution
  in_plane,  // line inside the plane: infinitely many solutions
  invalid_input,
};
const char* to_string(PlaneIntersectionStatus s);

struct PlaneIntersection {
  PlaneIntersectionStatus status = PlaneIntersectionStatus::invalid_input;
  Vec3 point = Vec3::Zero();  // meaningful only when ok
  bool ok() const { return status == PlaneIntersectionStatus::ok; }
};

struct PlaneTolerance {
  double min_sin_angle = 1e-9;  // |direction.z| / |direction| below this counts as parallel
  double distance_m = 1e-9;     // a parallel line this close to the plane is in it
};

// Line (point, direction; direction need not be unit) with the plane z = h0
// (Algorithm 4-1 Step 3). Never divides by a zero dz: the parallel and
// in-plane cases of the algorithm are reported as statuses.
PlaneIntersection intersect_plane_z(const Vec3& point, const Vec3& direction, double h0_m,
                                    const PlaneTolerance& tol = {});
// Algorithm 4-1 as written: the line through two points.
PlaneIntersection intersect_plane_z_two_points(const Vec3& a, const Vec3& b, double h0_m,
                                               const PlaneTolerance& tol = {});

}  // namespace tdh::vision
