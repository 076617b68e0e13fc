// Writes the inputs of the tdh-vision locate / leds integration test: PNG
// pairs rendered by the camera simulator from the default world, the true
// stereo model, and the truth of each scene (truth.json), into one directory.
//
// usage: tdh_test_render_pairs OUT_DIR
//
// Scenes (OUT_DIR/<scene>_left.png, <scene>_right.png):
//   pipe        a hanging pipe at theta1 = 0 among the default clutter
//   pipe_turned the same kind of pipe seen with the torso turned (theta1 = -0.2 rad)
//   clutter     the clutter alone, no pipe
//   leds        the LED tool on its plate (4 LEDs)
//   overexposed the pipe scene with a saturated left image
//   black       the pipe scene with a black right camera
//   colour      the pipe scene with the left image stored as 8-bit BGR
//   small       the pipe scene at 320x240 (wrong size)
#include "tdh/config/model_file.hpp"
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/stereo_renderer.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

namespace {

using namespace tdh;

sim::PipeState pipe_at(double x0, double y0, double tilt_x, double tilt_y) {
  sim::PipeState p;
  p.segment.axis_dir = vision::Vec3(std::tan(tilt_x), std::tan(tilt_y), 1.0).normalized();
  p.segment.length_m = 8.0;
  p.segment.bottom_m = vision::Vec3(x0, y0, 0.0) - 3.0 / p.segment.axis_dir.z() * p.segment.axis_dir;
  p.grab_point_m = vision::Vec3(x0, y0, 0.0);
  return p;
}

std::vector<sim::ClutterPipe> clutter() {
  std::vector<sim::ClutterPipe> c = sim::default_pipes().clutter.racked;
  for (const sim::ClutterPipe& p : sim::default_racked_pipes()) c.push_back(p);
  return c;
}

bool write_pair(const std::string& dir, const std::string& scene, const cv::Mat& l, const cv::Mat& r) {
  return cv::imwrite(dir + "/" + scene + "_left.png", l) && cv::imwrite(dir + "/" + scene + "_right.png", r);
}

nlohmann::json vec(const vision::Vec3& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  const sim::World world = sim::default_world();
  const sim::StereoRenderer renderer(world, {}, 5);

  vision::StereoModel model;
  model.method = vision::ModelMethod::refined;
  model.image = world.rig.image;
  model.left = world.rig.left;
  model.right = world.rig.right;
  config::save_model(dir + "/model.yaml", model);

  nlohmann::json truth;
  bool ok = true;

  sim::WorldState pipe;
  pipe.pipes.push_back(pipe_at(0.12, 1.72, 0.02, -0.01));
  pipe.racked = clutter();
  const sim::StereoPair pp = renderer.render(pipe, 1);
  ok &= write_pair(dir, "pipe", pp.left, pp.right);
  truth["pipe"] = {{"theta1_rad", 0.0}, {"grab_point_m", vec(pipe.pipes[0].grab_point_m)},
                   {"axis_direction", vec(pipe.pipes[0].segment.axis_dir)}};

  // Seen with the torso turned: the pipe ahead of the cameras, its grab
  // point in {0} follows the turn.
  sim::WorldState turned;
  turned.true_joints.theta1_rad = -0.2;
  const vision::Vec3 ahead1(-0.1, 0.0, 1.8);  // x1 lateral, z1 forward, at the plane
  const vision::Vec3 g0 = vision::torso_to_base(-0.2, ahead1);
  turned.pipes.push_back(pipe_at(g0.x(), g0.y(), 0.0, 0.02));
  turned.racked = clutter();
  const sim::StereoPair tp = renderer.render(turned, 2);
  ok &= write_pair(dir, "pipe_turned", tp.left, tp.right);
  truth["pipe_turned"] = {{"theta1_rad", -0.2}, {"grab_point_m", vec(turned.pipes[0].grab_point_m)},
                          {"axis_direction", vec(turned.pipes[0].segment.axis_dir)}};

  sim::WorldState empty;
  empty.racked = clutter();
  const sim::StereoPair cp = renderer.render(empty, 3);
  ok &= write_pair(dir, "clutter", cp.left, cp.right);

  // The LED tool, as the calibration sweep shows it; truth in observed pixels.
  sim::WorldState leds;
  leds.true_joints = {0.0, 0.85, -1.5708};
  leds.true_gripper_p0 = sim::true_gripper_point(world.robot, leds.true_joints);
  leds.led_tool_mounted = true;
  leds.leds_on = true;
  leds.true_led_points_m = sim::true_led_points(world.robot, world.tool, leds.true_joints);
  const sim::StereoPair lp = renderer.render(leds, 4);
  ok &= write_pair(dir, "leds", lp.left, lp.right);
  nlohmann::json led_px = nlohmann::json::array();
  for (const vision::Vec3& p0 : leds.true_led_points_m) {
    const vision::Vec3 p1 = vision::base_to_torso(0.0, p0);
    const auto l = vision::project(world.rig.left, p1);
    const auto r = vision::project(world.rig.right, p1);
    if (!l || !r) return 1;
    led_px.push_back({{"left_px", {l->x(), l->y()}}, {"right_px", {r->x(), r->y()}}});
  }
  truth["leds"] = {{"bar", led_px}};  // LedTool::led_heights_m order: lowest first

  // Three times the exposure: the backdrop saturates, the pipe stays dark.
  cv::Mat bright;
  pp.left.convertTo(bright, -1, 3.0);
  ok &= write_pair(dir, "overexposed", bright, pp.right);
  const cv::Mat black(pp.right.size(), CV_8UC1, cv::Scalar(2));
  ok &= write_pair(dir, "black", pp.left, black);
  cv::Mat colour;
  cv::cvtColor(pp.left, colour, cv::COLOR_GRAY2BGR);
  ok &= write_pair(dir, "colour", colour, pp.right);
  cv::Mat small_l, small_r;
  cv::resize(pp.left, small_l, cv::Size(320, 240));
  cv::resize(pp.right, small_r, cv::Size(320, 240));
  ok &= write_pair(dir, "small", small_l, small_r);

  std::ofstream(dir + "/truth.json") << truth.dump(2) << "\n";
  if (!ok) {
    std::fprintf(stderr, "cannot write the PNG pairs to %s\n", dir.c_str());
    return 1;
  }
  return 0;
}
