// The model the calibration proposes without a survey, and with one, against
// the truth for each arm-error shape of the simulator: every figure is the
// mean Euclidean error on the true positions of a validation area (thesis
// 5.2) for a model fitted to the in-situ sweep alone.
#include "tdh/sim/synth.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/vision/arm_reference.hpp"
#include "tdh/vision/evaluation.hpp"
#include "tdh/vision/model_choice.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <ostream>
#include <string>
#include <vector>

namespace tdh::calib {
namespace {

using sim::ArmErrorShape;
using vision::CalibrationSample;
using vision::CandidateKind;
using vision::StereoModel;

std::vector<CalibrationSample> samples_of(const std::vector<sim::SynthRow>& rows) {
  std::vector<CalibrationSample> out;
  for (const auto& r : rows) out.push_back({r.p0, r.theta1_rad, r.left_px, r.right_px, r.d2_m});
  return out;
}

struct Case {
  ArmErrorShape shape;
  double size_m;
  std::uint64_t seed = 0;  // 0: the scenario's
};

void PrintTo(const Case& c, std::ostream* os) {
  *os << sim::to_string(c.shape) << " " << c.size_m * 1000.0 << " mm, seed " << c.seed;
}

struct Outcome {
  vision::ModelChoice choice;
  // mean Euclidean error [area][candidate], NaN when the candidate was not solved
  std::vector<std::vector<double>> mae;
  std::vector<double> surveyed;  // [area]: the survey-corrected choice
  std::vector<double> oracle;    // [area]: the true rig on the same pixels
  std::vector<std::string> areas;
};

Outcome run(const Case& c) {
  sim::World w = sim::load_world(std::string(TDH_SOURCE_DIR) + "/config/scenarios/default.yaml");
  w.robot.arm_error = {c.shape, c.size_m};
  w.validation.samples_per_area = 1000;
  w.sweep.holdout_samples = 0;
  sim::SynthOptions so;
  so.seed = c.seed != 0 ? c.seed : w.seed;
  const auto data = sim::synthesize(w, so);
  const auto calib = samples_of(data.calib);
  vision::ChoiceOptions co;
  co.refine.arm_sag_reference_d2_m = w.robot.geometry.limits.d2_max_m;
  Outcome o;
  o.choice = vision::choose_model(calib, w.rig.image, co);
  EXPECT_TRUE(o.choice.ok) << o.choice.reason;

  std::vector<vision::ReferencePoint> ref;
  for (const auto& r : data.reference) {
    vision::ReferencePoint p;
    p.surveyed_p0 = r.p0;
    p.joints = {r.theta1_rad, r.d2_m, r.theta3_rad};
    p.led_height_m = w.tool.led_heights_m[static_cast<std::size_t>(r.led)];
    ref.push_back(p);
  }
  const auto fit = vision::fit_arm_polynomial(ref, w.robot.geometry);
  EXPECT_TRUE(fit.ok) << fit.reason;
  vision::ChoiceOptions cr = co;
  cr.try_arm_term = false;
  const auto surveyed = vision::choose_model(vision::apply_arm_correction(calib, fit.poly), w.rig.image, cr);

  std::printf("\n%s %.0f mm: chosen %s (%s)\n", sim::to_string(c.shape), c.size_m * 1000.0,
              vision::to_string(o.choice.chosen), o.choice.why.c_str());
  for (const auto& a : data.validation) {
    const auto val = samples_of(a.rows);
    std::vector<double> row;
    std::printf("  %s:", a.name.c_str());
    for (int k = 0; k < vision::kCandidateKinds; ++k) {
      const bool solved = o.choice.candidates[static_cast<std::size_t>(k)].solved;
      row.push_back(solved ? vision::evaluate(o.choice.models[static_cast<std::size_t>(k)], val).mae_ed_m
                           : std::numeric_limits<double>::quiet_NaN());
      std::printf(" %s %.3f mm", vision::to_string(static_cast<CandidateKind>(k)), row.back() * 1000.0);
    }
    o.surveyed.push_back(vision::evaluate(surveyed.model, val).mae_ed_m);
    StereoModel truth;
    truth.method = vision::ModelMethod::refined;
    truth.image = w.rig.image;
    truth.left = w.rig.left;
    truth.right = w.rig.right;
    o.oracle.push_back(vision::evaluate(truth, val).mae_ed_m);
    std::printf(", surveyed %.3f mm\n", o.surveyed.back() * 1000.0);
    o.mae.push_back(row);
    o.areas.push_back(a.name);
  }
  return o;
}

double best_of(const std::vector<double>& row) {
  double b = std::numeric_limits<double>::infinity();
  for (double x : row) {
    if (x == x) b = std::min(b, x);
  }
  return b;
}

// On the default world (linear sag in retraction) the evidence keeps the
// refined model with its arm term.
TEST(ModelChoice, TheDefaultWorldGetsTheRefinedModelWithItsArmTerm) {
  const Outcome o = run({ArmErrorShape::sag_retraction, 0.010});
  EXPECT_EQ(o.choice.chosen, CandidateKind::refined_arm) << o.choice.why;
}

// With 8 surveyed poses x 4 LEDs, for every shape: within 1.10 times the
// oracle in every area, and never more than 2 % worse than the refined model
// without an arm term.
class EveryShapeSurveyed : public ::testing::TestWithParam<Case> {};

TEST_P(EveryShapeSurveyed, TheSurveyedModelIsNearTheOracleAndNeverWorseThanNoArmTerm) {
  const Outcome o = run(GetParam());
  for (std::size_t a = 0; a < o.areas.size(); ++a) {
    EXPECT_LE(o.surveyed[a], 1.10 * o.oracle[a]) << o.areas[a];
    EXPECT_LE(o.surveyed[a], 1.02 * o.mae[a][static_cast<std::size_t>(CandidateKind::refined)]) << o.areas[a];
  }
}

INSTANTIATE_TEST_SUITE_P(ArmErrors, EveryShapeSurveyed,
                         ::testing::Values(Case{ArmErrorShape::sag_retraction, 0.0},
                                           Case{ArmErrorShape::sag_retraction, 0.010},
                                           Case{ArmErrorShape::reach, 0.010}, Case{ArmErrorShape::quadratic_d2, 0.025},
                                           Case{ArmErrorShape::twist_theta3, 0.010},
                                           Case{ArmErrorShape::backlash_d2, 0.005}),
                         [](const auto& info) {
                           return std::string(info.param.size_m == 0.0 ? "none" : sim::to_string(info.param.shape));
                         });

// A drop that grows towards extension ("reach"): the sweep measures a stable
// term of the wrong sign for a sag (zero at full extension), which put the
// offset between the two zeros into the cameras' height (1.6 times the best
// candidate); it is set aside for its sign.
TEST(ModelChoice, AnArmTermRisingTowardsRetractionIsSetAside) {
  const Outcome o = run({ArmErrorShape::reach, 0.010});
  const auto& ev = o.choice.candidates[static_cast<std::size_t>(CandidateKind::refined_arm)];
  EXPECT_LT(ev.arm_per_m, 0.0);
  EXPECT_FALSE(ev.solved);
  EXPECT_NE(ev.reason.find("rises towards retraction"), std::string::npos) << ev.reason;
  EXPECT_EQ(o.choice.chosen, CandidateKind::refined) << o.choice.why;
}

// What the sweep cannot decide (docs/accuracy/arm_error.md): the sweep's d2
// rows are reached in one direction, so a backlash in d2 is one shift of all
// its LEDs, which every candidate takes up alike. Its side leaves the
// held-out evidence as it was, and decides which candidate is nearest the
// truth. Seed 43 is the one farthest over 1.03 of 50 (1.057). If an evidence
// ever tells the two sides apart, this test says the documented limit is gone.
TEST(ModelChoice, TheBacklashSideLeavesTheEvidenceAndDecidesTheBest) {
  const Outcome plus = run({ArmErrorShape::backlash_d2, 0.005, 43});
  const Outcome minus = run({ArmErrorShape::backlash_d2, -0.005, 43});
  const auto dlt = static_cast<std::size_t>(CandidateKind::dlt);
  const auto sdlt = static_cast<std::size_t>(CandidateKind::sdlt);
  const auto refined = static_cast<std::size_t>(CandidateKind::refined);
  EXPECT_NEAR(plus.choice.paired_m[dlt][refined], minus.choice.paired_m[dlt][refined], 1e-6);
  EXPECT_NEAR(plus.choice.paired_m[sdlt][refined], minus.choice.paired_m[sdlt][refined], 1e-6);
  EXPECT_GT(plus.choice.paired_m[dlt][refined], 0.0);  // the refined model lowest on the held-out blocks
  EXPECT_EQ(plus.choice.chosen, minus.choice.chosen);
  for (std::size_t a = 0; a < plus.areas.size(); ++a) {
    EXPECT_LT(plus.mae[a][dlt], plus.mae[a][refined]) << plus.areas[a];
    EXPECT_LT(minus.mae[a][refined], minus.mae[a][dlt]) << minus.areas[a];
  }
}

// Without a survey: the chosen model within 3 % of the best candidate on the
// true positions in every validation area, and never more than 2 % worse
// than the refined model without an arm term (docs/accuracy/arm_error.md).
// Seeds 2 and 18 of the twist kept the arm term at 1.9x the best candidate
// while the held-out test was scored over 6 blocks (the SDLT's 5 % advantage
// at 2.4-2.6 of its standard errors); over 10 blocks they choose the SDLT.
class EveryShape : public ::testing::TestWithParam<Case> {};

TEST_P(EveryShape, TheChosenModelIsWithinThreePercentOfTheBestCandidate) {
  const Outcome o = run(GetParam());
  const auto chosen = static_cast<std::size_t>(o.choice.chosen);
  const auto no_term = static_cast<std::size_t>(CandidateKind::refined);
  for (std::size_t a = 0; a < o.areas.size(); ++a) {
    EXPECT_LE(o.mae[a][chosen], 1.03 * best_of(o.mae[a])) << o.areas[a] << ": " << o.choice.why;
    EXPECT_LE(o.mae[a][chosen], 1.02 * o.mae[a][no_term]) << o.areas[a] << ": " << o.choice.why;
  }
}

INSTANTIATE_TEST_SUITE_P(ArmErrors, EveryShape,
                         ::testing::Values(Case{ArmErrorShape::sag_retraction, 0.010},
                                           Case{ArmErrorShape::reach, 0.010}, Case{ArmErrorShape::quadratic_d2, 0.025},
                                           Case{ArmErrorShape::twist_theta3, 0.010},
                                           Case{ArmErrorShape::twist_theta3, 0.010, 2},
                                           Case{ArmErrorShape::twist_theta3, 0.010, 18},
                                           Case{ArmErrorShape::backlash_d2, 0.005}),
                         [](const auto& info) {
                           return std::string(sim::to_string(info.param.shape)) +
                                  (info.param.seed != 0 ? "_seed" + std::to_string(info.param.seed) : "");
                         });

}  // namespace
}  // namespace tdh::calib
