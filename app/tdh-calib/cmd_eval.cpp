// `tdh-calib eval`: the accuracy of a model on a sample CSV with known
// positions (thesis Tables 3-1/3-2 and 5-3 to 5-6).
//   tdh-calib eval --model model.yaml --samples val.csv [--json]
//   tdh-calib eval --model model.yaml --reference survey.csv [--json]
// With --reference the figures are those of the surveyed reference points
// (their pixels triangulated against the survey), separate from any FK test.
// --json prints one object with exactly the keys
//   n, mae_x_m, mae_y_m, mae_z_m, mae_ed_m, std_ed_m, max_x_m, max_y_m, max_z_m, max_ed_m, rms_reproj_px
#include "calib_common.hpp"
#include "subcommand.hpp"

#include <nlohmann/json.hpp>

#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>

namespace {

struct Options {
  std::string model, samples, reference;
  bool json = false;
};

int run_eval(const Options& o) {
  const tdh::vision::StereoModel model = tdh::config::load_model(o.model);
  if (o.samples.empty() == o.reference.empty()) {
    throw tdh::calib::InputError("give either --samples or --reference");
  }
  const std::string file = o.samples.empty() ? o.reference : o.samples;
  auto samples = tdh::calib::read_calibration_samples(file);
  if (!o.reference.empty()) {
    // Surveyed positions are the truth: no arm correction applies to them.
    for (auto& s : samples) s.d2_m = std::numeric_limits<double>::quiet_NaN();
  } else if (const auto notes = tdh::config::load_model_notes(o.model); notes.arm_poly) {
    // Forward-kinematics positions of a model solved with a survey: the
    // surveyed arm error corrects them as it corrected the sweep.
    samples = tdh::vision::apply_arm_correction(samples, *notes.arm_poly);
  }
  const tdh::vision::AccuracyFigures f = tdh::vision::evaluate(model, samples);
  if (f.n == 0) {
    throw tdh::calib::InputError(file + ": none of the " + std::to_string(samples.size()) +
                                 " samples can be triangulated with " + o.model);
  }
  if (f.failed > 0) {
    std::cerr << "tdh-calib eval: " << f.failed << " of " << samples.size()
              << " samples could not be triangulated (behind a camera or degenerate) and are not counted\n";
  }
  if (o.json) {
    nlohmann::ordered_json j;
    j["n"] = f.n;
    j["mae_x_m"] = f.mae_x_m;
    j["mae_y_m"] = f.mae_y_m;
    j["mae_z_m"] = f.mae_z_m;
    j["mae_ed_m"] = f.mae_ed_m;
    j["std_ed_m"] = f.std_ed_m;
    j["max_x_m"] = f.max_x_m;
    j["max_y_m"] = f.max_y_m;
    j["max_z_m"] = f.max_z_m;
    j["max_ed_m"] = f.max_ed_m;
    j["rms_reproj_px"] = f.rms_reproj_px;
    std::cout << j.dump() << "\n";
    return tdh::app::kExitOk;
  }
  const auto cm = [](double m) { return m * 100.0; };
  std::cout << std::fixed << std::setprecision(4) << o.model << " (" << tdh::vision::to_string(model.method)
            << ") on " << (o.reference.empty() ? o.samples : "the reference points of " + o.reference) << ", " << f.n << " points, errors in cm:\n"
            << "           MAE       max\n"
            << "  x0   " << std::setw(8) << cm(f.mae_x_m) << "  " << std::setw(8) << cm(f.max_x_m) << "\n"
            << "  y0   " << std::setw(8) << cm(f.mae_y_m) << "  " << std::setw(8) << cm(f.max_y_m) << "\n"
            << "  z0   " << std::setw(8) << cm(f.mae_z_m) << "  " << std::setw(8) << cm(f.max_z_m) << "\n"
            << "  ED   " << std::setw(8) << cm(f.mae_ed_m) << "  " << std::setw(8) << cm(f.max_ed_m)
            << "   (STD " << cm(f.std_ed_m) << ")\n"
            << std::setprecision(3) << "reprojection RMS " << f.rms_reproj_px << " px\n";
  return tdh::app::kExitOk;
}

const tdh::app::Subcommand reg{"eval", "Accuracy of a stereo model on samples with known positions",
                               [](CLI::App& sub) {
                                 auto o = std::make_shared<Options>();
                                 sub.add_option("--model", o->model, "model file (YAML)")->required();
                                 sub.add_option("--samples", o->samples, "sample CSV with known positions");
                                 sub.add_option("--reference", o->reference,
                                                "surveyed reference points: their surveyed x0,y0,z0 are the known "
                                                "positions");
                                 sub.add_flag("--json", o->json, "print the figures as one JSON object");
                                 return [o] { return run_eval(*o); };
                               }};

}  // namespace
