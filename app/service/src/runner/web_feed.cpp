#include "web_feed.hpp"

#include "tdh/drivers/clock.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/service/calibration_solver.hpp"
#include "tdh/vision/calibration_session.hpp"
#include "tdh/vision/triangulation.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>

namespace tdh::service {

namespace names = plc::names;

namespace {

web::CalibrationFigures figures_of(const vision::ModelFigures& f) {
  web::CalibrationFigures w;
  w.valid = f.holdout_samples > 0;
  w.holdout_points = static_cast<int>(f.holdout_samples);
  w.mae_m = f.mae_ed_m;
  w.max_m = f.max_ed_m;
  w.rms_m = rms_ed_m(f);
  return w;
}

// A reason as a directory name: lower case, words joined by '_', at most 48 characters.
std::string slug(const std::string& text) {
  std::string out;
  for (unsigned char c : text) {
    if (std::isalnum(c)) out += static_cast<char>(std::tolower(c));
    else if (!out.empty() && out.back() != '_') out += '_';
    if (out.size() >= 48) break;
  }
  while (!out.empty() && out.back() == '_') out.pop_back();
  return out.empty() ? "no_pipe" : out;
}

}  // namespace

FrameFindings findings_of(const FrameTask& task, const FrameInput& f) {
  FrameFindings i;
  i.joints_ok = task.joints_ok;
  i.joints = task.joints;
  i.plane_height_m = task.plane_height_m;
  if (f.leds) {
    i.calibration = true;
    i.leds_ok = f.leds->ok;
    i.why = f.leds->why;
    i.leds_left_px = f.leds->left_px;
    i.leds_right_px = f.leds->right_px;
    i.leds_expected = task.expected_leds;
  } else if (f.pipe) {
    i.located = true;
    i.found = f.pipe->found;
    i.why = f.pipe->why;
    i.weak = f.pipe->weak;
    i.grab_m = f.pipe->grab_point_m;
    i.axis_dir = f.pipe->axis_dir;
    i.quality = f.pipe->quality;
    i.epipolar_px = f.pipe->epipolar_residual_px;
    i.edges_left = f.pipe->edges_left;
    i.edges_right = f.pipe->edges_right;
    i.stands_m = f.pipe->stands_m;
  }
  // In pipe mode the gripper marker is the one point the box finds in both
  // images by itself: its distance to its epipolar line is the frame's
  // epipolar residual (thesis 4.2.2) for the page and its trend.
  if (f.marker && f.marker->ok()) {
    i.marker_ok = true;
    i.marker_left_px = f.marker->left.found_px;
    i.marker_right_px = f.marker->right.found_px;
    if (!std::isfinite(i.epipolar_px)) i.epipolar_px = f.marker->epipolar_px;
  }
  return i;
}

WebFeed::WebFeed(const web::WebConfig& cfg, const plc::RegisterImage& image,
                 std::shared_ptr<const plc::RegisterMap> map)
    : cfg_(cfg), map_(std::move(map)) {
  if (cfg_.image_log.enabled) {
    // Like the page, the image log is for people, not for the PLC: a
    // directory that cannot be made costs the log, not the loop.
    try {
      image_log_ = std::make_unique<web::ImageLog>(cfg_.image_log);
    } catch (const std::exception& e) {
      spdlog::error("{}; running without the image log", e.what());
    }
  }
  if (cfg_.server.enabled) {
    web_ = std::make_unique<web::WebService>(cfg_, image);
    web_->set_image_log(image_log_.get());
  }
}

WebFeed::~WebFeed() { stop(); }

void WebFeed::start() {
  if (!web_) return;
  // The web page is the operator's view, not part of the control loop:
  // when it cannot start, the box serves the PLC without it.
  try {
    web_->start();
    spdlog::info("web: serving the operator page on http://{}:{}/", cfg_.server.bind, web_->port());
  } catch (const std::exception& e) {
    spdlog::error("{}; running without the web page", e.what());
    web_.reset();
  }
}

void WebFeed::stop() {
  if (web_) web_->stop();
  if (image_log_) image_log_->flush();
}

void WebFeed::after_pass(const CycleOutput& out, const Cycle& cycle, const StereoFrame* frame,
                         const FrameFindings* findings, double ready_to_snapshot_s, double capture_to_snapshot_s) {
  if (first_pass_ || out.activated) {
    model_shared_ = cycle.model() ? std::make_shared<const vision::StereoModel>(*cycle.model()) : nullptr;
    if (model_shared_) fundamental_ = vision::fundamental_matrix(*model_shared_);
    first_pass_ = false;
  }
  // A calibration frame's epipolar residual: the mean distance of its LED
  // pairs to their epipolar lines under the active model (as the loop's
  // epipolar monitor measures it), for the page's trend.
  FrameFindings led_findings;
  if (frame && findings && findings->calibration && findings->leds_ok && model_shared_ &&
      !findings->leds_left_px.empty() && !std::isfinite(findings->epipolar_px)) {
    led_findings = *findings;
    double sum = 0.0;
    for (std::size_t k = 0; k < led_findings.leds_left_px.size(); ++k) {
      const vision::Vec2 l = vision::undistort_observed(*model_shared_, vision::CameraSide::left, led_findings.leds_left_px[k]);
      const vision::Vec2 r =
          vision::undistort_observed(*model_shared_, vision::CameraSide::right, led_findings.leds_right_px[k]);
      const Eigen::Vector3d ln = fundamental_ * l.homogeneous();
      sum += std::abs(ln.dot(r.homogeneous())) / ln.head<2>().norm();
    }
    led_findings.epipolar_px = sum / static_cast<double>(led_findings.leds_left_px.size());
    findings = &led_findings;
  }
  if (frame && findings) {
    ++counters_.frames;
    if (findings->calibration) {
      ++counters_.calibration_frames;
      if (!findings->leds_ok) ++counters_.calibration_frames_rejected;
    } else if (findings->located) {
      if (std::isfinite(findings->epipolar_px)) {
        counters_.epipolar_sum_px += findings->epipolar_px;
        ++counters_.epipolar_n;
      }
      if (!findings->found) {
        ++counters_.no_pipe;
        if (findings->weak) ++counters_.low_confidence;
      } else {
        counters_.confidence_sum += findings->quality;
        ++counters_.confidence_n;
      }
    }
    if (out.status.results_valid && out.frame) ++counters_.results;
    if (findings->located) remember_stands(findings->stands_m, out.now_s);
    counters_.ready_to_snapshot.add(ready_to_snapshot_s);
    counters_.capture_to_snapshot.add(capture_to_snapshot_s);
  }
  const int fault = static_cast<int>(out.fault);
  if (fault != last_fault_) {
    if (fault != 0) on_fault_entry(fault);
    last_fault_ = fault;
    if (static_cast<std::size_t>(fault) < counters_.fault_entries.size()) ++counters_.fault_entries[fault];
  }
  const double t = out.now_s;
  if (web_) {
    auto s = std::make_shared<web::WebSnapshot>();
    s->seq = ++seq_;
    s->time_s = t;
    s->fault_code = fault;
    s->counters = counters_;
    s->frame = web_frame_;
    s->model = model_shared_;
    const vision::CalibrationSession& session = cycle.session();
    s->calibration_state = vision::to_string(session.state());
    s->calibration_percent = session.progress().percent;
    s->calibration_frames = session.progress().frames;
    if (const auto& outcome = session.outcome()) {
      s->last_calibration_message = outcome->message;
      if (const auto f = outcome->headline()) s->last_calibration = figures_of(*f);
      // A new outcome (the session left solving): its error map, copied once.
      if (session.state() != last_calib_state_ || !error_map_) {
        auto m = std::make_shared<web::CalibrationErrorMap>();
        m->id = (error_map_ ? error_map_->id : 0) + 1;
        m->method = outcome->model ? vision::to_string(outcome->model->method) : "";
        m->accepted_model = outcome->ok();
        m->points = outcome->holdout_errors;
        error_map_ = std::move(m);
      }
    }
    last_calib_state_ = session.state();
    s->error_map = error_map_;
    s->stands = stands_shared_;
    if (cycle.model()) s->active_model = figures_of(cycle.model()->figures);
    s->epipolar_median_px = cycle.epipolar().frames > 0 ? cycle.epipolar().median_px : NAN;  // none yet: unknown, not 0
    s->model_degraded = cycle.epipolar().degraded;
    last_snap_ = s;
    web_->publish(std::move(s));
  }
  if (frame && findings) {
    hand_frame(*frame, *findings, drivers::monotonic_s());
    if (image_log_) log_images(*frame, *findings, drivers::monotonic_s());
  }
}

// The stands racked beside the workspace as the detector sees them: the box
// has no other knowledge of where pipes were set down (the PLC contract
// carries no rack state), and the cameras turn with the torso, so the
// fingers come into view as the robot racks. A place counts once seen in
// three frames; one not seen for 10 minutes is forgotten (a stand taken away,
// or a phantom pairing of two stands).
void WebFeed::remember_stands(const std::vector<vision::Vec3>& seen, double t) {
  constexpr double kMergeM = 0.05, kForgetS = 600.0, kPublishS = 1.0;
  constexpr long kMinSightings = 3;
  constexpr std::size_t kMaxPlaces = 64;
  for (const vision::Vec3& p : seen) {
    const vision::Vec2 xy = p.head<2>();
    auto it = std::find_if(stands_seen_.begin(), stands_seen_.end(),
                           [&](const web::StandSeen& s) { return (s.xy_m - xy).norm() < kMergeM; });
    if (it == stands_seen_.end()) {
      if (stands_seen_.size() < kMaxPlaces) stands_seen_.push_back({xy, 1, t});
      continue;
    }
    const double n = static_cast<double>(std::min<long>(it->sightings, 50));  // follows a stand that moves a little
    it->xy_m = (it->xy_m * n + xy) / (n + 1.0);
    ++it->sightings;
    it->last_s = t;
  }
  if (t - stands_published_s_ < kPublishS) return;
  stands_published_s_ = t;
  std::erase_if(stands_seen_, [&](const web::StandSeen& s) { return t - s.last_s > kForgetS; });
  auto out = std::make_shared<std::vector<web::StandSeen>>();
  for (const auto& s : stands_seen_)
    if (s.sightings >= kMinSightings) out->push_back(s);
  stands_shared_ = std::move(out);
}

// The page's copy of a frame pair with what the loop found in it, at most
// frame_rate_hz and only while a page watches; republished at once with the
// last snapshot (the copy, ~0.1 ms at 640x480, comes after the frame's
// registers are written). Both images go into one buffer, left above right,
// taken from the pool when one is free there (the pool's lock is only tried:
// the loop never waits for a web thread).
void WebFeed::hand_frame(const StereoFrame& f, const FrameFindings& i, double t) {
  if (!web_ || !last_snap_ || !web_->wants_frame(t)) return;
  web_->frame_taken(t);
  std::weak_ptr<BufferPool> pool = buffers_;
  auto wf = std::shared_ptr<web::WebFrame>(new web::WebFrame, [pool](web::WebFrame* p) {
    if (auto b = pool.lock(); b && !p->pair.empty()) {
      cv::Mat buf = std::move(p->pair);
      p->left.release();
      p->right.release();
      // Only a buffer nothing else still views (a Mat header copied out of the frame).
      std::lock_guard lock(b->mutex);
      if (buf.u && buf.u->refcount == 1 && b->free.size() < 8) b->free.push_back(std::move(buf));
    }
    delete p;
  });
  wf->id = f.id;
  wf->capture_time_s = f.capture_time_s;
  if (!f.left.empty() && !f.right.empty() && f.left.cols == f.right.cols && f.left.type() == f.right.type()) {
    const int rows = f.left.rows + f.right.rows;
    cv::Mat buf;
    if (std::unique_lock lock(buffers_->mutex, std::try_to_lock); lock) {
      auto& free = buffers_->free;
      const auto it = std::find_if(free.begin(), free.end(), [&](const cv::Mat& m) {
        return m.rows == rows && m.cols == f.left.cols && m.type() == f.left.type();
      });
      if (it != free.end()) {
        buf = std::move(*it);
        free.erase(it);
      } else {
        free.clear();  // another size: the camera changed
      }
    }
    if (buf.empty()) buf.create(rows, f.left.cols, f.left.type());
    wf->left = buf.rowRange(0, f.left.rows);
    wf->right = buf.rowRange(f.left.rows, rows);
    f.left.copyTo(wf->left);
    f.right.copyTo(wf->right);
    wf->pair = std::move(buf);
  } else {
    wf->left = f.left.clone();
    wf->right = f.right.clone();
  }
  wf->joints_ok = i.joints_ok;
  wf->theta1_rad = i.joints_ok ? i.joints.theta1_rad : 0.0;
  wf->calibrating = i.calibration;
  wf->leds_left_px = i.leds_left_px;
  wf->leds_right_px = i.leds_right_px;
  wf->leds_expected = i.leds_expected;
  wf->pipe_found = i.found;
  wf->why = i.why;
  wf->grab_m = i.grab_m;
  wf->axis_dir = i.axis_dir;
  wf->quality = i.quality;
  wf->epipolar_px = i.epipolar_px;
  wf->edges_left = i.edges_left;
  wf->edges_right = i.edges_right;
  wf->stands_m = i.stands_m;
  wf->marker_ok = i.marker_ok;
  wf->marker_left_px = i.marker_left_px;
  wf->marker_right_px = i.marker_right_px;
  web_frame_ = wf;
  auto s = std::make_shared<web::WebSnapshot>(*last_snap_);
  s->frame = web_frame_;
  last_snap_ = s;
  web_->publish(std::move(s));
}

std::string WebFeed::fault_name(int code) const {
  const plc::Entry* e = map_->find(names::fault_code);
  const plc::EnumValue* v = e ? e->enum_by_value(static_cast<std::uint16_t>(code)) : nullptr;
  std::string n = v ? v->name : std::to_string(code);
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return n;
}

std::string WebFeed::result_json(const std::string& reason, const FrameFindings& i, std::uint64_t frame_id,
                                 double capture_s) const {
  nlohmann::json j;
  j["reason"] = reason;
  j["frame"] = frame_id;
  j["capture_time_s"] = capture_s;
  j["mode"] = i.calibration ? "calibration" : "pipe";
  j["fault"] = fault_name(last_fault_);
  j["plane_height_m"] = i.plane_height_m;
  if (!i.calibration) j["pipe_diameter_m"] = i.pipe_diameter_m;
  if (i.joints_ok)
    j["joints"] = {{"theta1_rad", i.joints.theta1_rad}, {"d2_m", i.joints.d2_m}, {"theta3_rad", i.joints.theta3_rad}};
  else
    j["joints"] = nullptr;
  if (i.calibration) {
    j["leds_ok"] = i.leds_ok;
    j["why"] = i.why;
  } else if (i.located) {
    j["pipe_found"] = i.found;
    j["why"] = i.why;
    j["confidence"] = i.quality;
    if (i.found) {
      j["grab_point_m"] = {i.grab_m.x(), i.grab_m.y(), i.grab_m.z()};
      j["axis_direction"] = {i.axis_dir.x(), i.axis_dir.y(), i.axis_dir.z()};
    }
  }
  if (i.joints_ok && !i.calibration)
    j["reproduce"] = fmt::format("tdh-vision locate --model model.yaml --left left.png --right right.png "
                                 "--theta1 {:.17g} --plane-height {:.17g}{} --json",
                                 i.joints.theta1_rad, i.plane_height_m,
                                 i.pipe_diameter_m > 0.0 ? fmt::format(" --pipe-diameter {}", i.pipe_diameter_m)
                                                         : std::string());
  return j.dump(2);
}

void WebFeed::offer_images(const std::string& reason, const StereoFrame& f, const FrameFindings& i) {
  web::ImageRecord r;
  r.reason = reason;
  r.frame_id = f.id;
  r.capture_time_s = f.capture_time_s;
  r.left = f.left.clone();
  r.right = f.right.clone();
  r.result_json = result_json(reason, i, f.id, f.capture_time_s);
  r.model = model_shared_;
  image_log_->offer(std::move(r));
}

// The frames worth a look later, each reason at most once per
// min_interval_s; frames around a fault always.
void WebFeed::log_images(const StereoFrame& f, const FrameFindings& i, double t) {
  const auto& c = image_log_->config();
  std::string reason;
  if (fault_frames_left_ > 0) {
    --fault_frames_left_;
    reason = "fault_" + fault_name(fault_logged_);
  } else if (i.calibration && !i.leds_ok) {
    reason = "leds_rejected";
  } else if (i.located && !i.found) {
    reason = slug(i.why.substr(0, i.why.find(':')));
  } else if (i.located && i.found && i.quality < c.low_confidence) {
    reason = "low_confidence";
  }
  if (!reason.empty() && (reason.rfind("fault_", 0) == 0 || image_log_->due(reason, t))) offer_images(reason, f, i);
  // The one before the next fault.
  preroll_.left = f.left.clone();
  preroll_.right = f.right.clone();
  preroll_.id = f.id;
  preroll_.capture_time_s = f.capture_time_s;
  preroll_info_ = i;
}

void WebFeed::on_fault_entry(int code) {
  if (!image_log_) return;
  fault_logged_ = code;
  fault_frames_left_ = 1 + image_log_->config().fault_frames_after;
  if (!preroll_.left.empty()) offer_images("fault_" + fault_name(code) + "_before", preroll_, preroll_info_);
}

}  // namespace tdh::service
