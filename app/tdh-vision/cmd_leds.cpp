// `tdh-vision leds`: the LED pairs the calibration would use, from one stereo
// pair on disk. Exit 0 with a result (matched or not), 2 on bad input.
#include "image_input.hpp"
#include "subcommand.hpp"

#include "tdh/config/model_file.hpp"
#include "tdh/vision/detect_leds.hpp"
#include "tdh/vision/image_view.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <iostream>
#include <memory>
#include <optional>

namespace {

struct Options {
  std::string left, right, model;
  int expected = 4;
  bool json = false;
};

int run_leds(const Options& o) {
  using namespace tdh;
  // The calibrated image size when a model is given; otherwise the two
  // images must at least agree with each other.
  std::optional<vision::ImageSize> calibrated;
  if (!o.model.empty()) {
    try {
      calibrated = config::load_model(o.model).image;
    } catch (const std::exception& e) {
      std::cerr << "tdh-vision leds: " << e.what() << "\n";
      return app::kExitUsage;
    }
  }
  cv::Mat imgs[2];
  const std::string* paths[2] = {&o.left, &o.right};
  const char* which[2] = {"left", "right"};
  std::optional<cv::Size> expected_size;
  if (calibrated) expected_size = cv::Size(calibrated->width, calibrated->height);
  for (int i = 0; i < 2; ++i) {
    const std::string err = app::read_image(*paths[i], which[i], expected_size, imgs[i]);
    if (!err.empty()) {
      std::cerr << "tdh-vision leds: " << err << "\n";
      return app::kExitUsage;
    }
  }
  if (!calibrated && imgs[0].size() != imgs[1].size()) {
    std::cerr << "tdh-vision leds: image sizes differ: " << o.left << " is " << imgs[0].cols << "x" << imgs[0].rows
              << ", " << o.right << " is " << imgs[1].cols << "x" << imgs[1].rows << "\n";
    return app::kExitUsage;
  }
  const vision::ImageSize expected = calibrated.value_or(vision::ImageSize{imgs[0].cols, imgs[0].rows});
  vision::MonoImage mono[2];
  for (int i = 0; i < 2; ++i) {
    mono[i] = vision::to_mono8(imgs[i], expected);
    if (!mono[i].ok()) {
      std::cerr << "tdh-vision leds: " << *paths[i] << " (" << imgs[i].cols << "x" << imgs[i].rows
                << "): " << vision::to_string(mono[i].status) << " (" << expected.width << "x" << expected.height
                << ")\n";
      return app::kExitUsage;
    }
  }
  const vision::LedDetection l = vision::detect_leds(mono[0].gray);
  const vision::LedDetection r = vision::detect_leds(mono[1].gray);
  vision::LedMatchConfig mc;
  mc.expected_leds = o.expected;
  const vision::LedMatch m = vision::match_leds(l, r, mc);
  if (o.json) {
    nlohmann::json j;
    j["matched"] = m.ok();
    j["blobs"] = {l.blobs.size(), r.blobs.size()};
    j["pairs"] = nlohmann::json::array();
    for (const auto& p : m.pairs) {
      j["pairs"].push_back({{"bar_index", p.bar_index},
                            {"left_px", {p.left_px.x(), p.left_px.y()}},
                            {"right_px", {p.right_px.x(), p.right_px.y()}}});
    }
    if (!m.ok()) j["reason"] = vision::to_string(m.status);
    std::cout << j.dump(2) << "\n";
    return app::kExitOk;
  }
  std::printf("blobs: %zu left, %zu right\n", l.blobs.size(), r.blobs.size());
  if (!m.ok()) {
    std::printf("matched: no (%s)\n", vision::to_string(m.status));
    return app::kExitOk;
  }
  std::printf("matched: %zu pairs (top to bottom)\n", m.pairs.size());
  for (const auto& p : m.pairs) {
    std::printf("  led %d: left (%.3f, %.3f)  right (%.3f, %.3f)  disparity %.2f px\n", p.bar_index, p.left_px.x(),
                p.left_px.y(), p.right_px.x(), p.right_px.y(), p.left_px.x() - p.right_px.x());
  }
  return app::kExitOk;
}

const tdh::app::Subcommand reg{"leds", "Detect and match the calibration LEDs in a stereo pair", [](CLI::App& sub) {
                                 auto o = std::make_shared<Options>();
                                 sub.add_option("--left", o->left, "left image (PNG)")->required();
                                 sub.add_option("--right", o->right, "right image (PNG)")->required();
                                 sub.add_option("--model", o->model,
                                                "stereo model file: the images must have its calibrated size");
                                 sub.add_option("--expected", o->expected, "LEDs on the bar (0 = any)");
                                 sub.add_flag("--json", o->json, "print one JSON object");
                                 return [o] { return run_leds(*o); };
                               }};

}  // namespace
