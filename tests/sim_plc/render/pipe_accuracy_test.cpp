// Pipe localisation on rendered images against the world's truth (issue 5):
// over 500 random pipe poses in the workspace, mean grab-point error under
// 1 cm and max under 3 cm with the true model; zero found pipes over 200
// frames of clutter without a pipe; bad input refused with a reason.
#include "render_fixtures.hpp"

#include "tdh/sim/pipes.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/vision/pipe_locator.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <random>

namespace tdh::sim {
namespace {

vision::StereoModel true_model(const World& w) {
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = w.rig.image;
  m.left = w.rig.left;
  m.right = w.rig.right;
  return m;
}

// A pipe ahead of the torso: lateral and forward offsets in the turned frame.
PipeState pipe_ahead(double theta1, double lateral, double forward, double tilt_x, double tilt_y) {
  const double c = std::cos(theta1), s = std::sin(theta1);
  return testing::hanging_pipe(lateral * c - forward * s, lateral * s + forward * c, tilt_x, tilt_y);
}

class PipeAccuracy : public ::testing::Test {
 protected:
  World world = default_world();
  vision::PipeLocator locator{true_model(world)};
};

// The workspace of the default world (DESIGN.md section 5; the thesis'
// widest accuracy area R3 of config/scenarios/default.yaml): grab points at
// x0 in [-0.45, 0.45] m, y0 in [1.5, 2.0] m on the gripper plane, the pipe
// tilted up to 0.05 rad (more than the scenario's 1 deg tilt plus sway), seen
// with the torso anywhere in the validation range of theta1 (-27.8 to 5.6
// deg), among the scenario's stands racked beside the workspace and the
// fingerboard racks behind it. As in the LED validation (sim synth), a pose
// the stereo pair cannot see is drawn again: a grab point that is not inside
// both images (2 px margin). The pipe itself may still leave either image
// through a side border above or below the grab point.
struct WorkspacePose {
  double theta1_rad;
  PipeState pipe;
};

std::vector<WorkspacePose> workspace_poses(const World& w, int n, unsigned seed) {
  std::mt19937 rng(seed);
  const auto& area = w.validation.areas.back();
  std::uniform_real_distribution<double> x(area.x_m[0], area.x_m[1]), y(area.y_m[0], area.y_m[1]),
      t1(w.validation.theta1_rad[0], w.validation.theta1_rad[1]), tilt(-0.05, 0.05);
  std::vector<WorkspacePose> out;
  while (static_cast<int>(out.size()) < n) {
    WorkspacePose p{t1(rng), {}};
    const double x0 = x(rng), y0 = y(rng), tx = tilt(rng), ty = tilt(rng);
    p.pipe = testing::hanging_pipe(x0, y0, tx, ty);
    const Vec3 g1 = vision::base_to_torso(p.theta1_rad, p.pipe.grab_point_m);
    const auto l = vision::project(w.rig.left, g1);
    const auto r = vision::project(w.rig.right, g1);
    if (!l || !r || !w.rig.image.contains(*l, 2.0) || !w.rig.image.contains(*r, 2.0)) continue;
    out.push_back(p);
  }
  return out;
}

std::vector<ClutterPipe> default_world_clutter() {
  std::vector<ClutterPipe> c = default_pipes().clutter.racked;
  for (const ClutterPipe& p : default_racked_pipes()) c.push_back(p);
  return c;
}

TEST_F(PipeAccuracy, FiveHundredRandomPosesGrabWithinOneCentimetreOnAverageAndThreeAtWorst) {
  ASSERT_EQ(world.validation.areas.back().name, "R3");
  StereoRenderer r(world, {}, 11);
  const std::vector<ClutterPipe> clutter = default_world_clutter();
  const int n = 500;
  const std::vector<WorkspacePose> poses = workspace_poses(world, n, 2026);
  double sum = 0.0, worst = 0.0;
  int found = 0;
  for (int i = 0; i < n; ++i) {
    WorldState s;
    s.true_joints.theta1_rad = poses[i].theta1_rad;
    s.pipes.push_back(poses[i].pipe);
    s.racked = clutter;
    const StereoPair img = r.render(s, static_cast<std::uint64_t>(i));
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    const Vec3& g = poses[i].pipe.grab_point_m;
    if (!res.found()) {
      // A miss is "no pipe" with a reason, never a wrong grab point.
      EXPECT_FALSE(res.reason.empty());
      std::printf("pose %d not found: theta1 %.3f grab (%.3f, %.3f), band points %d/%d: %s\n", i,
                  s.true_joints.theta1_rad, g.x(), g.y(), res.band_points_left, res.band_points_right,
                  res.reason.c_str());
      continue;
    }
    ++found;
    const double e = (res.grab_point_m - g).norm();
    sum += e;
    worst = std::max(worst, e);
    if (e > 0.01) {
      std::printf("pose %d: error %.1f mm, theta1 %.3f grab (%.3f, %.3f), points %ld, diameter %.4f, conf %.2f\n", i,
                  e * 1e3, s.true_joints.theta1_rad, g.x(), g.y(), res.points, res.diameter_m, res.confidence);
    }
  }
  ASSERT_GT(found, 0);
  const double mean = sum / found;
  std::printf("grab point error over %d of %d poses: mean %.2f mm, max %.2f mm\n", found, n, mean * 1e3, worst * 1e3);
  // Measured 487 of 500 (mean 0.53 mm, max 6.65 mm) with each run widened
  // to its own threshold (486 with the block thresholds alone; before the
  // local thresholds and with an absolute darkness test 487, 0.54 mm,
  // 5.2 mm); over five other pose seeds 474-487, max 2.9-19.4 mm. The misses are refused with a reason,
  // none wrong: in one image the pipe covers a stand as dark as itself
  // (the default world's 73 mm stands at x0 = -0.62 and -0.71 m, and the
  // 114 mm one at 0.64 m) so closely that neither of its edges shows, or it
  // leaves the image after too few rows. Issue 14 holds the default world
  // to these figures: the darkness floor (PipeLocatorConfig::darkness_floor)
  // had made it 484, poses 357, 390 and 397 named as pipes of 64-65 mm,
  // until pairings that are as dark only with the floor stopped counting
  // against the pipe.
  EXPECT_GE(found, 487);
  EXPECT_LT(mean, 0.0006);
  EXPECT_LT(worst, 0.03);
}

// A second pipe 0.30-0.45 m beside the first, both in the workspace and in
// view, of the job's size (`second_diameter` 0.073) or another.
struct TwoPipeFigures {
  int pairs = 0, grabbed = 0, ambiguous = 0, off_both = 0;
};

TwoPipeFigures two_pipes(const World& world, const vision::PipeLocator& locator, double second_diameter) {
  StereoRenderer r(world, {}, 23);
  const std::vector<ClutterPipe> clutter = default_world_clutter();
  const std::vector<WorkspacePose> poses = workspace_poses(world, 400, 4242);
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> apart(0.30, 0.45);
  const auto& area = world.validation.areas.back();
  TwoPipeFigures f;
  for (std::size_t i = 0; i < poses.size() && f.pairs < 40; ++i) {
    const Vec3 g = poses[i].pipe.grab_point_m;
    const double dx = (g.x() > 0.0 ? -1.0 : 1.0) * apart(rng);
    const Vec3 g2(g.x() + dx, g.y() + 0.1 * dx, 0.0);
    if (g2.x() < area.x_m[0] || g2.x() > area.x_m[1] || g2.y() < area.y_m[0] || g2.y() > area.y_m[1]) continue;
    const Vec3 g21 = vision::base_to_torso(poses[i].theta1_rad, g2);
    const auto l = vision::project(world.rig.left, g21), rr = vision::project(world.rig.right, g21);
    if (!l || !rr || !world.rig.image.contains(*l, 20.0) || !world.rig.image.contains(*rr, 20.0)) continue;
    WorldState s;
    s.true_joints.theta1_rad = poses[i].theta1_rad;
    s.pipes.push_back(poses[i].pipe);
    PipeState second = testing::hanging_pipe(g2.x(), g2.y(), 0.01, -0.01);
    second.segment.diameter_m = second_diameter;
    s.pipes.push_back(second);
    s.racked = clutter;
    const StereoPair img = r.render(s, 500 + i);
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    ++f.pairs;
    if (res.status == vision::PipeStatus::ambiguous) ++f.ambiguous;
    if (!res.found()) continue;
    ++f.grabbed;
    const double e = std::min((res.grab_point_m - g).norm(), (res.grab_point_m - g2).norm());
    if (e > 0.003) ++f.off_both;
    std::printf("pose %zu: grab point (%.3f, %.3f), %.1f mm from a pipe; pipes at (%.3f, %.3f) and (%.3f, %.3f)\n", i,
                res.grab_point_m.x(), res.grab_point_m.y(), e * 1e3, g.x(), g.y(), g2.x(), g2.y());
  }
  std::printf("second pipe of %.1f mm: %d pairs, %d named ambiguous, %d grabbed\n", second_diameter * 1e3, f.pairs,
              f.ambiguous, f.grabbed);
  return f;
}

TEST_F(PipeAccuracy, ASecondPipeOfTheJobsSizeIsNamedAndNoGrabPointEverLiesOffBoth) {
  // Two pipes in the workspace are no frame to grab from: the answer is
  // "more than one plausible pipe" with both places. One reading of the
  // runs may see both while the other (the split reading, which cuts a band
  // at a stand behind it) sees one only: two pipes read whole stay two.
  // Measured: of 40 pairs with a second pipe of the job's size, 33 named
  // ambiguous (171 of 200 over more poses); the other 7 give one of the
  // two pipes' grab points, never a point off both. There the second pipe,
  // in one image, runs into a stand or out of the border, and no pairing of
  // its bands measures one diameter: it is no pipe to the stereo checks (a
  // known limit, docs/operations.md). (Two read whole standing changes
  // none of these; it is what the independent set's pair A27_3 needed.)
  // A second pipe of another size is no rival (PipeLocator::locate_scans):
  // the result is still one of the two pipes, never a point off both.
  const TwoPipeFigures same = two_pipes(world, locator, 0.073);
  ASSERT_EQ(same.pairs, 40);
  EXPECT_GE(same.ambiguous, 33);
  EXPECT_EQ(same.off_both, 0);
  const TwoPipeFigures other = two_pipes(world, locator, 0.1143);
  ASSERT_EQ(other.pairs, 40);
  EXPECT_EQ(other.off_both, 0);
  EXPECT_GE(other.grabbed, 30) << "a pipe of another size beside the pipe no longer leaves it found";
}

TEST_F(PipeAccuracy, AStandEndingPartWayDownThePipesBandInOneImageDoesNotExplainItAway) {
  // The pipe's left band paired with a stand's right band makes an object
  // of another size in the workspace when the stand's band is as wide as the
  // pipe's: with the pipe at depth d, the pairing lies on the pipe's left
  // ray at 62/73 d, 62 mm thick. Such a pairing that shares a band with the
  // pipe used to refuse it (PipeLocatorConfig::other_size_ambiguity_m). A
  // stand that ends part way down the pipe's rows covers fewer of them than
  // the pipe's own right band: the pipe stands (issue 14, the independent
  // set's A25_1). Built here: an 88.9 mm stand on the right camera's ray
  // through that point, 88.9/62 times as far, its top where the point is
  // 0, 0.3 and 0.6 m above the gripper plane.
  const double theta1 = 0.0;
  const Vec3 pipe0(0.05, 1.9, 0.0);
  const Vec3 cl = vision::torso_to_base(theta1, world.rig.left.centre_torso());
  const Vec3 cr = vision::torso_to_base(theta1, world.rig.right.centre_torso());
  WorldState s;
  s.true_joints.theta1_rad = theta1;
  s.pipes.push_back(testing::hanging_pipe(pipe0.x(), pipe0.y(), 0.0, 0.0));
  const double stand_d = 0.0889;
  StereoRenderer r(world, {}, 5);
  // Found within 3 mm of the pipe, for the stand's top at each height.
  auto found_with = [&](const vision::PipeLocator& loc) {
    int found = 0;
    for (double top : {0.0, 0.3, 0.6}) {
      // The pairing's point at the height of the stand's top, and the stand on the right ray through it.
      const Vec3 x = cl + (62.0 / 73.0) * (Vec3(pipe0.x(), pipe0.y(), top) - cl);
      const Vec3 on = cr + (stand_d / 0.062) * (x - cr);
      ClutterPipe stand;
      stand.segment.axis_dir = Vec3::UnitZ();
      stand.segment.bottom_m = Vec3(on.x(), on.y(), -1.5);  // on the deck
      stand.segment.length_m = on.z() + 1.5;
      stand.segment.diameter_m = stand_d;
      stand.segment.albedo = 0.12;
      WorldState w = s;
      w.racked = {stand};
      const StereoPair img = r.render(w, 77);
      const vision::PipeResult res = loc.locate(img.left, img.right, theta1, 0.0);
      std::printf("stand at (%.3f, %.3f) up to %.2f m: %s %s\n", on.x(), on.y(), on.z(), to_string(res.status), res.reason.c_str());
      if (res.found() && (res.grab_point_m - pipe0).norm() < 0.003) ++found;
    }
    return found;
  };
  EXPECT_EQ(found_with(locator), 3);
  vision::PipeLocatorConfig old;
  old.other_size_cover_gap = 2.0;  // never: the stand's pairing explains the pipe away
  EXPECT_EQ(found_with(vision::PipeLocator(true_model(world), old)), 0) << "the stand no longer makes a 62 mm pairing";
}

// A pipe whose grab point is at the border of one image: there the band is
// cut on most rows and only its inner edge shows, until the pipe comes fully
// into view further down. Its other image's band, its width there and the
// depth that width gives say where to look for that one edge (the poses of
// the workspace above whose grab point lies within 12 px of a side border).
TEST_F(PipeAccuracy, APipeCutByTheBorderOfOneImageIsFoundFromItsOneEdge) {
  StereoRenderer r(world, {}, 11);
  const std::vector<ClutterPipe> clutter = default_world_clutter();
  std::vector<WorkspacePose> cut;
  for (const WorkspacePose& p : workspace_poses(world, 4000, 2027)) {
    const Vec3 g1 = vision::base_to_torso(p.theta1_rad, p.pipe.grab_point_m);
    const auto l = vision::project(world.rig.left, g1);
    const auto rr = vision::project(world.rig.right, g1);
    const double w = world.rig.image.width;
    if (l->x() > w - 12.0 || rr->x() < 12.0 || l->x() < 12.0 || rr->x() > w - 12.0) cut.push_back(p);
    if (cut.size() == 48) break;
  }
  ASSERT_EQ(cut.size(), 48u);
  int found = 0, wrong = 0;
  double sum = 0.0, worst = 0.0;
  for (std::size_t i = 0; i < cut.size(); ++i) {
    WorldState s;
    s.true_joints.theta1_rad = cut[i].theta1_rad;
    s.pipes.push_back(cut[i].pipe);
    s.racked = clutter;
    const StereoPair img = r.render(s, i);
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    if (!res.found()) {
      EXPECT_FALSE(res.reason.empty());
      std::printf("cut pose %zu not found: %s\n", i, res.reason.c_str());
      continue;
    }
    const double e = (res.grab_point_m - cut[i].pipe.grab_point_m).norm();
    ++found;
    sum += e;
    worst = std::max(worst, e);
    wrong += e > 0.015;
  }
  std::printf("pipes cut by a border: %d of %zu found, mean %.2f mm, max %.2f mm\n", found, cut.size(),
              found ? 1e3 * sum / found : 0.0, 1e3 * worst);
  // Measured 46 of 48, mean 0.52 mm, max 1.08 mm; 39 of 48 when every
  // edge along the rows competed with the pipe's one edge.
  EXPECT_GE(found, 44);
  EXPECT_EQ(wrong, 0);
  EXPECT_LT(worst, 0.005);
}

// Light pipes on a plain deck at 150 DN, among the default world's stands,
// located with the true model: how many of `n` poses are found, their mean
// error, and how many results are more than 15 mm off.
struct LightFigures {
  int found = 0, wrong = 0;
  double mean_m = 0.0;
};
LightFigures light_pipes(const World& world, const vision::PipeLocator& locator, double level, int n, unsigned seed) {
  RenderOptions o;
  o.deck.enabled = true;
  o.deck.level_dn = 150.0;
  o.finish.level_to_deck = level;
  StereoRenderer r(world, o, 13);
  const std::vector<ClutterPipe> clutter = default_world_clutter();
  const std::vector<WorkspacePose> poses = workspace_poses(world, n, seed);
  LightFigures f;
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    WorldState s;
    s.true_joints.theta1_rad = poses[i].theta1_rad;
    s.pipes.push_back(poses[i].pipe);
    s.racked = clutter;
    const StereoPair img = r.render(s, static_cast<std::uint64_t>(i));
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    if (!res.found()) {
      EXPECT_FALSE(res.reason.empty());
      continue;
    }
    const double e = (res.grab_point_m - poses[i].pipe.grab_point_m).norm();
    ++f.found;
    sum += e;
    if (e > 0.015) ++f.wrong;
  }
  f.mean_m = f.found ? sum / f.found : 0.0;
  std::printf("light pipes at %.2f of the deck: %d of %d found, mean %.2f mm, %d more than 15 mm off\n", level, f.found, n,
              f.mean_m * 1e3, f.wrong);
  return f;
}

TEST_F(PipeAccuracy, LightPipesWhoseShadingFallsSteeplyAreFoundAndNeverWrong) {
  // An oiled or galvanised pipe at 0.45 of the deck's level: its shading
  // falls steeply to its dark limb, an internal step that splits the band
  // into a narrower part. Read split only, 14 of these 60 poses were found, 2
  // of them more than 15 mm off, and most were named a pipe of about 62 mm;
  // read whole first, 50 are found (mean 0.53 mm) and none is wrong (issue
  // 14). The misses are no result with a reason: the pipe before or beside
  // a stand in one image.
  const LightFigures f = light_pipes(world, locator, 0.45, 60, 4045);
  EXPECT_GE(f.found, 48);
  EXPECT_EQ(f.wrong, 0);
  EXPECT_LT(f.mean_m, 0.003);
}

TEST_F(PipeAccuracy, APipeNearlyAsLightAsTheDeckBesideADarkStandIsFoundByTheLightPass) {
  // A new pipe at 0.7 of the deck: beside a dark stand, the local threshold
  // (between the deck and the stand) lies below the whole pipe, which is then
  // no run at all. Without the light pass none of these poses was found; with
  // it, a second scan whose thresholds lie at most 15 % below the deck finds
  // them, band pairs only.
  const LightFigures f = light_pipes(world, locator, 0.7, 40, 7070);
  EXPECT_GE(f.found, 30);
  EXPECT_EQ(f.wrong, 0);
  EXPECT_LT(f.mean_m, 0.003);
  vision::PipeLocatorConfig off;
  off.light_pass_drop_share = 1.0;
  const LightFigures without = light_pipes(world, vision::PipeLocator(true_model(world), off), 0.7, 40, 7070);
  EXPECT_LT(without.found, f.found / 2);
}

TEST_F(PipeAccuracy, APipeOfAnotherSizeIsNamedAndNeverMadeIntoOneOfTheJobsSize) {
  // The job is 73 mm and an 88.9 mm pipe hangs in the workspace among the
  // 73 mm stands. A stand's band paired with the pipe's once gave a phantom
  // pipe of the job's size, 37-175 mm off (3 of 100 poses); such a band is
  // explained twice and refused, and the single-edge fallback stays out of
  // the way of a pipe of another size.
  StereoRenderer r(world, {}, 14);
  const std::vector<ClutterPipe> clutter = default_world_clutter();
  const int n = 60;
  const std::vector<WorkspacePose> poses = workspace_poses(world, n, 889);
  int found = 0, named = 0;
  for (int i = 0; i < n; ++i) {
    WorldState s;
    s.true_joints.theta1_rad = poses[i].theta1_rad;
    PipeState p = poses[i].pipe;
    p.segment.diameter_m = 0.0889;
    s.pipes.push_back(p);
    s.racked = clutter;
    const StereoPair img = r.render(s, static_cast<std::uint64_t>(i));
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    if (res.found()) {
      ++found;
      std::printf("another size, pose %d: found %.1f mm off\n", i, (res.grab_point_m - p.grab_point_m).norm() * 1e3);
    }
    if (res.status == vision::PipeStatus::wrong_diameter) {
      ++named;
      EXPECT_NEAR(res.diameter_m, 0.0889, 0.006) << i << ": " << res.reason;
    }
  }
  std::printf("another size: %d of %d named, %d found\n", named, n, found);
  EXPECT_EQ(found, 0);
  EXPECT_GE(named, 50);
}

// Results more than 15 mm off over the first `n` poses of a field scenario
// (config/scenarios/field), drawn as detect-report draws them at pose seed
// 0, and how many were found.
struct FieldFigures {
  int found = 0, wrong = 0;
  int overexposed = 0, overexposed_found = 0;  // frames with an image judged overexposed, and pipes found there
  int weak = 0;                                // refused as too weakly supported, the confidence in the reason
  double weak_error_max = 0.0;                 // ...and how far off their axes' grab points were (m)
  double weak_confidence_min = 1.0;            // ...and the lowest confidence reported for one
};
FieldFigures field_poses(const std::string& name, const vision::PipeLocatorConfig& cfg, int n) {
  const std::string file = std::string(TDH_SOURCE_DIR) + "/config/scenarios/field/" + name + ".yaml";
  const World w = load_world(file);
  const StereoRenderer r(w, load_render_options(file), w.seed);
  const PipesScenario pipes = load_pipes(file);
  vision::PipeLocatorConfig job = cfg;
  job.pipe_diameter_m = pipes.pipe.diameter_m;  // the scenario's pipe is the job's
  const vision::PipeLocator locator(true_model(w), job);
  std::vector<ClutterPipe> clutter = pipes.clutter.racked;
  for (const ClutterPipe& p : default_racked_pipes()) clutter.push_back(p);
  const std::vector<WorkspacePose> poses = workspace_poses(w, n, 0);
  FieldFigures f;
  StereoPair img;
  for (int i = 0; i < n; ++i) {
    WorldState s;
    s.true_joints.theta1_rad = poses[i].theta1_rad;
    s.pipes.push_back(poses[i].pipe);
    s.pipes.back().id = static_cast<std::uint32_t>(i + 1);
    s.pipes.back().segment.diameter_m = pipes.pipe.diameter_m;
    s.racked = clutter;
    r.render(s, static_cast<std::uint64_t>(i), img);
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    const bool over = vision::judge_exposure(vision::exposure_stats(img.left), {}) == vision::ExposureVerdict::overexposed ||
                      vision::judge_exposure(vision::exposure_stats(img.right), {}) == vision::ExposureVerdict::overexposed;
    f.overexposed += over ? 1 : 0;
    if (res.status == vision::PipeStatus::low_confidence && res.reason.find("(confidence 0.") != std::string::npos) {
      ++f.weak;
      f.weak_error_max = std::max(f.weak_error_max, (res.grab_point_m - poses[i].pipe.grab_point_m).norm());
      f.weak_confidence_min = std::min(f.weak_confidence_min, res.confidence);
    }
    if (!res.found()) continue;
    ++f.found;
    f.overexposed_found += over ? 1 : 0;
    const double e = (res.grab_point_m - poses[i].pipe.grab_point_m).norm();
    if (e > 0.015) {
      ++f.wrong;
      std::printf("%s pose %d: %.1f mm off, confidence %.2f\n", name.c_str(), i, e * 1e3, res.confidence);
    }
  }
  return f;
}

TEST_F(PipeAccuracy, APipeInLineWithAStandItCrossesIsNeverReadAsOneBandWithIt) {
  // A dim pipe whose band, in one image, runs on into a stand it crosses or
  // merges with at a small angle: one centre line fitted through both is a
  // compromise, and the pipe from it 15-26 mm off with a confidence of 0.74
  // to 0.88. The line's points bend away from it in parts (Line2::bend_px),
  // which one straight band never does; such a line is no band (issue 14).
  // Over these 300 poses, 4 results were more than 15 mm off without the
  // check (poses 19 of plain_deck and planks, 98 of planks, 80 of the drill
  // pipe: 0.62 px of bend, 1.4 % of its width, which the pixel cap
  // catches); with it, none is, and as many pipes are found: the split
  // reading finds them instead.
  vision::PipeLocatorConfig cfg;
  vision::PipeLocatorConfig off;
  off.max_line_bend = 1e9;
  off.max_line_bend_px = 1e9;
  FieldFigures with{}, without{};
  for (const char* name : {"plain_deck", "planks", "drill_pipe_114"}) {
    const FieldFigures a = field_poses(name, cfg, 100), b = field_poses(name, off, 100);
    std::printf("%s: %d found, %d more than 15 mm off; without the bend check %d found, %d more than 15 mm off\n", name,
                a.found, a.wrong, b.found, b.wrong);
    with.found += a.found;
    with.wrong += a.wrong;
    without.found += b.found;
    without.wrong += b.wrong;
  }
  EXPECT_EQ(with.wrong, 0);
  EXPECT_GE(without.wrong, 2) << "the poses no longer hold a pipe in line with a stand";
  EXPECT_GE(with.found, without.found - without.wrong - 2);
}

TEST_F(PipeAccuracy, ABlurredBandThatMeasuresAnotherDiameterIsNotReadAgainFromOneEdge) {
  // Horizontal motion blur widens the bands unequally: a band pair of the
  // pipe measured 75.7 mm in one image and 74.0 in the other, and was
  // refused. The single-edge fallback then read the same band from its one
  // edge, with the model's width, which hides the mismatch: pose 82 was
  // found 40.5 mm off with a confidence of 0.90. A band the image shows
  // whole, whose pair with the good band measured another diameter, is no
  // longer read from one edge (issue 14). Here 85 found, one of them 40.5
  // mm off, became 82 found, none; over four pose seeds' 8,016 eligible
  // field poses the change lost 2 results (2.5 and 3.9 mm off before).
  const FieldFigures f = field_poses("motion_blur", vision::PipeLocatorConfig{}, 100);
  std::printf("motion_blur: %d found, %d more than 15 mm off\n", f.found, f.wrong);
  EXPECT_EQ(f.wrong, 0);
  EXPECT_GE(f.found, 78);
}

TEST_F(PipeAccuracy, ADarkDashOnTheLineBeyondThePipesEndInOneImageDoesNotPartThePipeFromItself) {
  // A pipe whose lower end hangs in view, and in the left image only, some
  // 60 rows below that end and on its centre line, a dark dash of the band's
  // width (a plank seam's dash, a grating bar's knot): one point of the
  // band's line, which then ended 60 rows lower than the right image's. The
  // pair was refused as "band ends differ between the images" (an
  // independent renderer's planked deck, issue 14). The band's end is now
  // also judged without a few inliers past rows without any.
  StereoRenderer r(world, {}, 21);
  WorldState s;
  PipeState pipe = pipe_ahead(0.0, 0.10, 1.75, 0.0, 0.0);
  pipe.segment.bottom_m = pipe.grab_point_m - 0.35 * pipe.segment.axis_dir;  // the pin end 35 cm below the plane
  s.pipes.push_back(pipe);
  s.racked = default_world_clutter();
  StereoPair img = r.render(s, 0);
  const vision::PipeResult clean = locator.locate(img.left, img.right, 0.0, 0.0);
  ASSERT_TRUE(clean.found()) << clean.reason;
  const double clean_error = (clean.grab_point_m - pipe.grab_point_m).norm();
  // The band's lowest measured row in the left image, its centre and width
  // there, and the centre line's slope from its edges.
  const auto& e = clean.band_edges[0];
  ASSERT_GE(e.first.size(), 20u);
  std::size_t lo = 0, hi = 0;
  for (std::size_t k = 0; k < e.first.size(); ++k) {
    if (e.first[k].y() > e.first[lo].y()) lo = k;
    if (e.first[k].y() < e.first[hi].y()) hi = k;
  }
  auto centre = [&](std::size_t k) { return 0.5 * (e.first[k].x() + e.second[k].x()); };
  const double slope = (centre(lo) - centre(hi)) / (e.first[lo].y() - e.first[hi].y());
  const double width = e.second[lo].x() - e.first[lo].x();
  const auto end = vision::project(world.rig.left, vision::base_to_torso(0.0, pipe.segment.bottom_m));
  ASSERT_TRUE(end && end->y() > e.first[lo].y() - 8.0 && end->y() < 400.0) << "the pin end is not in view";
  const int y_dash = static_cast<int>(std::lround(end->y())) + 60;
  const double x_dash = centre(lo) + slope * (y_dash - e.first[lo].y());
  const int level = img.left.at<std::uint8_t>(static_cast<int>(e.first[lo].y()), static_cast<int>(std::lround(centre(lo))));
  for (int y = y_dash; y < y_dash + 4; ++y) {
    for (int x = static_cast<int>(std::lround(x_dash - 0.5 * width)); x < static_cast<int>(std::lround(x_dash + 0.5 * width)); ++x)
      img.left.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(level);
  }
  const vision::PipeResult dashed = locator.locate(img.left, img.right, 0.0, 0.0);
  ASSERT_TRUE(dashed.found()) << dashed.reason;
  const double dashed_error = (dashed.grab_point_m - pipe.grab_point_m).norm();
  std::printf("pin end at row %.0f, dash at row %d (x %.1f, %.1f px wide): %.2f mm off, %.2f mm without the dash\n",
              end->y(), y_dash, x_dash, width, dashed_error * 1e3, clean_error * 1e3);
  EXPECT_LT(dashed_error, 0.005);
  EXPECT_LT(std::abs(dashed_error - clean_error), 0.001);
}

TEST_F(PipeAccuracy, APipeRunningIntoSomethingDarkAtDifferentRowsInTheTwoImagesIsFound) {
  // A pipe whose upper part lies, in each image, over something as dark as
  // itself and wider (a stand racked right behind it, a shadow): its band
  // stops being read where it runs into that, and by parallax the two
  // cameras see it run in at different rows. Both ends are then "soft" (the
  // band's line stays dark beyond them) and say nothing of where the pipe
  // ends; they were compared all the same, and an independent renderer's
  // 88.9 mm pipe in front of a stand was refused as "band ends differ
  // between the images" (issue 14). Here the dark region is painted over
  // the band's upper part, three band widths wide, down to row 150 in the
  // left image and row 210 in the right one.
  StereoRenderer r(world, {}, 22);
  WorldState s;
  const PipeState pipe = pipe_ahead(0.0, 0.10, 1.75, 0.0, 0.0);
  s.pipes.push_back(pipe);
  s.racked = default_world_clutter();
  StereoPair img = r.render(s, 0);
  const vision::PipeResult clean = locator.locate(img.left, img.right, 0.0, 0.0);
  ASSERT_TRUE(clean.found()) << clean.reason;
  for (int side = 0; side < 2; ++side) {
    cv::Mat& im = side == 0 ? img.left : img.right;
    const auto& e = clean.band_edges[static_cast<std::size_t>(side)];
    ASSERT_GE(e.first.size(), 20u);
    // The band's centre line from its measured edges (least squares x(y)).
    double sy = 0, sx = 0, syy = 0, sxy = 0, sw = 0;
    for (std::size_t k = 0; k < e.first.size(); ++k) {
      const double y = e.first[k].y(), x = 0.5 * (e.first[k].x() + e.second[k].x());
      sy += y;
      sx += x;
      syy += y * y;
      sxy += x * y;
      sw += e.second[k].x() - e.first[k].x();
    }
    const double n = static_cast<double>(e.first.size());
    const double b = (n * sxy - sx * sy) / (n * syy - sy * sy), a = (sx - b * sy) / n, width = sw / n;
    const int level = im.at<std::uint8_t>(300, static_cast<int>(std::lround(a + b * 300.0)));
    const int last_row = side == 0 ? 150 : 210;
    for (int y = 0; y <= last_row; ++y) {
      const double c = a + b * y;
      for (int x = std::max(0, static_cast<int>(c - 1.5 * width)); x <= std::min(im.cols - 1, static_cast<int>(c + 1.5 * width)); ++x)
        im.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(level);
    }
  }
  const vision::PipeResult res = locator.locate(img.left, img.right, 0.0, 0.0);
  ASSERT_TRUE(res.found()) << res.reason;
  const double error = (res.grab_point_m - pipe.grab_point_m).norm();
  std::printf("dark over the band's top to rows 150 and 210: %.2f mm off, %.2f mm without\n", error * 1e3,
              (clean.grab_point_m - pipe.grab_point_m).norm() * 1e3);
  EXPECT_LT(error, 0.003);
}

TEST_F(PipeAccuracy, AtNightAPipeWhoseTwoBandsDifferInDarknessAsDimBandsDoIsFound) {
  // At night the two images' bands of one pipe measured 0.19 and 0.13 of
  // the deck beside them (1.46, over the 1.4 allowed): a level added to the
  // band and the deck alike (flare, black level, the ambient light of each
  // view) moves a dim band's ratio far more than a light one's. They are
  // now compared with PipeLocatorConfig::darkness_floor added to both
  // (issue 14). Over four pose seeds the night condition went from 328 to
  // 339 of its 339 eligible poses, 0.3-0.5 mm off, with none more than
  // 15 mm off and no false pipe on the clutter frames. Here: 95 found
  // against 92 as plain ratios (poses 16, 20 and 95).
  vision::PipeLocatorConfig cfg;
  vision::PipeLocatorConfig off;
  off.darkness_floor = 0.0;
  const FieldFigures with = field_poses("night", cfg, 100), without = field_poses("night", off, 100);
  std::printf("night: %d found, %d more than 15 mm off; compared as plain ratios %d found, %d more than 15 mm off\n",
              with.found, with.wrong, without.found, without.wrong);
  EXPECT_EQ(with.wrong, 0);
  EXPECT_GE(with.found, without.found + 2);
}

TEST_F(PipeAccuracy, APipeSeenButNotPinnedDownIsReportedAsWeakNotAsNoBandPair) {
  // In a storm a pipe cut by the right image's border is often read only
  // by the split reading, and its axis there falls short of the confidence
  // needed. The whole reading found no band pair, and its reason ("no
  // stereo band pair is a pipe ...") was the one reported, so the PLC and
  // the technician saw no pipe at all. The split reading's is reported now:
  // "pipe axis too weakly supported (confidence 0.xx)", which says a pipe
  // is there and how weak it is (issue 14). Here: poses 15 and 49 of the
  // first 50 (before: none reported so); over four pose seeds 16 frames of
  // six conditions, none found or lost.
  const FieldFigures f = field_poses("storm", {}, 50);
  std::printf("storm: %d of 50 found, %d refused as too weakly supported (their axes at most %.1f mm off)\n", f.found,
              f.weak, f.weak_error_max * 1e3);
  EXPECT_GE(f.weak, 2);
  EXPECT_EQ(f.wrong, 0);
  // When both readings saw the pipe and neither pinned it down, the
  // stronger one is reported: on a rainy night pose 15 read whole gave 0.26,
  // split 0.39, and 0.26 was the figure reported.
  const FieldFigures night = field_poses("rainy_night", {}, 20);
  std::printf("rainy_night: %d of 20 refused as too weakly supported, the lowest confidence reported %.2f\n", night.weak,
              night.weak_confidence_min);
  EXPECT_GE(night.weak, 1);
  EXPECT_GE(night.weak_confidence_min, 0.35);
}

TEST_F(PipeAccuracy, ALightPipeCutByTheBorderIsJudgedDarkAlongItsAxisByItsOwnLevel) {
  // A pipe that one image shows whole and the other only by one edge (cut
  // by its border) must be dark all along its axis in both images. In a
  // storm such a pipe is light (0.51 of the deck) beside darker stands,
  // above the scan's threshold on 92 of its 122 samples, and it was
  // refused so. Half way from the deck to its own level counts as dark now
  // (PipeLocatorConfig::axis_dark_to_own_level; issue 14). Over four pose
  // seeds: storm +1, sunny_afternoon +2, at 1.4-2.1 mm, no result more
  // than 15 mm off and no false pipe on 2,800 clutter frames. Here: pose 62
  // of the first 63.
  vision::PipeLocatorConfig off;
  off.axis_dark_to_own_level = 0.0;
  const FieldFigures with = field_poses("storm", {}, 63), without = field_poses("storm", off, 63);
  std::printf("storm: %d found, %d more than 15 mm off; by the scan's threshold only %d found, %d more than 15 mm off\n",
              with.found, with.wrong, without.found, without.wrong);
  EXPECT_GE(with.found, without.found + 1);
  EXPECT_EQ(with.wrong, 0);
}

TEST_F(PipeAccuracy, AnOverexposedFrameIsStillSearchedForThePipe) {
  // Noon sun on a light deck clips it white: more than 30 % of the samples
  // saturated, the `overexposed` verdict, which used to refuse the frame
  // outright. The dark pipe is plainer than ever there, and an independent
  // renderer's over-exposed pair (contrast 196 DN) was refused so. Such
  // frames are now searched, and the exposure is the reason only when no
  // pipe is found (issue 14). Here: 38 of the scenario's first 40 poses
  // found, each frame with an image overexposed, none more than 15 mm off
  // (before: none found).
  const FieldFigures f = field_poses("overexposed", {}, 40);
  std::printf("overexposed: %d of 40 found (%d of the %d overexposed frames), %d more than 15 mm off\n", f.found,
              f.overexposed_found, f.overexposed, f.wrong);
  EXPECT_GE(f.overexposed, 20) << "the scenario must clip most frames";
  EXPECT_GE(f.overexposed_found, f.overexposed - 3);
  EXPECT_GE(f.found, 36);
  EXPECT_EQ(f.wrong, 0);
}

TEST_F(PipeAccuracy, TwoHundredClutterFramesWithoutAPipeFindNothing) {
  StereoRenderer r(world, {}, 12);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> t1(-0.6, 0.3);
  std::vector<ClutterPipe> racked = default_world_clutter();
  // Some racked pipes stand nearer, inside the plausible depth range but of
  // another diameter: only the 3-D diameter check can tell.
  for (double x : {-0.35, 0.3}) {
    ClutterPipe c;
    c.segment.bottom_m = Vec3(x, 1.8, -3.0);
    c.segment.diameter_m = 0.127;
    c.segment.albedo = 0.12;
    racked.push_back(c);
  }
  int found = 0;
  for (int i = 0; i < 200; ++i) {
    WorldState s;
    s.true_joints.theta1_rad = t1(rng);
    s.racked = racked;
    if (i % 4 == 0) {  // the LED tool's dark plate in view too
      s = testing::led_state(world, {s.true_joints.theta1_rad, 0.8, -1.5708});
      s.racked = racked;
    }
    const StereoPair img = r.render(s, static_cast<std::uint64_t>(i));
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    if (res.found()) {
      ++found;
      ADD_FAILURE() << "frame " << i << ": pipe found at " << res.grab_point_m.transpose() << " diameter "
                    << res.diameter_m;
    } else {
      EXPECT_FALSE(res.reason.empty());
    }
  }
  EXPECT_EQ(found, 0);
}

TEST_F(PipeAccuracy, BadInputIsConvertedOrRefusedWithAReason) {
  StereoRenderer r(world, {}, 13);
  WorldState s;
  s.pipes.push_back(pipe_ahead(0.0, 0.1, 1.7, 0.0, 0.0));
  const StereoPair img = r.render(s, 0);
  ASSERT_TRUE(locator.locate(img.left, img.right, 0.0, 0.0).found());

  cv::Mat colour;
  cv::cvtColor(img.left, colour, cv::COLOR_GRAY2BGR);
  EXPECT_TRUE(locator.locate(colour, img.right, 0.0, 0.0).found()) << "colour is converted";

  vision::PipeResult res = locator.locate(cv::Mat(), img.right, 0.0, 0.0);
  EXPECT_EQ(res.status, vision::PipeStatus::bad_image);
  EXPECT_NE(res.reason.find("left"), std::string::npos);

  cv::Mat small;
  cv::resize(img.right, small, cv::Size(320, 240));
  res = locator.locate(img.left, small, 0.0, 0.0);
  EXPECT_EQ(res.status, vision::PipeStatus::bad_image);
  EXPECT_NE(res.reason.find("right"), std::string::npos);

  cv::Mat white(480, 640, CV_8UC1, cv::Scalar(255));
  img.left(cv::Rect(300, 0, 20, 480)).copyTo(white(cv::Rect(300, 0, 20, 480)));
  res = locator.locate(white, img.right, 0.0, 0.0);
  EXPECT_EQ(res.status, vision::PipeStatus::overexposed);

  const cv::Mat black(480, 640, CV_8UC1, cv::Scalar(3));
  res = locator.locate(img.left, black, 0.0, 0.0);
  EXPECT_EQ(res.status, vision::PipeStatus::camera_black);
  EXPECT_NE(res.reason.find("right"), std::string::npos);
}

TEST_F(PipeAccuracy, ThePlaneHeightMovesTheGrabPointAlongTheTiltedAxis) {
  StereoRenderer r(world, {}, 14);
  WorldState s;
  s.pipes.push_back(pipe_ahead(0.0, 0.0, 1.75, 0.04, 0.0));
  const StereoPair img = r.render(s, 0);
  const vision::PipeResult at0 = locator.locate(img.left, img.right, 0.0, 0.0);
  const vision::PipeResult at30 = locator.locate(img.left, img.right, 0.0, 0.3);
  ASSERT_TRUE(at0.found());
  ASSERT_TRUE(at30.found());
  EXPECT_NEAR(at30.grab_point_m.z(), 0.3, 1e-9);
  EXPECT_NEAR(at30.grab_point_m.x() - at0.grab_point_m.x(), 0.3 * std::tan(0.04), 0.004);
  EXPECT_GT(at0.confidence, 0.5);
  EXPECT_NEAR(at0.diameter_m, 0.073, 0.01);
}

// The operator's view draws the band edges the detector measured and the
// stands it saw beside the workspace: each edge sample lies on the pipe's
// true silhouette, and the 73 mm stand racked at x0 = -0.62 m is named
// where it stands (its neighbour at -0.71 m is not paired at this pose).
TEST_F(PipeAccuracy, TheResultCarriesTheMeasuredBandEdgesAndTheStandsBesideTheWorkspace) {
  StereoRenderer r(world, {}, 15);
  WorldState s;
  s.pipes.push_back(pipe_ahead(0.0, 0.10, 1.75, 0.0, 0.0));
  s.racked = default_world_clutter();
  const StereoPair img = r.render(s, 0);
  const vision::PipeResult res = locator.locate(img.left, img.right, 0.0, 0.0);
  ASSERT_TRUE(res.found()) << res.reason;
  const Vec3 g1 = vision::base_to_torso(0.0, s.pipes[0].grab_point_m);
  const double radius = 0.5 * 0.073;
  for (int side = 0; side < 2; ++side) {
    const vision::PinholeCamera& cam = side == 0 ? world.rig.left : world.rig.right;
    const auto& e = res.band_edges[static_cast<std::size_t>(side)];
    ASSERT_GE(e.first.size(), 20u) << "side " << side;
    ASSERT_LE(e.first.size(), vision::PipeResult::kEdgeSamples);
    ASSERT_EQ(e.first.size(), e.second.size());
    // The true silhouette at each sample's row: the vertical axis (x1 = 0.1,
    // z1 = 1.75 in {1}: y1 is down) projected, and its width at that depth.
    double worst_mid = 0.0, worst_width = 0.0;
    std::vector<double> widths_off;
    for (std::size_t k = 0; k < e.first.size(); ++k) {
      EXPECT_NEAR(e.first[k].y(), e.second[k].y(), 1e-9);
      EXPECT_LT(e.first[k].x(), e.second[k].x());
      // The axis point whose projection falls on this row (bisection on y1).
      double lo = -3.0, hi = 3.0;
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        const auto p = vision::project(cam, Vec3(g1.x(), mid, g1.z()));
        if (p->y() < e.first[k].y()) lo = mid; else hi = mid;
      }
      const Vec3 a(g1.x(), 0.5 * (lo + hi), g1.z());
      const auto c = vision::project(cam, a);
      const auto pl = vision::project(cam, a - Vec3(radius, 0.0, 0.0));
      const auto pr = vision::project(cam, a + Vec3(radius, 0.0, 0.0));
      const double dm = std::abs(0.5 * (e.first[k].x() + e.second[k].x()) - c->x());
      const double dw = std::abs((e.second[k].x() - e.first[k].x()) - (pr->x() - pl->x()));
      widths_off.push_back(dw);
      worst_mid = std::max(worst_mid, dm);
      worst_width = std::max(worst_width, dw);
    }
    std::sort(widths_off.begin(), widths_off.end());
    const double median_width = widths_off[widths_off.size() / 2];
    std::printf("side %d: %zu edge samples, worst centre %.2f px, width off by %.2f px median, %.2f px worst\n", side,
                e.first.size(), worst_mid, median_width, worst_width);
    // Measured: centres within 0.2-0.7 px, widths within 0.6 px median; the
    // top rows of the left image (the pipe far above the plane, 30 px wide)
    // measure it up to 2 px wider than this straight-on estimate.
    EXPECT_LT(worst_mid, 1.0) << "side " << side;
    EXPECT_LT(median_width, 1.0) << "side " << side;
    EXPECT_LT(worst_width, 3.0) << "side " << side;
  }
  for (const Vec3& st : res.stands_m) std::printf("stand seen at (%.3f, %.3f)\n", st.x(), st.y());
  const Vec2 want(-0.62, 2.10);
  EXPECT_TRUE(std::any_of(res.stands_m.begin(), res.stands_m.end(),
                          [&](const Vec3& st) { return (st.head<2>() - want).norm() < 0.02; }));
  for (const Vec3& st : res.stands_m) {
    EXPECT_FALSE(st.x() > -0.55 && st.x() < 0.55 && st.y() > 1.4 && st.y() < 2.1) << "a stand inside the workspace";
  }
}

}  // namespace
}  // namespace tdh::sim
