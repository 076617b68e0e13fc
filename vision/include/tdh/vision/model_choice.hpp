#pragma once
// Which stereo model to propose from one in-situ sweep, by evidence.
//
// The sweep's LED positions come from forward kinematics, so every
// candidate is fitted to, and every held-out test of thesis 6.2.1 is
// scored against, positions that carry the arm's error (thesis 6.1.5). The
// DLT's projective freedom absorbs part of such an error; the physical
// model cannot, and an arm term of the wrong shape makes it worse. Nothing
// in the sweep measures the true positions, so the choice rests on the
// evidence that is least tied to the fit:
//   - held-out frames by contiguous blocks of the sweep (a raster row of d2
//     or most of one), each block scored by the candidates fitted to the others: a
//     neighbouring frame cannot vouch for its neighbour, and an arm term of
//     the wrong shape has to extrapolate into the block it did not see;
//   - the arm term's conditioning: its standard error and its multiple
//     correlation with the cameras' parameters (a term the cameras' pose can
//     mimic is not measured by the images);
//   - the candidates' agreement: how far each triangulates the sweep's own
//     pixels from the others.
// The physical model is preferred when it is not worse on the held-out
// blocks: its parameters mean something (focal lengths, poses, distortion)
// and it extrapolates to the torso angles that the sweep at one theta1 never
// saw; a linear model has to be better by more than the blocks' noise.
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/refine.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

namespace tdh::vision {

enum class CandidateKind : std::uint8_t { dlt = 0, sdlt, refined, refined_arm };
inline constexpr int kCandidateKinds = 4;
const char* to_string(CandidateKind k);

struct CandidateEvidence {
  CandidateKind kind = CandidateKind::dlt;
  bool solved = false;
  std::string reason;  // why it was not solved, or why it was set aside
  // Block-wise held-out test: mean Euclidean 3-D error of the held-out
  // blocks' points against the candidate's own reference positions (FK, or
  // FK with its arm term), and its standard error. NaN when not solved.
  double cv_mae_ed_m = std::numeric_limits<double>::quiet_NaN();
  double cv_se_m = std::numeric_limits<double>::quiet_NaN();
  long cv_points = 0;
  // Paired against the chosen candidate on the same held-out points: mean
  // of (this - chosen) and its standard error.
  double cv_diff_m = 0.0;
  double cv_diff_se_m = 0.0;
  // Mean distance between this candidate's and the chosen candidate's
  // triangulation of the sweep's pixels (the fits on all samples).
  double disagreement_m = 0.0;
  // refined_arm only: the term on all samples, its standard error, its
  // correlation with the cameras, and its spread over the block fits
  // (jackknife standard error): a term of the right shape comes out the same
  // whichever block is left out; one of the wrong shape follows the blocks.
  double arm_per_m = 0.0;
  double arm_sigma_per_m = 0.0;
  double arm_correlation = 0.0;
  double arm_jackknife_per_m = 0.0;
};

struct ChoiceOptions {
  // Contiguous blocks of the sweep order (at most one per 50 samples). The
  // paired comparison's standard error is bounded from below by the spread
  // of the block means, which has blocks - 1 degrees of freedom: with 6 it
  // was loose enough (seeds 2 and 18 of the twist in `tdh-calib study`) to
  // hide a 5 % held-out advantage of the SDLT at 2.4-2.6 of its inflated
  // standard errors, and the arm term was kept at 1.9x the best candidate.
  int blocks = 10;
  RefineOptions refine;     // the refined candidates' options (the arm term's reference d2)
  bool try_arm_term = true; // the refined candidate with the arm term, when the samples carry d2
  // The arm term is set aside when the cameras could mimic it: multiple
  // correlation with the cameras' parameters above this.
  double arm_max_correlation = 0.99999;
  // ... or when its block fits spread more than this many of its standard
  // errors (the shape does not fit the arm), or when it is smaller than this
  // many jackknife standard errors (not measured at all).
  double arm_max_instability = 3.0;
  double arm_min_significance = 3.0;
  // ... or when it is measured with the wrong sign for a sag: the term is
  // zero at full extension (thesis 6.1.5: the error is largest fully
  // retracted), so a negative drop (the arm rising towards retraction) means
  // its error grows towards extension, where the term puts no error at all;
  // the difference is an offset the cameras' height takes up.
  bool arm_sag_only = true;
  // A candidate displaces a preferred one only when its held-out error is
  // lower by more than this many standard errors of the paired difference
  // and by at least this fraction. The standard error is already the larger
  // of the points' and the block means' (the conservative one); at 3 of them
  // an independent rig's backlash (d2 and theta3 lagging their encoders)
  // kept the refined model at 157 % of the oracle against the SDLT's 108 %,
  // whose held-out error was 7.6 % lower at 2.6 standard errors. No shape of
  // the simulator chooses differently at 2 (50 seeds each).
  double min_sigmas = 2.0;
  double min_fraction = 0.03;
};

struct ModelChoice {
  bool ok = false;
  std::string reason;  // when !ok: why no candidate could be solved
  CandidateKind chosen = CandidateKind::refined;
  StereoModel model;   // the chosen candidate fitted to every sample
  std::string why;     // the choice and its evidence in one sentence
  std::vector<CandidateEvidence> candidates;  // every candidate tried, in CandidateKind order
  std::vector<StereoModel> models;            // their fits to every sample (unsolved: default)
  // Paired held-out differences between every two scored candidates, in
  // CandidateKind order: paired_m[a][b] is the mean of (a - b) over the same
  // held-out points, paired_se_m[a][b] its standard error (NaN unless both
  // were scored).
  std::vector<std::vector<double>> paired_m, paired_se_m;
};

// Fits every candidate to `samples` (in sweep order: the blocks are
// contiguous ranges of it), runs the block-wise held-out test, and chooses.
ModelChoice choose_model(std::span<const CalibrationSample> samples, ImageSize image,
                         const ChoiceOptions& opt = {});

}  // namespace tdh::vision
