#include "tdh/service/reference_step.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace tdh::service {

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  const double hi = *mid;
  return 0.5 * (hi + *std::max_element(v.begin(), mid));
}

bool same_joints(const vision::Joints& a, const vision::Joints& b) {
  return std::abs(a.theta1_rad - b.theta1_rad) < 1e-6 && std::abs(a.d2_m - b.d2_m) < 1e-6 &&
         std::abs(a.theta3_rad - b.theta3_rad) < 1e-6;
}

}  // namespace

std::vector<SurveyPose> group_survey(const std::vector<vision::ReferencePoint>& points) {
  std::vector<SurveyPose> out;
  for (const auto& p : points) {
    if (out.empty() || !same_joints(out.back().joints, p.joints)) {
      SurveyPose s;
      s.joints = p.joints;
      s.line = p.line;
      out.push_back(s);
    }
    out.back().leds.push_back(p);
  }
  return out;
}

ReferenceStep::ReferenceStep(std::vector<SurveyPose> survey, ReferenceConfig cfg, std::vector<double> led_heights_m,
                             vision::TdhGeometry geometry)
    : survey_(std::move(survey)),
      cfg_(std::move(cfg)),
      heights_desc_(std::move(led_heights_m)),
      geometry_(geometry) {
  std::sort(heights_desc_.begin(), heights_desc_.end(), std::greater<>());
}

void ReferenceStep::start(int poses) {
  active_ = true;
  wanted_ = poses <= 0 ? static_cast<int>(survey_.size()) : std::min(poses, static_cast<int>(survey_.size()));
  last_recorded_ = 0;
  records_.assign(survey_.size(), Record{});
  why_.clear();
}

int ReferenceStep::recorded() const {
  int n = 0;
  for (const auto& r : records_) n += r.done ? 1 : 0;
  return n;
}

ReferenceStep::Verdict ReferenceStep::add(int pose, const vision::Joints& q, std::span<const vision::Vec2> left_px,
                                          std::span<const vision::Vec2> right_px) {
  if (!active_ || pose <= 0) return Verdict::ignored;
  if (pose > wanted_) {
    why_ = fmt::format("the PLC holds reference pose {}, but the step visits poses 1 to {} of the survey file", pose,
                       wanted_);
    return Verdict::refused;
  }
  Record& r = records_[static_cast<std::size_t>(pose - 1)];
  if (r.done) return Verdict::ignored;
  const std::size_t n = heights_desc_.size();
  if (left_px.size() != n || right_px.size() != n) return Verdict::ignored;
  const SurveyPose& s = survey_[static_cast<std::size_t>(pose - 1)];
  // The encoders must read the pose the survey was taken at.
  const double a3 = geometry_.a3_m;
  const double off = std::max({std::abs(q.d2_m - s.joints.d2_m), a3 * std::abs(q.theta1_rad - s.joints.theta1_rad),
                               a3 * std::abs(q.theta3_rad - s.joints.theta3_rad)});
  if (!(off <= cfg_.pose_tolerance_m)) {
    why_ = fmt::format(
        "reference pose {}: the encoders read theta1 {:.4f} rad, d2 {:.4f} m, theta3 {:.4f} rad, but the survey file's "
        "pose {} (line {}) was taught at theta1 {:.4f}, d2 {:.4f}, theta3 {:.4f} ({:.1f} mm off, tolerance {:.1f} mm)",
        pose, q.theta1_rad, q.d2_m, q.theta3_rad, pose, s.line, s.joints.theta1_rad, s.joints.d2_m,
        s.joints.theta3_rad, off * 1e3, cfg_.pose_tolerance_m * 1e3);
    return Verdict::refused;
  }
  std::vector<vision::Vec2> l(left_px.begin(), left_px.end()), rr(right_px.begin(), right_px.end());
  auto by_y = [](const vision::Vec2& a, const vision::Vec2& b) { return a.y() < b.y(); };
  std::sort(l.begin(), l.end(), by_y);
  std::sort(rr.begin(), rr.end(), by_y);
  if (r.left.empty()) {
    r.left.resize(n);
    r.right.resize(n);
  }
  for (std::size_t k = 0; k < n; ++k) {
    r.left[k].push_back(l[k]);
    r.right[k].push_back(rr[k]);
  }
  r.q.push_back(q);
  if (static_cast<int>(r.q.size()) < cfg_.frames_per_pose) return Verdict::counted;
  auto med = [](const std::vector<vision::Vec2>& v, int c) {
    std::vector<double> x;
    for (const auto& p : v) x.push_back(p(c));
    return median(x);
  };
  r.left_px.resize(n);
  r.right_px.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    r.left_px[k] = {med(r.left[k], 0), med(r.left[k], 1)};
    r.right_px[k] = {med(r.right[k], 0), med(r.right[k], 1)};
  }
  std::vector<double> t1, d2, t3;
  for (const auto& j : r.q) {
    t1.push_back(j.theta1_rad);
    d2.push_back(j.d2_m);
    t3.push_back(j.theta3_rad);
  }
  r.joints = {median(t1), median(d2), median(t3)};
  r.done = true;
  last_recorded_ = pose;
  return Verdict::recorded;
}

std::vector<vision::ReferencePoint> ReferenceStep::points() const {
  std::vector<vision::ReferencePoint> out;
  for (std::size_t i = 0; i < records_.size(); ++i) {
    const Record& r = records_[i];
    if (!r.done) continue;
    // The survey moved from the pose as taught to the pose held now.
    const vision::Vec3 moved = vision::forward(geometry_, r.joints) - vision::forward(geometry_, survey_[i].joints);
    for (const vision::ReferencePoint& sp : survey_[i].leds) {
      // The LED of this survey row: the tool's LED of its height.
      std::size_t k = 0;
      double best = INFINITY;
      for (std::size_t j = 0; j < heights_desc_.size(); ++j) {
        if (std::abs(heights_desc_[j] - sp.led_height_m) < best) {
          best = std::abs(heights_desc_[j] - sp.led_height_m);
          k = j;
        }
      }
      vision::ReferencePoint p = sp;
      p.surveyed_p0 += moved;
      p.joints = r.joints;
      p.left_px = r.left_px[k];
      p.right_px = r.right_px[k];
      out.push_back(p);
    }
  }
  return out;
}

}  // namespace tdh::service
