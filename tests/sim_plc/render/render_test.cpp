#include "render_fixtures.hpp"

#include "tdh/sim/stereo_renderer.hpp"
#include "tdh/vision/frames.hpp"

#include "tdh/config/config_error.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>

namespace tdh::sim {
namespace {

TEST(StereoRenderer, SameSeedAndFrameGiveIdenticalImagesAndOtherFramesOtherNoise) {
  const World w = default_world();
  StereoRenderer r(w, {}, 7);
  WorldState s;
  s.pipes.push_back(testing::hanging_pipe(0.1, 1.7, 0.02, -0.01));
  s.racked = default_racked_pipes();
  const StereoPair a = r.render(s, 5);
  const StereoPair b = r.render(s, 5);
  const StereoPair c = r.render(s, 6);
  EXPECT_EQ(cv::norm(a.left, b.left, cv::NORM_L1), 0.0);
  EXPECT_EQ(cv::norm(a.right, b.right, cv::NORM_L1), 0.0);
  EXPECT_GT(cv::norm(a.left, c.left, cv::NORM_L1), 0.0);
  EXPECT_EQ(a.left.type(), CV_8UC1);
  EXPECT_EQ(a.left.cols, 640);
  EXPECT_EQ(a.left.rows, 480);
}

// The pipe's dark silhouette has the perspective width of a 73 mm cylinder at
// its distance, and its centre on the projected axis.
TEST(StereoRenderer, PipeSilhouetteHasPerspectiveWidthAndSitsOnTheProjectedAxis) {
  const World w = default_world();
  RenderOptions o;
  o.noise_sigma_dn = 0.0;
  o.draw_rig_clutter = false;
  StereoRenderer r(w, o, 1);
  WorldState s;
  s.true_joints.theta1_rad = 0.2;
  // Ahead of the turned torso ({1}'s z axis is (-sin, cos, 0) in {0}), 10 cm to its right.
  const PipeState pipe =
      testing::hanging_pipe(-1.8 * std::sin(0.2) + 0.1 * std::cos(0.2), 1.8 * std::cos(0.2) + 0.1 * std::sin(0.2), 0.0, 0.0);
  s.pipes.push_back(pipe);
  const StereoPair img = r.render(s, 0);
  // The axis point at z0 = 0 and the 73 mm width there.
  const Vec3 p1 = vision::base_to_torso(0.2, pipe.grab_point_m);
  const auto c = vision::project(w.rig.left, p1);
  ASSERT_TRUE(c);
  const double depth = w.rig.left.to_camera(p1).z();
  const double expected_width = w.rig.left.fx * 0.073 / depth;
  const int y = static_cast<int>(std::lround(c->y()));
  const std::uint8_t* row = img.left.ptr<std::uint8_t>(y);
  // Edges where the row crosses half way between the backdrop and the band
  // next to each edge, interpolated between pixels.
  const int cx = static_cast<int>(std::lround(c->x()));
  const double bg = 0.5 * (row[cx - 30] + row[cx + 30]);
  int a = cx, b = cx;
  while (row[a - 1] < 0.5 * (bg + row[cx])) --a;
  while (row[b + 1] < 0.5 * (bg + row[cx])) ++b;
  auto crossing = [&](int inside, int outside, double level) {
    return inside + (outside - inside) * (level - row[inside]) / (static_cast<double>(row[outside]) - row[inside]);
  };
  const double left_edge = crossing(a, a - 1, 0.5 * (bg + row[a + 2]));
  const double right_edge = crossing(b, b + 1, 0.5 * (bg + row[b - 2]));
  const double width = right_edge - left_edge;
  const double inner = row[cx];
  EXPECT_NEAR(width, expected_width, 0.03 * expected_width);
  EXPECT_NEAR(0.5 * (left_edge + right_edge), c->x(), 0.3);
  EXPECT_GT(expected_width, 20.0);
  EXPECT_LT(inner, 60.0);
  EXPECT_GT(bg, 120.0);
}

// The silhouette is filled row by row between axis samples a few pixels
// apart, fully covered columns apart from the anti-aliased edge columns:
// every row a tilted pipe crosses is dark on its projected axis (no seam
// between samples or rows), and its edge follows a shift of the pipe by a
// quarter of a pixel (edge coverage, not edges snapped to whole pixels).
TEST(StereoRenderer, SilhouetteHasNoSeamsAndItsEdgeMovesInQuarterPixelSteps) {
  const World w = default_world();
  RenderOptions o;
  o.noise_sigma_dn = 0.0;
  o.draw_rig_clutter = false;
  StereoRenderer r(w, o, 1);
  const double x0 = 0.1, y0 = 1.8;
  auto pipe_at = [&](double dx_m) { return testing::hanging_pipe(x0 + dx_m, y0, 0.06, 0.03); };
  auto render_at = [&](double dx_m) {
    WorldState s;
    s.pipes.push_back(pipe_at(dx_m));
    return r.render(s, 0);
  };
  const StereoPair base = render_at(0.0);
  const PipeState pipe = pipe_at(0.0);
  std::set<int> rows;
  for (double sm = 0.0; sm <= pipe.segment.length_m; sm += 0.001) {
    const auto c = vision::project(w.rig.left, vision::base_to_torso(0.0, pipe.segment.bottom_m + sm * pipe.segment.axis_dir));
    if (!c || !w.rig.image.contains(*c, 3.0)) continue;
    const int y = static_cast<int>(std::lround(c->y()));
    EXPECT_LT(base.left.at<std::uint8_t>(y, static_cast<int>(std::lround(c->x()))), 60) << "row " << y;
    rows.insert(y);
  }
  EXPECT_GT(rows.size(), 460u);

  // The left edge on the grab point's row, from the coverage summed over the
  // columns around it: u = last column + 1/2 - sum of coverage.
  const auto g = vision::project(w.rig.left, vision::base_to_torso(0.0, pipe.grab_point_m));
  ASSERT_TRUE(g);
  const int y = static_cast<int>(std::lround(g->y()));
  const std::uint8_t* row0 = base.left.ptr<std::uint8_t>(y);
  const int cx = static_cast<int>(std::lround(g->x()));
  int inside = cx;
  while (row0[inside - 1] < 100) --inside;  // the first dark column from the left, roughly
  const int from = inside - 4, to = inside + 3;
  const double bg = row0[from - 2], dark = row0[to + 2];
  ASSERT_GT(bg - dark, 80.0);
  auto left_edge = [&](const cv::Mat& img) {
    const std::uint8_t* row = img.ptr<std::uint8_t>(y);
    double cov = 0.0;
    for (int x = from; x <= to; ++x) cov += std::clamp((bg - row[x]) / (bg - dark), 0.0, 1.0);
    return to + 0.5 - cov;
  };
  const double u0 = left_edge(base.left);
  // A pipe shift that moves its image by a quarter of a pixel.
  const double px_per_m =
      (vision::project(w.rig.left, vision::base_to_torso(0.0, pipe_at(0.001).grab_point_m))->x() - g->x()) / 0.001;
  ASSERT_GT(px_per_m, 100.0);
  for (int k = 1; k <= 4; ++k) {
    const double shift_px = 0.25 * k;
    const double u = left_edge(render_at(shift_px / px_per_m).left);
    EXPECT_NEAR(u - u0, shift_px, 0.05) << "shift " << shift_px << " px";
  }
}

TEST(StereoRenderer, LedToolDrawsBrightSpotsAtTheProjectedLeds) {
  const World w = default_world();
  RenderOptions o;
  o.noise_sigma_dn = 0.0;
  StereoRenderer r(w, o, 1);
  const Joints q{0.0, 0.85, -1.5708};
  const WorldState s = testing::led_state(w, q);
  const StereoPair img = r.render(s, 0);
  for (const Vec3& p0 : s.true_led_points_m) {
    const auto c = vision::project(w.rig.right, vision::base_to_torso(0.0, p0));
    ASSERT_TRUE(c);
    EXPECT_GT(img.right.at<std::uint8_t>(static_cast<int>(std::lround(c->y())), static_cast<int>(std::lround(c->x()))),
              200);
  }
}

// The field look: a pipe at a set share of the deck's level, the deck and
// the light as configured, and the keys read from a scenario's render section.
TEST(StereoRenderer, TheFieldLookSetsThePipesLevelAgainstTheDeckAndTheLight) {
  const World w = default_world();
  RenderOptions o;
  o.noise_sigma_dn = 0.0;
  o.draw_rig_clutter = false;
  o.deck.enabled = true;
  o.deck.level_dn = 150.0;
  o.finish.level_to_deck = 0.5;
  StereoRenderer r(w, o, 1);
  WorldState s;
  s.pipes.push_back(testing::hanging_pipe(0.0, 1.75, 0.0, 0.0));
  const StereoPair img = r.render(s, 1);
  const auto c = vision::project(w.rig.left, vision::base_to_torso(0.0, Vec3(0.0, 1.75, 0.0)));
  ASSERT_TRUE(c);
  const int x = static_cast<int>(std::lround(c->x())), y = static_cast<int>(std::lround(c->y()));
  const double pipe = img.left.at<std::uint8_t>(y, x), deck = img.left.at<std::uint8_t>(y, x + 30);
  EXPECT_NEAR(pipe / deck, 0.5, 0.1) << pipe << " / " << deck;
  // The mast's shadow halves the light where it falls, pipe and deck alike.
  o.light.shadow_factor = 0.5;
  o.light.shadow_width_m = 20.0;  // wide enough to cover the whole view
  const StereoPair shaded = StereoRenderer(w, o, 1).render(s, 1);
  EXPECT_NEAR(shaded.left.at<std::uint8_t>(y, x + 30), 0.5 * deck, 1.0);
  EXPECT_NEAR(shaded.left.at<std::uint8_t>(y, x), 0.5 * pipe, 1.0);
  // Without any field key the default world's look is unchanged.
  EXPECT_FALSE(RenderOptions{}.field_effects());
}

// A vertical pipe meets the deck (1.5 m below the gripper plane) at
// (0, 1.75); with the sun 45 degrees up, behind the cameras and to their
// right (azimuth -45 degrees), its shadow runs from that foot away from the
// sun, along (-1, 1) / sqrt 2, one pipe wide and as long as the pipe stands
// above the deck (a 4 m pipe from 3 m below the gripper plane: 2.5 m).
TEST(StereoRenderer, TheSunCastsEachPipesShadowOnTheDeckAwayFromTheSun) {
  const World w = default_world();
  RenderOptions o;
  o.noise_sigma_dn = 0.0;
  o.vignetting = 0.0;
  o.draw_rig_clutter = false;
  o.deck.enabled = true;
  o.deck.level_dn = 160.0;
  WorldState s;
  s.pipes.push_back(testing::hanging_pipe(0.0, 1.75, 0.0, 0.0));
  s.pipes[0].segment.length_m = 4.0;
  const StereoPair lit = StereoRenderer(w, o, 1).render(s, 1);
  o.light.sun_shadow_factor = 0.4;
  o.light.sun_elevation_deg = 45.0;
  o.light.sun_azimuth_deg = -45.0;
  const StereoPair shaded = StereoRenderer(w, o, 1).render(s, 1);
  const Vec3 foot(0.0, 1.75, -1.5), along = Vec3(-1.0, 1.0, 0.0).normalized(), across = Vec3(1.0, 1.0, 0.0).normalized();
  auto px = [&](const Vec3& p0) {
    const auto c = vision::project(w.rig.left, vision::base_to_torso(0.0, p0));
    EXPECT_TRUE(c);
    return c ? cv::Point(static_cast<int>(std::lround(c->x())), static_cast<int>(std::lround(c->y()))) : cv::Point(-1, -1);
  };
  auto at = [](const cv::Mat& m, cv::Point p) { return static_cast<double>(m.at<std::uint8_t>(p)); };
  const cv::Rect image(0, 0, 640, 480);
  // On the shadow's axis: the light left in it.
  for (double k : {1.0, 1.5, 2.2}) {
    const cv::Point p = px(foot + k * along);
    ASSERT_TRUE(image.contains(p)) << k << ": " << p;
    EXPECT_NEAR(at(shaded.left, p), 0.4 * at(lit.left, p), 1.5) << "shadow " << k << " m from the foot";
  }
  // Beside it (three radii either side) and past the pipe's top: lit as
  // without the sun.
  const Vec3 lit_points[] = {foot + 1.5 * along + 0.11 * across, foot + 1.5 * along - 0.11 * across, foot + 2.8 * along};
  for (const Vec3& q : lit_points) {
    const cv::Point p = px(q);
    ASSERT_TRUE(image.contains(p)) << q.transpose();
    EXPECT_EQ(at(shaded.left, p), at(lit.left, p)) << q.transpose();
  }
  // The pipe itself is drawn over its shadow as before.
  const cv::Point g = px(Vec3(0.0, 1.75, 0.0));
  EXPECT_EQ(at(shaded.left, g), at(lit.left, g));
  EXPECT_TRUE(o.field_effects());
}

TEST(StereoRenderer, TheRenderSectionIsReadAndABadKeyNamesTheFileAndKey) {
  const std::string file = ::testing::TempDir() + "/render_section.yaml";
  {
    std::ofstream f(file);
    f << "render:\n  noise_sigma_dn: 4.0\n  deck: {texture: planks, level_dn: 140}\n"
         "  pipe_finish: {level_to_deck: 0.45, tool_joint: {height_m: 0.3}}\n"
         "  light: {night: {base: 0.3}, sun: {elevation_deg: 30, azimuth_deg: -70}}\n  rain: {streaks: 50}\n";
  }
  const RenderOptions o = load_render_options(file);
  EXPECT_EQ(o.noise_sigma_dn, 4.0);
  EXPECT_TRUE(o.deck.enabled);
  EXPECT_EQ(o.deck.texture, DeckTexture::planks);
  EXPECT_EQ(o.deck.level_dn, 140.0);
  EXPECT_EQ(o.finish.level_to_deck, 0.45);
  EXPECT_EQ(o.finish.tool_joint_length_m, 0.3);
  EXPECT_TRUE(o.light.night);
  EXPECT_EQ(o.light.night_base, 0.3);
  EXPECT_EQ(o.light.sun_shadow_factor, 0.5);  // a sun section's default
  EXPECT_EQ(o.light.sun_elevation_deg, 30.0);
  EXPECT_EQ(o.light.sun_azimuth_deg, -70.0);
  EXPECT_EQ(o.rain.streaks, 50);
  {
    std::ofstream f(file);
    f << "render:\n  deck: {texture: marble}\n";
  }
  try {
    load_render_options(file);
    FAIL() << "an unknown texture was accepted";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("texture"), std::string::npos) << e.what();
  }
  std::remove(file.c_str());
}

}  // namespace
}  // namespace tdh::sim
