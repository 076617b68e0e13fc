#include "tdh/vision/model_choice.hpp"

#include "tdh/vision/evaluation.hpp"
#include "tdh/vision/select.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <tuple>
#include <vector>

namespace tdh::vision {

const char* to_string(CandidateKind k) {
  switch (k) {
    case CandidateKind::dlt: return "dlt";
    case CandidateKind::sdlt: return "sdlt";
    case CandidateKind::refined: return "refined";
    case CandidateKind::refined_arm: return "refined_arm";
  }
  return "unknown";
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool all_have_d2(std::span<const CalibrationSample> s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](const auto& x) { return std::isfinite(x.d2_m); });
}

// One candidate fitted to a sample set; nullopt (with the reason) when it
// cannot be solved from them.
struct Fitted {
  StereoModel model;
  double arm_sigma_per_m = 0.0;
  double arm_correlation = 0.0;
};

std::optional<Fitted> fit(CandidateKind k, std::span<const CalibrationSample> s, ImageSize image,
                          const ChoiceOptions& opt, std::string* reason) {
  if (k == CandidateKind::dlt || k == CandidateKind::sdlt) {
    const CalibrationResult r = k == CandidateKind::dlt ? calibrate_dlt(s, image) : calibrate_sdlt(s, image);
    if (!r.ok()) {
      *reason = r.reason;
      return std::nullopt;
    }
    Fitted f;
    f.model = r.model;
    return f;
  }
  RefineOptions ro = opt.refine;
  ro.estimate_arm_sag = k == CandidateKind::refined_arm;
  const RefineResult r = refine_stereo(s, image, ro);
  if (!r.ok()) {
    *reason = r.reason;
    return std::nullopt;
  }
  if (k == CandidateKind::refined_arm && !r.model.arm_sag) {
    *reason = r.arm_sag_note.empty() ? "the arm term was not estimated" : r.arm_sag_note;
    return std::nullopt;
  }
  Fitted f;
  f.model = r.model;
  f.arm_sigma_per_m = r.arm_sag_sigma_per_m;
  f.arm_correlation = r.arm_sag_correlation;
  return f;
}

// Points whose error is beyond the median plus 6 robust sigmas are failed
// measurements (a wrong LED detection), not the model's error: the same
// rule as the service's accuracy test.
double outlier_limit(const std::vector<double>& ed) {
  std::vector<double> v;
  for (double x : ed) {
    if (std::isfinite(x)) v.push_back(x);
  }
  if (v.size() < 20) return std::numeric_limits<double>::infinity();
  const double med = median_of(v);
  for (double& x : v) x = std::abs(x - med);
  return med + 6.0 * 1.4826 * median_of(v);
}

std::string mm(double m) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f mm", m * 1000.0);
  return b;
}

}  // namespace

ModelChoice choose_model(std::span<const CalibrationSample> samples, ImageSize image, const ChoiceOptions& opt) {
  ModelChoice out;
  const std::size_t n = samples.size();
  std::vector<CandidateKind> kinds{CandidateKind::dlt, CandidateKind::sdlt, CandidateKind::refined};
  const bool arm = opt.try_arm_term && opt.refine.estimate_arm_sag && all_have_d2(samples);
  out.candidates.resize(kCandidateKinds);
  out.models.resize(kCandidateKinds);
  for (int k = 0; k < kCandidateKinds; ++k) out.candidates[static_cast<std::size_t>(k)].kind = static_cast<CandidateKind>(k);
  if (arm) {
    kinds.push_back(CandidateKind::refined_arm);
  } else {
    out.candidates[static_cast<std::size_t>(CandidateKind::refined_arm)].reason =
        opt.try_arm_term && opt.refine.estimate_arm_sag ? "not tried: some samples carry no d2" : "not tried";
  }

  // Every candidate on every sample.
  for (CandidateKind k : kinds) {
    auto& ev = out.candidates[static_cast<std::size_t>(k)];
    std::string why;
    auto f = fit(k, samples, image, opt, &why);
    if (!f) {
      ev.reason = why;
      continue;
    }
    if (k == CandidateKind::dlt || k == CandidateKind::sdlt) {
      // The fit's own figures, as a linear model solved by name records them
      // (the refinement records its own).
      f->model.figures.samples = static_cast<long>(samples.size());
      f->model.figures.inliers = f->model.figures.samples;
      f->model.figures.rms_reproj_px = evaluate(f->model, samples).rms_reproj_px;
    }
    out.models[static_cast<std::size_t>(k)] = f->model;
    if (k == CandidateKind::refined_arm) {
      ev.arm_per_m = f->model.arm_sag->drop_per_m;
      ev.arm_sigma_per_m = f->arm_sigma_per_m;
      ev.arm_correlation = f->arm_correlation;
      if (f->arm_correlation > opt.arm_max_correlation) {
        char b[160];
        std::snprintf(b, sizeof b, "set aside: the arm term's correlation with the cameras' pose is %.4f (limit %.4f)",
                      f->arm_correlation, opt.arm_max_correlation);
        ev.reason = b;
        continue;
      }
    }
    ev.solved = true;
  }

  // The block-wise held-out test: per point the Euclidean error of the
  // candidate fitted without the point's block.
  const int blocks = std::clamp(opt.blocks, 2, std::max(2, static_cast<int>(n / 50)));
  std::vector<std::vector<double>> ed(kCandidateKinds, std::vector<double>(n, kNaN));
  std::vector<double> fold_arm;
  for (int b = 0; b < blocks; ++b) {
    const std::size_t lo = n * static_cast<std::size_t>(b) / static_cast<std::size_t>(blocks);
    const std::size_t hi = n * static_cast<std::size_t>(b + 1) / static_cast<std::size_t>(blocks);
    std::vector<CalibrationSample> train;
    train.reserve(n - (hi - lo));
    train.insert(train.end(), samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(lo));
    train.insert(train.end(), samples.begin() + static_cast<std::ptrdiff_t>(hi), samples.end());
    const std::span<const CalibrationSample> test = samples.subspan(lo, hi - lo);
    for (CandidateKind k : kinds) {
      auto& ev = out.candidates[static_cast<std::size_t>(k)];
      if (!ev.solved) continue;
      std::string why;
      auto f = fit(k, train, image, opt, &why);
      if (!f) continue;  // that block's points stay NaN for this candidate
      if (k == CandidateKind::refined_arm) fold_arm.push_back(f->model.arm_sag->drop_per_m);
      const auto errors = triangulate_samples(f->model, test);
      for (std::size_t i = 0; i < errors.size(); ++i) {
        if (errors[i].ok()) ed[static_cast<std::size_t>(k)][lo + i] = errors[i].ed_m;
      }
    }
  }
  // The arm term's stability over the block fits (jackknife).
  {
    auto& ev = out.candidates[static_cast<std::size_t>(CandidateKind::refined_arm)];
    if (ev.solved && fold_arm.size() >= 2) {
      double mean = 0.0;
      for (double x : fold_arm) mean += x;
      mean /= static_cast<double>(fold_arm.size());
      double ss = 0.0;
      for (double x : fold_arm) ss += (x - mean) * (x - mean);
      const double kf = static_cast<double>(fold_arm.size());
      ev.arm_jackknife_per_m = std::sqrt((kf - 1.0) / kf * ss);
      char b[200];
      if (ev.arm_jackknife_per_m > opt.arm_max_instability * std::max(ev.arm_sigma_per_m, 1e-9)) {
        std::snprintf(b, sizeof b,
                      "set aside: the arm term (%.2f mm/m) moves by %.2f mm/m with the block left out, %.0f times "
                      "its standard error: the arm's error has another shape",
                      ev.arm_per_m * 1000.0, ev.arm_jackknife_per_m * 1000.0,
                      ev.arm_jackknife_per_m / std::max(ev.arm_sigma_per_m, 1e-9));
        ev.solved = false;
        ev.reason = b;
      } else if (std::abs(ev.arm_per_m) < opt.arm_min_significance * ev.arm_jackknife_per_m) {
        std::snprintf(b, sizeof b, "set aside: the arm term (%.2f mm/m, +-%.2f) is not measured by the sweep",
                      ev.arm_per_m * 1000.0, ev.arm_jackknife_per_m * 1000.0);
        ev.solved = false;
        ev.reason = b;
      } else if (ev.arm_per_m < 0.0 && opt.arm_sag_only) {
        // The term is a sag: zero at full extension, largest fully retracted
        // (thesis 6.1.5). A measured rise towards retraction says the arm's
        // error grows the other way; its zero is then not at full extension,
        // and that offset, which no sweep can measure (it is the cameras'
        // height), would go into the cameras' pose.
        std::snprintf(b, sizeof b,
                      "set aside: the arm term (%.2f mm/m, +-%.2f) rises towards retraction, the opposite of the sag "
                      "it models (zero at full extension): the arm's error has another shape",
                      ev.arm_per_m * 1000.0, ev.arm_jackknife_per_m * 1000.0);
        ev.solved = false;
        ev.reason = b;
      }
    }
  }
  // The points every solved candidate scored, without the failed measurements.
  std::vector<char> keep(n, 1);
  for (CandidateKind k : kinds) {
    if (!out.candidates[static_cast<std::size_t>(k)].solved) continue;
    const auto& e = ed[static_cast<std::size_t>(k)];
    const double lim = outlier_limit(e);
    for (std::size_t i = 0; i < n; ++i) {
      if (!(e[i] <= lim)) keep[i] = 0;
    }
  }
  long kept = 0;
  for (char c : keep) kept += c;
  for (CandidateKind k : kinds) {
    auto& ev = out.candidates[static_cast<std::size_t>(k)];
    if (!ev.solved || kept < 2) continue;
    const auto& e = ed[static_cast<std::size_t>(k)];
    double sum = 0.0, sum2 = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!keep[i]) continue;
      sum += e[i];
      sum2 += e[i] * e[i];
    }
    const double m = sum / static_cast<double>(kept);
    ev.cv_points = kept;
    ev.cv_mae_ed_m = m;
    ev.cv_se_m = std::sqrt(std::max(sum2 / static_cast<double>(kept) - m * m, 0.0) / static_cast<double>(kept - 1));
  }
  auto paired = [&](CandidateKind a, CandidateKind b) {
    const auto& ea = ed[static_cast<std::size_t>(a)];
    const auto& eb = ed[static_cast<std::size_t>(b)];
    double sum = 0.0, sum2 = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!keep[i]) continue;
      const double d = ea[i] - eb[i];
      sum += d;
      sum2 += d * d;
    }
    const double m = sum / static_cast<double>(std::max(kept, 1L));
    double se = std::sqrt(std::max(sum2 / static_cast<double>(std::max(kept, 1L)) - m * m, 0.0) /
                          static_cast<double>(std::max(kept - 1, 1L)));
    // The points of one block share its fit, so they are not independent:
    // the spread of the block means bounds the standard error from below.
    std::vector<double> bm;
    for (int b = 0; b < blocks; ++b) {
      const std::size_t lo = n * static_cast<std::size_t>(b) / static_cast<std::size_t>(blocks);
      const std::size_t hi = n * static_cast<std::size_t>(b + 1) / static_cast<std::size_t>(blocks);
      double s = 0.0;
      long c = 0;
      for (std::size_t i = lo; i < hi; ++i) {
        if (!keep[i]) continue;
        s += ea[i] - eb[i];
        ++c;
      }
      if (c > 0) bm.push_back(s / static_cast<double>(c));
    }
    if (bm.size() >= 2) {
      double mb = 0.0, vb = 0.0;
      for (double x : bm) mb += x;
      mb /= static_cast<double>(bm.size());
      for (double x : bm) vb += (x - mb) * (x - mb);
      vb /= static_cast<double>(bm.size() - 1);
      se = std::max(se, std::sqrt(vb / static_cast<double>(bm.size())));
    }
    return std::pair{m, se};
  };

  out.paired_m.assign(kCandidateKinds, std::vector<double>(kCandidateKinds, kNaN));
  out.paired_se_m = out.paired_m;
  for (CandidateKind a : kinds) {
    for (CandidateKind b : kinds) {
      const auto& ea = out.candidates[static_cast<std::size_t>(a)];
      const auto& eb = out.candidates[static_cast<std::size_t>(b)];
      if (!ea.solved || !eb.solved || !std::isfinite(ea.cv_mae_ed_m) || !std::isfinite(eb.cv_mae_ed_m)) continue;
      std::tie(out.paired_m[static_cast<std::size_t>(a)][static_cast<std::size_t>(b)],
               out.paired_se_m[static_cast<std::size_t>(a)][static_cast<std::size_t>(b)]) = paired(a, b);
    }
  }

  // The choice: the physical model first (with the arm term when it is
  // measured), a candidate further down displacing the current choice only
  // when it is clearly better on the held-out blocks.
  const std::vector<CandidateKind> preference{CandidateKind::refined_arm, CandidateKind::refined,
                                              CandidateKind::sdlt, CandidateKind::dlt};
  std::optional<CandidateKind> best;
  for (CandidateKind k : preference) {
    const auto& ev = out.candidates[static_cast<std::size_t>(k)];
    if (!ev.solved || !std::isfinite(ev.cv_mae_ed_m)) continue;
    if (!best) {
      best = k;
      continue;
    }
    const auto ki = static_cast<std::size_t>(k), bi = static_cast<std::size_t>(*best);
    const double d = out.paired_m[ki][bi], se = out.paired_se_m[ki][bi];
    const double ref = out.candidates[static_cast<std::size_t>(*best)].cv_mae_ed_m;
    if (-d > opt.min_sigmas * se && -d > opt.min_fraction * ref) best = k;
  }
  if (!best) {
    // Nothing passed the held-out test: take any candidate that solved.
    for (CandidateKind k : preference) {
      if (out.candidates[static_cast<std::size_t>(k)].solved) {
        best = k;
        break;
      }
    }
  }
  if (!best) {
    out.ok = false;
    std::string r;
    for (CandidateKind k : kinds) {
      r += std::string(r.empty() ? "" : "; ") + to_string(k) + ": " + out.candidates[static_cast<std::size_t>(k)].reason;
    }
    out.reason = r;
    return out;
  }
  out.ok = true;
  out.chosen = *best;
  out.model = out.models[static_cast<std::size_t>(*best)];

  // Figures relative to the choice.
  std::vector<Vec3> chosen_p;
  {
    const auto e = triangulate_samples(out.model, samples);
    for (const auto& x : e) chosen_p.push_back(x.ok() ? x.estimate_p0 : Vec3::Constant(kNaN));
  }
  for (CandidateKind k : kinds) {
    auto& ev = out.candidates[static_cast<std::size_t>(k)];
    if (!ev.solved) continue;
    if (std::isfinite(ev.cv_mae_ed_m)) {
      ev.cv_diff_m = out.paired_m[static_cast<std::size_t>(k)][static_cast<std::size_t>(*best)];
      ev.cv_diff_se_m = out.paired_se_m[static_cast<std::size_t>(k)][static_cast<std::size_t>(*best)];
    }
    const auto e = triangulate_samples(out.models[static_cast<std::size_t>(k)], samples);
    double sum = 0.0;
    long cnt = 0;
    for (std::size_t i = 0; i < e.size(); ++i) {
      if (!e[i].ok() || !chosen_p[i].allFinite()) continue;
      sum += (e[i].estimate_p0 - chosen_p[i]).norm();
      ++cnt;
    }
    ev.disagreement_m = cnt > 0 ? sum / static_cast<double>(cnt) : 0.0;
  }

  const auto& c = out.candidates[static_cast<std::size_t>(*best)];
  std::string why = std::string(to_string(*best)) + ": held-out error " + mm(c.cv_mae_ed_m) + " over " +
                    std::to_string(blocks) + " blocks of the sweep";
  for (CandidateKind k : preference) {
    if (k == *best) continue;
    const auto& ev = out.candidates[static_cast<std::size_t>(k)];
    if (!ev.solved) {
      if (!ev.reason.empty()) why += "; " + std::string(to_string(k)) + " " + ev.reason;
      continue;
    }
    char b[160];
    std::snprintf(b, sizeof b, "; %s %+.2f mm (+-%.2f)", to_string(k), ev.cv_diff_m * 1000.0, ev.cv_diff_se_m * 1000.0);
    why += b;
  }
  out.why = why;
  return out;
}

}  // namespace tdh::vision
