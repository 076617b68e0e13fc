// `tdh-vision locate`: the pipe's axis, grab point and joint set-points from
// one stereo pair on disk, with a model file (offline check of a recording or
// of what the box saw). Exit 0 with a result (found or not), 2 on bad input.
#include "image_input.hpp"
#include "subcommand.hpp"

#include "tdh/config/model_file.hpp"
#include "tdh/service/service_config.hpp"
#include "tdh/vision/kinematics.hpp"
#include "tdh/vision/pipe_locator.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <tuple>

namespace {

struct Options {
  std::string model, left, right, config;
  double theta1_rad = 0.0;
  double plane_height_m = 0.0;
  double pipe_diameter_m = 0.0;  // 0: the configuration's (detect.pipe.diameter_m)
  bool json = false;
};

int run_locate(const Options& o) {
  using namespace tdh;
  vision::StereoModel model;
  // The box's own configuration when given: the same detect.pipe (the pipe's
  // diameter, where it can be and where it is presented, the detector's
  // settings) and robot sections as `tdh-vision run` reads, so a result is
  // reproduced as the box found it; without it, the defaults.
  service::ServiceConfig cfg;
  try {
    model = config::load_model(o.model);
    if (model.method == vision::ModelMethod::affine) {
      // The pipe locator needs camera centres; an affine camera has none.
      throw config::ConfigError(o.model, "method",
                                "an affine (weak-perspective) model is for comparison in tdh-calib only; locating "
                                "needs a pinhole model (dlt, sdlt or refined)");
    }
    if (!o.config.empty()) cfg = service::load_service_config(o.config);
  } catch (const std::exception& e) {
    std::cerr << "tdh-vision locate: " << e.what() << "\n";
    return app::kExitUsage;
  }
  cv::Mat left, right;
  const cv::Size calibrated(model.image.width, model.image.height);
  for (const auto& [img, path, which] : {std::tuple{&left, &o.left, "left"}, std::tuple{&right, &o.right, "right"}}) {
    const std::string err = app::read_image(*path, which, calibrated, *img);
    if (!err.empty()) {
      std::cerr << "tdh-vision locate: " << err << "\n";
      return app::kExitUsage;
    }
  }
  vision::PipeLocatorConfig pipe = cfg.detect.pipe;
  if (o.pipe_diameter_m > 0.0) pipe.pipe_diameter_m = o.pipe_diameter_m;  // the job's size, as the PLC writes it
  const vision::PipeLocator locator(model, pipe);
  const vision::PipeResult r = locator.locate(left, right, o.theta1_rad, o.plane_height_m);
  if (r.status == vision::PipeStatus::bad_image) {
    std::cerr << "tdh-vision locate: " << r.reason << "\n";
    return app::kExitUsage;
  }
  vision::IkResult ik;
  if (r.found()) ik = vision::inverse(cfg.robot.geometry, r.grab_point_m.head<2>(), cfg.robot.theta3_grab_rad);

  if (o.json) {
    nlohmann::json j;
    j["pipe_found"] = r.found();
    j["confidence"] = r.confidence;
    j["points"] = r.points;
    j["band_points"] = {r.band_points_left, r.band_points_right};
    j["expected_diameter_m"] = pipe.pipe_diameter_m;
    if (r.found()) {
      j["grab_point_m"] = {r.grab_point_m.x(), r.grab_point_m.y(), r.grab_point_m.z()};
      j["axis_point_m"] = {r.axis_point_m.x(), r.axis_point_m.y(), r.axis_point_m.z()};
      j["axis_direction"] = {r.axis_direction.x(), r.axis_direction.y(), r.axis_direction.z()};
      j["rms_residual_m"] = r.rms_residual_m;
      j["diameter_m"] = r.diameter_m;
      j["joints"] = {{"theta1_rad", ik.joints.theta1_rad},
                     {"d2_m", ik.joints.d2_m},
                     {"theta3_rad", ik.joints.theta3_rad},
                     {"reachable", ik.ok()},
                     {"ik_status", vision::to_string(ik.status)}};
    } else {
      j["reason"] = r.reason;
      j["grab_point_m"] = nullptr;
      j["axis_point_m"] = nullptr;
      j["axis_direction"] = nullptr;
      j["joints"] = {{"theta1_rad", nullptr}, {"d2_m", nullptr}, {"theta3_rad", nullptr}, {"reachable", false}};
    }
    std::cout << j.dump(2) << "\n";
    return app::kExitOk;
  }
  if (!r.found()) {
    std::cout << "pipe found: no (" << r.reason << ")\n";
    return app::kExitOk;
  }
  std::printf("pipe found: yes (confidence %.2f, %ld points, rms %.2f mm, diameter %.1f mm)\n", r.confidence,
              r.points, r.rms_residual_m * 1e3, r.diameter_m * 1e3);
  std::printf("axis point {0}:     %.4f %.4f %.4f m\n", r.axis_point_m.x(), r.axis_point_m.y(), r.axis_point_m.z());
  std::printf("axis direction {0}: %.4f %.4f %.4f\n", r.axis_direction.x(), r.axis_direction.y(),
              r.axis_direction.z());
  std::printf("grab point {0}:     %.4f %.4f %.4f m (plane z0 = %.3f m)\n", r.grab_point_m.x(), r.grab_point_m.y(),
              r.grab_point_m.z(), o.plane_height_m);
  if (ik.ok()) {
    std::printf("set-points:         theta1 %.4f rad, d2 %.4f m, theta3 %.4f rad\n", ik.joints.theta1_rad,
                ik.joints.d2_m, ik.joints.theta3_rad);
  } else {
    std::printf("set-points:         not reachable (%s)\n", vision::to_string(ik.status));
  }
  return app::kExitOk;
}

const tdh::app::Subcommand reg{
    "locate", "Locate the pipe in a stereo pair: axis, grab point, IK set-points", [](CLI::App& sub) {
      auto o = std::make_shared<Options>();
      sub.add_option("--model", o->model, "stereo model file (YAML)")->required();
      sub.add_option("--left", o->left, "left image (PNG)")->required();
      sub.add_option("--right", o->right, "right image (PNG)")->required();
      sub.add_option("--theta1", o->theta1_rad, "torso angle at capture, rad");
      sub.add_option("--plane-height", o->plane_height_m, "gripper plane height h0 in {0}, m");
      sub.add_option("--config", o->config,
                     "the box's vision.yaml: its detect.pipe and robot sections (default: the 73 mm pipe, the default "
                     "world's workspace, a3 = 1 m, theta3 = -90 deg)");
      sub.add_option("--pipe-diameter", o->pipe_diameter_m,
                     "the job's pipe diameter, m (as the PLC writes pipe_diameter; default: the configuration's)")
          ->check(CLI::Range(0.01, 0.6));
      sub.add_flag("--json", o->json, "print one JSON object");
      return [o] { return run_locate(*o); };
    }};

}  // namespace
