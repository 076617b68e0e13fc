// `tdh-calib solve`: a stereo model from a calibration sample CSV.
//   tdh-calib solve --samples calib.csv --method dlt|sdlt|refined|affine|auto [--distortion dist.yaml]
//                   [--holdout holdout.csv] [--no-sag] [--sag-reference-d2 M]
//                   [--reference survey.csv [--a3 M] [--led-heights M...] [--reference-bound M]]
//                   --out model.yaml
// --method auto proposes the candidate the evidence favours (DLT, SDLT,
// refined with and without the arm term; model_choice.hpp) and prints every
// candidate's evidence. --reference corrects the sweep's positions by the
// arm-error polynomial fitted to surveyed reference points (thesis 6.2.2)
// in place of the in-situ sag, and reports the accuracy at those points.
// Exit 0 with the model written atomically; 2 for bad usage, a bad file or a
// data set that gives no model (nothing is written then).
#include "calib_common.hpp"
#include "subcommand.hpp"

#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>

namespace {

struct Options {
  std::string samples, method, distortion, holdout, out, reference;
  double a3_m = 1.0;
  bool a3_given = false;
  std::vector<double> led_heights_m;
  double reference_bound_m = 0.010;
  int width = 640, height = 480;
  bool no_sag = false;
  double sag_reference_d2_m = std::numeric_limits<double>::quiet_NaN();
};

int run_solve(const Options& o) {
  tdh::calib::SolveRequest req;
  req.samples_file = o.samples;
  req.choose = o.method == "auto";
  req.method = req.choose ? tdh::vision::ModelMethod::refined : *tdh::vision::model_method_from_string(o.method);
  if (!o.reference.empty()) req.reference_file = o.reference;
  req.geometry.a3_m = o.a3_m;
  req.a3_given = o.a3_given;
  if (!o.led_heights_m.empty()) {
    req.led_heights_m = o.led_heights_m;
    req.led_heights_given = true;
  }
  req.reference_bound_m = o.reference_bound_m;
  if (!o.distortion.empty()) req.distortion = tdh::config::load_distortion(o.distortion);
  if (!o.holdout.empty()) req.holdout_file = o.holdout;
  req.image = {o.width, o.height};
  req.refine.estimate_arm_sag = !o.no_sag;
  req.refine.arm_sag_reference_d2_m = o.sag_reference_d2_m;
  tdh::calib::SolveNotes notes;
  const tdh::vision::StereoModel model = tdh::calib::solve(req, &notes);
  tdh::config::save_model(o.out, model, notes.model);
  if (notes.choice) {
    std::cout << "candidates (block-wise held-out error against each one's own positions, and how far each "
                 "triangulates the sweep from the chosen one):\n";
    for (const auto& c : notes.choice->candidates) {
      std::cout << "  " << std::left << std::setw(12) << tdh::vision::to_string(c.kind) << std::right;
      if (!c.solved) {
        std::cout << (c.reason.empty() ? "not solved" : c.reason) << "\n";
        continue;
      }
      std::cout << std::fixed << std::setprecision(3) << c.cv_mae_ed_m * 1000.0 << " mm (" << std::showpos
                << c.cv_diff_m * 1000.0 << std::noshowpos << " +- " << c.cv_diff_se_m * 1000.0 << "), apart "
                << c.disagreement_m * 1000.0 << " mm\n";
    }
    std::cout << "chosen " << notes.model.choice << ": " << notes.model.choice_reason << "\n";
  }
  for (const auto& w : notes.warnings) std::cerr << "tdh-calib solve: warning: " << w << "\n";
  const auto& f = model.figures;
  // The method solved (with --method auto, the one chosen).
  std::cout << std::fixed << std::setprecision(3) << "wrote " << o.out << ": "
            << (req.choose ? notes.model.choice + " (chosen by --method auto)" : std::string(tdh::vision::to_string(model.method)))
            << " model from "
            << f.samples << " samples (" << f.inliers << " inliers), reprojection RMS " << f.rms_reproj_px << " px";
  if (f.holdout_samples > 0) {
    std::cout << std::setprecision(2) << "; holdout " << f.holdout_samples << " points: mean error "
              << f.mae_ed_m * 1000.0 << " mm, std " << f.std_ed_m * 1000.0 << " mm, max " << f.max_ed_m * 1000.0
              << " mm";
  }
  if (model.arm_sag) {
    const auto& s = *model.arm_sag;
    std::cout << std::setprecision(3) << "; arm sag " << s.drop_per_m * 1000.0 << " mm per m of retraction from d2 = "
              << s.reference_d2_m << " m";
  }
  if (notes.model.arm_poly) {
    const auto& a = *notes.model.arm_poly;
    std::cout << std::setprecision(2) << "; surveyed arm error: order " << a.order
              << (!a.has_lean() ? "" : a.has_varying_lean() ? " with the tool's lean varying with the joints" : " with the tool's lean") << " from " << a.poses << " poses ("
              << a.points << " points, fit RMS " << a.fit_rms_m * 1000.0 << " mm); reference points: mean error "
              << a.reference_mae_m * 1000.0 << " mm, max " << a.reference_max_m * 1000.0 << " mm";
  }
  std::cout << "\n";
  return tdh::app::kExitOk;
}

const tdh::app::Subcommand reg{
    "solve", "Solve a DLT, SDLT, refined or affine stereo model from a calibration sample CSV", [](CLI::App& sub) {
      auto o = std::make_shared<Options>();
      sub.add_option("--samples", o->samples, "calibration CSV (x0,y0,z0,theta1,xl,yl,xr,yr)")->required();
      sub.add_option("--method", o->method,
                     "model to solve (affine: the weak-perspective model of thesis 6.1.6, for comparison)")
          ->required()
          ->check(CLI::IsMember({"dlt", "sdlt", "refined", "affine", "auto"}));
      sub.add_option("--distortion", o->distortion, "separately measured lens distortion (dlt/sdlt/affine only)");
      sub.add_option("--holdout", o->holdout, "held-out samples for the accuracy figures of the model file");
      sub.add_option("--out", o->out, "model file to write (YAML)")->required();
      sub.add_flag("--no-sag", o->no_sag,
                   "refined: do not estimate the arm sag (it is estimated when the samples have a d2 column)");
      sub.add_option("--sag-reference-d2", o->sag_reference_d2_m,
                     "refined: d2 where the arm does not sag, m (default: the largest d2 of the samples; the "
                     "service uses the joint's full extension)");
      sub.add_option("--reference", o->reference,
                     "surveyed reference points (samples schema plus d2 and theta3; x0,y0,z0 as surveyed)");
      CLI::Option* a3 = sub.add_option("--a3", o->a3_m,
                     "gripper arm length for the reference poses' kinematics, m (default: read from the samples' "
                     "x0,y0 and d2 when they are its forward kinematics; else 1.0)")
          ->check(CLI::Range(0.05, 5.0));
      sub.add_option("--led-heights", o->led_heights_m,
                     "the tool's LED heights above the gripper plane, m (default: read from the samples' z0 when "
                     "they are forward kinematics; else 0.085 0.185 0.285 0.385)")
          ->check(CLI::Range(0.0, 2.0))
          ->expected(1, 16);
      sub.add_option("--reference-bound", o->reference_bound_m,
                     "largest disagreement of a reference point's survey with its images, m (default 0.010)")
          ->check(CLI::Range(0.001, 1.0));
      sub.add_option("--width", o->width, "image width, px")->check(CLI::Range(16, 16384));
      sub.add_option("--height", o->height, "image height, px")->check(CLI::Range(16, 16384));
      return [o, a3] {
        o->a3_given = a3->count() > 0;
        return run_solve(*o);
      };
    }};

}  // namespace
