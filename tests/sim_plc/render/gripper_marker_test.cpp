// The gripper marker on rendered pairs: drawn where the gripper really is,
// found near where the model and forward kinematics predict it; a camera
// knocked in its mount shows as that camera's offset (tilt and pan about
// f * angle, roll as far as the marker is from the principal point).
#include "render_fixtures.hpp"

#include "tdh/config/model_file.hpp"

#include "tdh/vision/detect_leds.hpp"
#include "tdh/vision/frames.hpp"
#include "tdh/vision/gripper_marker.hpp"
#include "tdh/vision/triangulation.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdio>
#include <string>

namespace tdh::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

// The model of the unknocked rig, with the arm sag the default world has
// (what an in-situ calibration estimates, thesis 6.1.5).
vision::StereoModel true_model(const World& w) {
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = w.rig.image;
  m.left = w.rig.left;
  m.right = w.rig.right;
  const auto& lim = w.robot.geometry.limits;
  m.arm_sag = vision::ArmSag{lim.d2_max_m, w.robot.arm_error.size_m / (lim.d2_max_m - lim.d2_min_m)};
  return m;
}

// The robot tracking a pipe: the gripper in the gripper plane ahead of the torso.
WorldState tracking_state(const World& w, const Joints& q) {
  WorldState s;
  s.true_joints = q;
  s.true_gripper_p0 = true_gripper_point(w.robot, q);
  return s;
}

World knocked(World w, bool right, const Vec3& deg) {
  CameraSpec& c = right ? w.rig_spec.right : w.rig_spec.left;
  c.misalign_deg += deg;
  w.rig = build_rig(w.rig_spec);
  return w;
}

// Where the knocked rig really shows the marker minus where the model predicts it, per camera.
std::pair<Vec2, Vec2> true_shift(const World& w, const World& k, const vision::StereoModel& m, const Joints& q) {
  const Vec3 p1 = vision::base_to_torso(
      q.theta1_rad, true_marker_point(k.robot, k.marker, q, true_gripper_point(k.robot, q)));
  const vision::MarkerCheck pred = vision::predict_marker(m, w.robot.geometry, q, w.marker.offset, {});
  return {*vision::project(k.rig.left, p1) - pred.left.predicted_px,
          *vision::project(k.rig.right, p1) - pred.right.predicted_px};
}

const Joints kTrack{0.0, 0.70, -M_PI / 2};   // gripper at y0 = 1.7 m, straight ahead
const Joints kAside{-0.35, 0.95, -1.25};     // torso turned, arm reaching out and across

TEST(GripperMarker, UnknockedRigFindsTheMarkerWithinAFewTenthsOfAPixelOfItsPrediction) {
  const World w = default_world();
  ASSERT_TRUE(w.marker.enabled);  // on in the default world
  const vision::StereoModel m = true_model(w);
  StereoRenderer r(w, {}, 7);
  double worst = 0.0;
  int n = 0;
  for (double t1 : {-0.3, 0.0, 0.2}) {
    for (double d2 : {0.55, 0.75, 1.0}) {
      for (double t3 : {-1.9, -1.5708, -1.3}) {
        const Joints q{t1, d2, t3};
        const StereoPair img = r.render(tracking_state(w, q), static_cast<std::uint64_t>(n));
        const vision::MarkerCheck c = vision::check_marker(img.left, img.right, m, w.robot.geometry, q, w.marker.offset, {});
        ASSERT_TRUE(c.ok()) << c.why << " at " << t1 << ", " << d2 << ", " << t3;
        worst = std::max({worst, c.left.offset_px.norm(), c.right.offset_px.norm()});
        EXPECT_LT(c.epipolar_px, 0.5);
        EXPECT_GT(c.left.contrast_dn, 60);
        ++n;
      }
    }
  }
  std::printf("unknocked: worst offset %.3f px over %d poses\n", worst, n);
  EXPECT_LT(worst, 0.4);
}

TEST(GripperMarker, KnockedCameraShowsAsItsOwnOffset) {
  const World w = default_world();
  const vision::StereoModel m = true_model(w);
  for (bool right : {false, true}) {
    for (int axis = 0; axis < 3; ++axis) {
      for (double deg : {0.3, 0.5, 1.0, 2.0}) {
        Vec3 a = Vec3::Zero();
        a[axis] = deg;
        const World k = knocked(w, right, a);
        StereoRenderer r(k, {}, 11);
        const Joints q = axis == 2 ? kAside : kTrack;  // roll moves a pixel by its distance from the centre
        const StereoPair img = r.render(tracking_state(k, q), 1);
        const vision::MarkerCheck c = vision::check_marker(img.left, img.right, m, w.robot.geometry, q, w.marker.offset, {});
        ASSERT_TRUE(c.ok()) << c.why;
        const auto [tl, tr] = true_shift(w, k, m, q);
        const Vec2 knocked_off = right ? c.right.offset_px : c.left.offset_px;
        const Vec2 other_off = right ? c.left.offset_px : c.right.offset_px;
        const Vec2 truth = right ? tr : tl;
        std::printf("%s %s %.1f deg: knocked camera %.2f px (true %.2f), other %.2f px, epipolar %.2f px\n",
                    right ? "right" : "left", axis == 0 ? "tilt" : axis == 1 ? "pan" : "roll", deg,
                    knocked_off.norm(), truth.norm(), other_off.norm(), c.epipolar_px);
        // The offset found is the camera's true shift of the marker ...
        EXPECT_LT((knocked_off - truth).norm(), 0.4);
        EXPECT_LT(other_off.norm(), 0.4);
        // ... about f * angle for tilt and pan (4.6 px per 0.3 deg at f = 875).
        if (axis < 2) {
          EXPECT_GT(knocked_off.norm(), 0.85 * 875.0 * deg * kDeg);
        }
        // A roll moves the marker by its distance from the camera's centre
        // (here 155 px in the left image, 27 px in the right): named when it shows.
        else if (truth.norm() > 2.0) {
          EXPECT_GT(knocked_off.norm(), 3.0 * other_off.norm());
        }
      }
    }
  }
}

TEST(GripperMarker, RefusesWithAReasonWhenOutsideTheImageHiddenOrAmbiguous) {
  const World w = default_world();
  const vision::StereoModel m = true_model(w);
  StereoRenderer r(w, {}, 3);
  // Far out to the side: outside the images.
  {
    vision::MarkerOffset aside = w.marker.offset;
    aside.side_m = 2.0;
    const vision::MarkerCheck c = vision::predict_marker(m, w.robot.geometry, kTrack, aside, {});
    EXPECT_EQ(c.status, vision::MarkerStatus::outside_image);
    EXPECT_NE(c.why.find("image"), std::string::npos);
  }
  // The marker switched off in the world: nothing bright near the prediction.
  {
    World off = w;
    off.marker.enabled = false;
    StereoRenderer ro(off, {}, 3);
    const StereoPair img = ro.render(tracking_state(off, kTrack), 0);
    const vision::MarkerCheck c = vision::check_marker(img.left, img.right, m, w.robot.geometry, kTrack, w.marker.offset, {});
    EXPECT_EQ(c.status, vision::MarkerStatus::not_visible);
    EXPECT_NE(c.why.find("left image"), std::string::npos) << c.why;
  }
  // A pipe standing between the cameras and the marker.
  {
    WorldState s = tracking_state(w, kTrack);
    const vision::MarkerCheck free = vision::predict_marker(m, w.robot.geometry, kTrack, w.marker.offset, {});
    const Vec3 mk = free.predicted_p0;
    const Vec3 cam0 = vision::torso_to_base(kTrack.theta1_rad, w.rig.left.centre_torso());
    const Vec3 mid = cam0 + 0.6 * (mk - cam0);  // on the left camera's sight line, at 60 %
    s.pipes.push_back(testing::hanging_pipe(mid.x(), mid.y(), 0.0, 0.0));
    vision::MarkerPipe pipe{s.pipes[0].grab_point_m, Vec3::UnitZ(), 0.073};
    const vision::MarkerCheck c = vision::predict_marker(m, w.robot.geometry, kTrack, w.marker.offset, {}, pipe);
    EXPECT_EQ(c.status, vision::MarkerStatus::behind_pipe) << c.why;
    EXPECT_NE(c.why.find("left image"), std::string::npos) << c.why;
    // ... and the renderer hides it there too.
    const StereoPair img = r.render(s, 0);
    vision::MarkerCheck seen = free;
    vision::find_marker(img.left, {}, seen.left);
    vision::find_marker(img.right, {}, seen.right);
    EXPECT_NE(seen.left.status, vision::MarkerStatus::ok);
  }
  // Two LEDs in the search window: refused, not guessed.
  {
    World twice = w;
    StereoRenderer r2(twice, {}, 3);
    WorldState s = tracking_state(w, kTrack);
    s.led_tool_mounted = true;  // mounted, dark: the marker is drawn; one tool LED lit beside it below
    StereoPair img = r.render(s, 0);
    const vision::MarkerCheck pred = vision::predict_marker(m, w.robot.geometry, kTrack, w.marker.offset, {});
    // A second LED-like spot 10 px from the marker in the left image.
    const int x = static_cast<int>(pred.left.predicted_px.x()) + 10, y = static_cast<int>(pred.left.predicted_px.y());
    for (int dy = -2; dy <= 2; ++dy)
      for (int dx = -2; dx <= 2; ++dx) img.left.at<std::uint8_t>(y + dy, x + dx) = 255;
    const vision::MarkerCheck c = vision::check_marker(img.left, img.right, m, w.robot.geometry, kTrack, w.marker.offset, {});
    EXPECT_EQ(c.status, vision::MarkerStatus::ambiguous) << c.why;
  }
}

// A frame of the default world's trip-out kept by the image log: in the
// right image the marker is all but hidden behind a racked stand (a sliver
// one pixel wide shows at its edge), and the search window is mostly the
// stands' dark, so its half-contrast level fell at the sky's grey; a patch of
// the sky's noise 31 px below the prediction was taken for the LED, for 2.6 s,
// and flagged the right camera as knocked. A blob must stand out from its own
// surroundings, and be like the LED of the other image.
TEST(GripperMarker, NeitherTheSkyBetweenStandsNorAGlintUnlikeTheOtherLedIsTheMarker) {
  const std::string dir = std::string(TDH_SOURCE_DIR) + "/tests/sim_plc/render/data/marker_glint/";
  const vision::StereoModel m = config::load_model(dir + "model.yaml");
  const cv::Mat left = cv::imread(dir + "left.png", cv::IMREAD_GRAYSCALE);
  cv::Mat right = cv::imread(dir + "right.png", cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(left.empty());
  ASSERT_FALSE(right.empty());
  const World w = default_world();
  const Joints q{0.160678, 0.6474009076699642, -1.57083};  // result.json's joints
  const vision::MarkerCheck c = vision::check_marker(left, right, m, w.robot.geometry, q, w.marker.offset, {});
  EXPECT_LT(c.left.offset_px.norm(), 1.0);  // the LED itself, where predicted
  EXPECT_EQ(c.left.peak_dn, 255);
  EXPECT_EQ(c.status, vision::MarkerStatus::not_visible) << c.why;
  EXPECT_NE(c.why.find("right image"), std::string::npos) << c.why;

  // A glint on the dark stand inside the right window, as bright over the
  // stand as an LED but dimmer than the left image's LED: not the marker.
  const int gx = static_cast<int>(c.right.predicted_px.x()) - 12, gy = static_cast<int>(c.right.predicted_px.y()) + 20;
  ASSERT_LT(right.at<std::uint8_t>(gy, gx), 40);  // on the stand
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) right.at<std::uint8_t>(gy + dy, gx + dx) = 150;
  const vision::MarkerCheck g = vision::check_marker(left, right, m, w.robot.geometry, q, w.marker.offset, {});
  EXPECT_EQ(g.right.peak_dn, 150);
  EXPECT_EQ(g.status, vision::MarkerStatus::unlike) << g.why;
  EXPECT_NE(g.why.find("peak 255 / 150 DN"), std::string::npos) << g.why;

  // The same LED in both images passes: the rendered marker's peak and area
  // differ little between the cameras, wherever the gripper is.
  vision::MarkerFinderConfig strict;
  const StereoRenderer r(w, {}, 9);
  int n = 0;
  for (double t1 : {-0.3, 0.2})
    for (double d2 : {0.55, 1.0})
      for (double t3 : {-1.9, -1.3}) {
        const Joints qq{t1, d2, t3};
        const StereoPair img = r.render(tracking_state(w, qq), static_cast<std::uint64_t>(n++));
        const vision::MarkerCheck ok = vision::check_marker(img.left, img.right, true_model(w), w.robot.geometry, qq,
                                                            w.marker.offset, strict);
        EXPECT_TRUE(ok.ok()) << ok.why;
        EXPECT_LT(std::max(ok.left.peak_dn, ok.right.peak_dn) / double(std::min(ok.left.peak_dn, ok.right.peak_dn)), 1.25);
      }
}

TEST(GripperMarker, NotDrawnWhileTheCalibrationToolIsLit) {
  const World w = default_world();
  StereoRenderer r(w, {}, 5);
  const Joints q{0.0, 0.85, -1.5708};
  const StereoPair lit = r.render(testing::led_state(w, q), 0);
  // The tool's four LEDs only: the marker would be a fifth.
  EXPECT_EQ(vision::detect_leds(lit.left).blobs.size(), 4u);
  EXPECT_EQ(vision::detect_leds(lit.right).blobs.size(), 4u);
  WorldState dark = testing::led_state(w, q);
  dark.leds_on = false;
  const StereoPair unlit = r.render(dark, 0);
  EXPECT_EQ(vision::detect_leds(unlit.left).blobs.size(), 1u);  // the marker
}

}  // namespace
}  // namespace tdh::sim
