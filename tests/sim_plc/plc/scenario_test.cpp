// The scenario files and the pipe world: every shipped scenario loads, the
// stand hangs near-vertically through the workspace and sways as configured,
// and a bad scenario names the file and key.
#include "tdh/config/config_error.hpp"
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/scenario_plc.hpp"
#include "tdh/sim/world_state.hpp"

#include <gtest/gtest.h>

#include <array>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace tdh::sim {
namespace {

std::string scenario(const std::string& name) { return std::string(TDH_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml"; }

TEST(Scenarios, AllShippedScenariosLoad) {
  for (const char* n : {"default", "fast_sway", "edge", "no_pipe"}) {
    SCOPED_TRACE(n);
    const World w = load_world(scenario(n));
    const PipesScenario p = load_pipes(scenario(n));
    const PlcSpec s = load_plc_spec(scenario(n), w);
    EXPECT_EQ(w.name, n);
    EXPECT_DOUBLE_EQ(s.scan_period_s, 0.010);
    EXPECT_DOUBLE_EQ(p.pipe.diameter_m, 0.073);
    EXPECT_EQ(p.pipe.present, std::string(n) != "no_pipe");
    EXPECT_GE(p.clutter.racked.size(), 5u);
  }
  EXPECT_DOUBLE_EQ(load_pipes(scenario("fast_sway")).pipe.sway_amplitude_m, 0.06);
  EXPECT_EQ(load_pipes(scenario("edge")).pipe.positions.size(), 4u);
}

TEST(Pipes, HangNearVerticalThroughTheWorkspaceAndSwayAsConfigured) {
  PipesScenario p = load_pipes(scenario("default"));
  PipeField f(p, 11);
  for (int k = 0; k < 20; ++k) {
    f.present_next(50.0 + 10.0 * k);
    double xmin = 1e9, xmax = -1e9, ymin = 1e9, ymax = -1e9;
    const PipeState s0 = f.state_at(50.0 + 10.0 * k);
    for (int i = 0; i < 400; ++i) {
      const PipeState s = f.state_at(50.0 + 10.0 * k + 0.01 * i);  // 4 s = one sway period
      ASSERT_TRUE(s.visible);
      // Near-vertical: within tilt + sway angle of the vertical.
      EXPECT_GT(s.segment.axis_dir.z(), std::cos(3.0 * M_PI / 180.0));
      // The axis crosses the gripper plane at the published grab point.
      const auto c = plane_crossing(s.segment, 0.0);
      ASSERT_TRUE(c);
      EXPECT_NEAR((*c - s.grab_point_m).norm(), 0.0, 1e-9);
      xmin = std::min(xmin, c->x()), xmax = std::max(xmax, c->x());
      ymin = std::min(ymin, c->y()), ymax = std::max(ymax, c->y());
    }
    EXPECT_GE(xmin, -0.45);
    EXPECT_LE(xmax, 0.45);
    EXPECT_GE(ymin, 1.5);
    EXPECT_LE(ymax, 2.0);
    // Peak-to-peak sway of 2 x amplitude (projected on the sway direction).
    EXPECT_NEAR(std::hypot(xmax - xmin, ymax - ymin), 2.0 * p.pipe.sway_amplitude_m, 0.004);
    // The stand rises at the lift speed until the lift travel is used.
    const PipeState s1 = f.state_at(50.0 + 10.0 * k + 1.0);
    EXPECT_NEAR(s1.segment.bottom_m.z() - s0.segment.bottom_m.z(), p.pipe.lift_speed_m_s * 1.0, 0.002);
    EXPECT_NEAR(f.state_at(50.0 + 10.0 * k + 9.0).segment.bottom_m.z(), -(p.pipe.below_plane_m - p.pipe.lift_travel_m),
                0.002);
  }
}

// A long trip-out racks stand after stand into the same few slots: each place
// in the fingers holds one stand, so the clutter the renderer draws stays bounded.
TEST(Pipes, RackingIntoAnOccupiedSlotReplacesTheStandThere) {
  const PipesScenario p = default_pipes();
  PipeField f(p, 3);
  const std::size_t scenario_stands = f.racked().size();
  const std::array<Vec3, 2> slots{Vec3(-0.90, 1.90, 0.0), Vec3(-0.98, 1.90, 0.0)};
  for (int k = 0; k < 12; ++k) {
    const double t = 10.0 * k;
    f.present_next(t);
    const Vec3 g = f.state_at(t).grab_point_m;
    bool caught = false;
    f.try_grab(t, g, 0.02, &caught);
    ASSERT_TRUE(caught);
    f.update_held(slots[static_cast<std::size_t>(k) % slots.size()], 0.5);
    f.release_to_rack();
    EXPECT_EQ(f.racked().size(), scenario_stands + std::min<std::size_t>(k + 1, slots.size())) << k;
  }
  // The scenario's own stands are never removed.
  for (std::size_t i = 0; i < scenario_stands; ++i) {
    EXPECT_EQ(f.racked()[i].segment.bottom_m, p.clutter.racked[i].segment.bottom_m);
  }
}

TEST(Pipes, SameSeedSamePipes) {
  PipeField a(default_pipes(), 5), b(default_pipes(), 5);
  a.present_next(0.0);
  b.present_next(0.0);
  EXPECT_EQ(a.state_at(1.3).grab_point_m, b.state_at(1.3).grab_point_m);
}

TEST(Scenarios, BadScenarioNamesFileAndKey) {
  const auto path = std::filesystem::temp_directory_path() / "tdh_simplc_bad_scenario.yaml";
  {
    std::ofstream f(path);
    f << "name: bad\npipes:\n  sway_frequency_hz: -1\n";
  }
  try {
    load_pipes(path.string());
    FAIL() << "expected a ConfigError";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("pipes.sway_frequency_hz"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
  {
    std::ofstream f(path);
    f << "name: bad\nplc:\n  tripout:\n    rack_slots:\n      - {x_m: 3.0, y_m: 3.0}\n";
  }
  EXPECT_THROW(load_plc_spec(path.string(), default_world()), config::ConfigError);
  {
    std::ofstream f(path);
    f << "name: bad\nplc:\n  scan_perod_s: 0.01\n";  // typo
  }
  EXPECT_THROW(load_plc_spec(path.string(), default_world()), config::ConfigError);
  std::filesystem::remove(path);
}

TEST(WorldTimeline, InterpolatesBetweenScansAndRefusesTheUnknown) {
  WorldTimeline tl(8, 0.05);
  for (int i = 0; i < 10; ++i) {
    WorldState s;
    s.t_s = 1.0 + 0.01 * i;
    s.true_joints.theta1_rad = 0.1 * i;
    PipeState p;
    p.id = 1;
    p.grab_point_m = {0.0, 1.7 + 0.01 * i, 0.0};
    s.pipes.push_back(p);
    tl.push(s);
  }
  EXPECT_EQ(tl.size(), 8u);  // bounded
  const auto m = tl.at(1.055);
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->true_joints.theta1_rad, 0.55, 1e-9);
  EXPECT_NEAR(m->pipes.front().grab_point_m.y(), 1.755, 1e-9);
  EXPECT_DOUBLE_EQ(m->t_s, 1.055);
  EXPECT_FALSE(tl.at(1.0));           // older than the history kept
  // After the newest scan the world moves on at the last scan's velocity
  // (a camera exposes between scans), for at most the hold time.
  const auto ahead = tl.at(1.09 + 0.004);
  ASSERT_TRUE(ahead);
  EXPECT_NEAR(ahead->true_joints.theta1_rad, 0.94, 1e-9);
  EXPECT_NEAR(ahead->pipes.front().grab_point_m.y(), 1.794, 1e-9);
  EXPECT_TRUE(tl.at(1.09 + 0.04));
  EXPECT_FALSE(tl.at(1.09 + 0.06));
}

}  // namespace
}  // namespace tdh::sim
