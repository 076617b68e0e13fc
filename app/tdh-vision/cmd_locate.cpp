// `tdh-vision locate`: the pipe's axis, grab point and joint set-points from
// one stereo pair on disk, with a model file (offline check of a recording or
// of what the box saw). Exit 0 with a result (found or not), 2 on bad input.
#include "image_input.hpp"
#include "subcommand.hpp"

#include "tdh/config/model_file.hpp"
#include "tdh/config/yaml_reader.hpp"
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
  bool json = false;
};

constexpr double kDeg = M_PI / 180.0;

// The robot section of config/vision.yaml (a3, theta3 for grabbing, limits).
void read_robot(const std::string& file, tdh::vision::TdhGeometry& g, double& theta3_rad) {
  const auto root = tdh::config::YamlReader::load_file(file);
  const auto r = root.child("robot");
  g.a3_m = r.get_or<double>("a3_m", g.a3_m, {0.05, 5.0});
  theta3_rad = r.get_or<double>("theta3_grab_deg", theta3_rad / kDeg, {-360.0, 360.0}) * kDeg;
  if (auto lim = r.optional_child("limits")) {
    auto& L = g.limits;
    if (lim->has("theta1_deg")) {
      auto v = lim->get_doubles("theta1_deg", 2);
      L.theta1_min_rad = v[0] * kDeg;
      L.theta1_max_rad = v[1] * kDeg;
    }
    if (lim->has("d2_m")) {
      auto v = lim->get_doubles("d2_m", 2);
      L.d2_min_m = v[0];
      L.d2_max_m = v[1];
    }
    if (lim->has("theta3_deg")) {
      auto v = lim->get_doubles("theta3_deg", 2);
      L.theta3_min_rad = v[0] * kDeg;
      L.theta3_max_rad = v[1] * kDeg;
    }
  }
}

int run_locate(const Options& o) {
  using namespace tdh;
  vision::StereoModel model;
  vision::TdhGeometry geom;
  double theta3 = -90.0 * kDeg;
  try {
    model = config::load_model(o.model);
    if (model.method == vision::ModelMethod::affine) {
      // The pipe locator needs camera centres; an affine camera has none.
      throw config::ConfigError(o.model, "method",
                                "an affine (weak-perspective) model is for comparison in tdh-calib only; locating "
                                "needs a pinhole model (dlt, sdlt or refined)");
    }
    if (!o.config.empty()) read_robot(o.config, geom, theta3);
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
  const vision::PipeLocator locator(model);
  const vision::PipeResult r = locator.locate(left, right, o.theta1_rad, o.plane_height_m);
  if (r.status == vision::PipeStatus::bad_image) {
    std::cerr << "tdh-vision locate: " << r.reason << "\n";
    return app::kExitUsage;
  }
  vision::IkResult ik;
  if (r.found()) ik = vision::inverse(geom, r.grab_point_m.head<2>(), theta3);

  if (o.json) {
    nlohmann::json j;
    j["pipe_found"] = r.found();
    j["confidence"] = r.confidence;
    j["points"] = r.points;
    j["band_points"] = {r.band_points_left, r.band_points_right};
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
      sub.add_option("--config", o->config, "vision.yaml with the robot section (default: a3 = 1 m, theta3 = -90 deg)");
      sub.add_flag("--json", o->json, "print one JSON object");
      return [o] { return run_locate(*o); };
    }};

}  // namespace
