#include "tdh/service/service.hpp"

#include "tdh/config/samples_csv.hpp"
#include "tdh/config/atomic_file.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/modbus/server.hpp"
#include "tdh/plc/handshake.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/service/calibration_solver.hpp"
#include "tdh/service/model_store.hpp"
#include "tdh/service/sd_notify.hpp"
#include "tdh/service/setpoints.hpp"
#include "tdh/service/state_log.hpp"
#include "tdh/vision/geometry.hpp"
#include "tdh/vision/triangulation.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "tdh/web/snapshot.hpp"
#if defined(TDH_SERVICE_WEB)
#include "tdh/web/web_service.hpp"
#endif

#if __has_include("tdh/drivers/can/can_config.hpp")
#include "tdh/drivers/can/can_bridge.hpp"
#include "tdh/drivers/can/can_config.hpp"
#include "tdh/plc/can_map.hpp"
#define TDH_SERVICE_CAN 1
#endif

#include <chrono>
#include <cmath>
#include <limits>
#include <ctime>
#include <deque>
#include <filesystem>
#include <future>
#include <mutex>
#include <algorithm>
#include <optional>
#include <thread>
#include <vector>

namespace tdh::service {

namespace names = plc::names;
using plc::Command;
using plc::CommandError;
using plc::FaultCode;

namespace {

double now_s() { return static_cast<double>(plc::RegisterImage::now_ns()) * 1e-9; }

std::string resolve(const std::string& base_file, const std::string& p) {
  const std::filesystem::path path(p);
  if (path.is_absolute()) return p;
  return (std::filesystem::path(base_file).parent_path() / path).string();
}

plc::CalibPhase phase_of(vision::CalibrationState s) {
  using S = vision::CalibrationState;
  switch (s) {
    case S::idle: return plc::CalibPhase::idle;
    case S::collecting: return plc::CalibPhase::collecting;
    case S::solving: return plc::CalibPhase::solving;
    case S::completed: return plc::CalibPhase::awaiting_decision;
    case S::failed: return plc::CalibPhase::failed;
    case S::accepted: return plc::CalibPhase::accepted;
    case S::rejected: return plc::CalibPhase::rejected;
    case S::aborted: return plc::CalibPhase::aborted;
  }
  return plc::CalibPhase::idle;
}

// Frame-ready to snapshot-published and capture to snapshot, logged once per
// period as percentiles with the update rate (the demo and the soak script
// read these lines).
struct LoopStats {
  double period_s = 10.0;
  double window_start_s = -1.0;
  std::vector<double> ready_us, capture_ms;
  void add(double ready_to_publish_s, double capture_to_publish_s) {
    ready_us.push_back(ready_to_publish_s * 1e6);
    capture_ms.push_back(capture_to_publish_s * 1e3);
  }
  static double pct(std::vector<double>& v, double p) {
    if (v.empty()) return NAN;
    const auto k = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  }
  void maybe_log(double t) {
    if (window_start_s < 0.0) window_start_s = t;
    if (t - window_start_s < period_s) return;
    const double rate = static_cast<double>(ready_us.size()) / (t - window_start_s);
    if (!ready_us.empty())
      spdlog::info("stats: {:.1f} Hz, frame-ready to snapshot p50 {:.0f} us p99 {:.0f} us, capture to snapshot "
                   "p50 {:.1f} ms p99 {:.1f} ms",
                   rate, pct(ready_us, 0.5), pct(ready_us, 0.99), pct(capture_ms, 0.5), pct(capture_ms, 0.99));
    ready_us.clear();
    capture_ms.clear();
    window_start_s = t;
  }
};

// Everything the loop publishes beyond the handshake's own registers.
struct Published {
  bool camera_left_ok = false, camera_right_ok = false;
  bool have_result = false;  // the last frame gave a grab point
  vision::Vec3 grab_m = vision::Vec3::Zero();
  vision::IkResult ik;  // set-points of the grab point (solve_setpoints)
  vision::Vec3 axis0 = vision::Vec3::UnitZ();
  double quality = 0.0;
  int stereo_points = 0;
  double fit_rms_m = 0.0;
  double capture_time_s = 0.0;
  double processing_s = 0.0;
};

class Service {
 public:
  Service(const RunOptions& opt, const config::YamlReader& root)
      : root_(root),
        cfg_(parse_service_config(root)),
        store_(opt.model_path.empty() ? cfg_.model.path : opt.model_path,
               opt.model_path.empty() ? cfg_.model.backup_path : opt.model_path + ".bak"),
        log_(cfg_.logging.repeat_interval_s),
        filter_(cfg_.filter.grab),
        encoders_(cfg_.filter.encoders),
        encoder_clock_(cfg_.filter.encoder_clock),
        epipolar_(cfg_.health.epipolar) {
    const config::YamlReader contract = root.child("plc_contract");
    map_ = plc::load_register_map(resolve(root.file(), contract.get<std::string>("register_map")));
    image_ = std::make_unique<plc::RegisterImage>(map_);
    if (const plc::Entry* c = map_->find(names::encoder_counter)) {
      // The counter wraps at the width the contract gives it.
      vision::EncoderClockConfig ec = cfg_.filter.encoder_clock;
      ec.counter_bits = (c->type == plc::ValueType::u32 || c->type == plc::ValueType::i32) ? 32 : 16;
      encoder_clock_ = vision::EncoderClock(ec);
    }
    plc::HandshakeConfig hs;
    if (auto h = contract.optional_child("handshake")) hs = plc::load_handshake_config(*h);
    handshake_ = plc::Handshake(hs);
    servers_ = std::make_unique<drivers::modbus::ModbusServers>(
        drivers::modbus::ModbusServers::from_config(*image_, root));
#if defined(TDH_SERVICE_CAN)
    if (auto c = root.optional_child("can")) {
      can_cfg_ = drivers::can::load_can_bus_config(*c);
      if (can_cfg_.enabled) {
        const std::string map_file = resolve(root.file(), contract.get<std::string>("register_map"));
        can_map_ = plc::load_can_map(map_file, map_);
        can_link_ = std::make_unique<drivers::can::CanLink>(
            drivers::can::bridge_socket_options(*can_map_, can_cfg_.iface), can_cfg_.retry_period());
        can_bridge_ = std::make_unique<drivers::can::CanBridge>(can_map_, *image_, *can_link_);
      }
    }
#endif
    camera_section_ = root.optional_child("camera");
    if (camera_section_) camera_ = open_frame_source(*camera_section_);  // a bad camera section fails here
    pipes_ = make_pipe_locator(root);
    leds_ = make_led_locator(root);
    session_ = make_session(cfg_.calibration.session);
#if defined(TDH_SERVICE_WEB)
    if (auto w = root.optional_child("web")) {
      web_cfg_ = web::load_web_config(*w);
      if (web_cfg_.image_log.enabled) {
        // Like the page, the image log is for people, not for the PLC: a
        // directory that cannot be made costs the log, not the loop.
        try {
          image_log_ = std::make_unique<web::ImageLog>(web_cfg_.image_log);
        } catch (const std::exception& e) {
          spdlog::error("{}; running without the image log", e.what());
        }
      }
      if (web_cfg_.server.enabled) {
        web_ = std::make_unique<web::WebService>(web_cfg_, *image_);
        web_->set_image_log(image_log_.get());
      }
    }
#endif
  }

  int run(const std::atomic<bool>& stop) {
    load_model();
    image_->set_holding_listener([this](const plc::HoldingWrite& w) { on_holding_write(w); });
    try {
      servers_->start();
    } catch (const std::exception& e) {
      spdlog::error("fieldbus: {}", e.what());
      return 1;
    }
    if (servers_->tcp()) spdlog::info("modbus tcp: serving on port {}", servers_->tcp()->port());
    if (servers_->rtu()) spdlog::info("modbus rtu: serving on {}", servers_->rtu_config().device);
#if defined(TDH_SERVICE_CAN)
    if (can_bridge_) {
      // The bridge owns its thread's loop; a lost interface is reopened by the link.
      can_thread_ = std::jthread([this](std::stop_token st) { can_bridge_->run(st); });
      spdlog::info("can: bridge on {}", can_cfg_.iface);
    }
#endif
#if defined(TDH_SERVICE_WEB)
    if (web_) {
      // The web page is the operator's view, not part of the control loop:
      // when it cannot start, the box serves the PLC without it.
      try {
        web_->start();
        spdlog::info("web: serving the operator page on http://{}:{}/", web_cfg_.server.bind, web_->port());
      } catch (const std::exception& e) {
        spdlog::error("{}; running without the web page", e.what());
        web_.reset();
      }
    }
#endif
    notifier_ = Notifier::from_environment();
    double watchdog_period = cfg_.health.watchdog_period_s;
    if (watchdog_period <= 0.0 && notifier_.watchdog_interval())
      watchdog_period = 0.5 * static_cast<double>(notifier_.watchdog_interval()->count()) * 1e-6;
    notifier_.ready();
    spdlog::info("tdh-vision run: ready");

    double last_ping = 0.0, last_publish = 0.0, frame_ready_s = 0.0;
    StereoFrame frame;
    while (!stop.load(std::memory_order_relaxed)) {
      const double t = now_s();
      ensure_camera(t);
      bool got = false;
      if (camera_ && camera_open_) {
        const FrameStatus st = camera_->next(frame, 0.01);
        if (st == FrameStatus::ok) {
          got = true;
          last_frame_s_ = now_s();
          frame_ready_s = last_frame_s_;
        } else if (st == FrameStatus::lost) {
          log_.repeat("camera", "source lost: " + camera_->describe());
          camera_->close();
          camera_open_ = false;
          next_open_s_ = t + cfg_.camera.reconnect_period_s;
        }
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
      poll_install();
      handle_commands(now_s());
      poll_solve();
      if (got) process(frame);
      if (!pending_calib_.empty()) drain_calibration_frames(now_s(), false);
      const double t2 = now_s();
      // The watchdogs run whether or not a frame came: camera-ok and
      // results-valid must drop within 100 ms of the last frame.
      if (got || t2 - last_publish > 0.01) {
        publish(t2, got);
        last_publish = t2;
        if (got) {
          const double ready = now_s() - frame_ready_s, capture = now_s() - frame.capture_time_s;
          stats_.add(ready, capture);
          counters_.ready_to_snapshot.add(ready);
          counters_.capture_to_snapshot.add(capture);
          // After the snapshot: never in its latency.
          hand_frame_to_web(frame);
#if defined(TDH_SERVICE_WEB)
          if (image_log_) log_images(frame);
#endif
        }
      }
      stats_.maybe_log(t2);
      if (watchdog_period > 0.0 && t2 - last_ping >= watchdog_period) {
        notifier_.watchdog();
        last_ping = t2;
      }
    }
    spdlog::info("tdh-vision run: stopping");
    notifier_.stopping();
    image_->update_input([&](plc::InputUpdate& u) {
      u.set_bit(names::status, names::bit_online, false);
      u.set_bit(names::status, names::bit_results_valid, false);
    });
    servers_->stop();
#if defined(TDH_SERVICE_WEB)
    if (web_) web_->stop();
#endif
#if defined(TDH_SERVICE_CAN)
    if (can_thread_.joinable()) {
      can_thread_.request_stop();
      can_thread_.join();
    }
#endif
    if (camera_) camera_->close();
    if (solve_.valid()) solve_.wait();
    return 0;
  }

 private:
  std::unique_ptr<vision::CalibrationSession> make_session(const vision::CalibrationSessionConfig& sc) {
    vision::RefineOptions ro;
    ro.estimate_k2 = cfg_.calibration.estimate_k2;
    ro.estimate_arm_sag = cfg_.calibration.estimate_arm_sag;
    ro.arm_sag_reference_d2_m = cfg_.robot.geometry.limits.d2_max_m;
    return std::make_unique<vision::CalibrationSession>(sc, [this, ro] {
      return std::make_unique<StereoCalibrationSolver>(image_size_, ro);
    });
  }

  void load_model() {
    LoadedModel l = store_.load();
    if (!l.error.empty()) {
      spdlog::error("model: {}", l.error);
      model_file_error_ = true;
    }
    if (l.model) {
      activate(*l.model);
      spdlog::info("model: {} ({} from {}), held-out mean error {:.1f} mm", vision::to_string(l.model->method),
                   to_string(l.source), l.source == ModelSource::backup ? store_.backup_path() : store_.path(),
                   l.model->figures.mae_ed_m * 1e3);
    } else {
      spdlog::warn("model: none at {}: not calibrated; results need an in-situ calibration", store_.path());
    }
  }

  void activate(const vision::StereoModel& m) {
    model_ = m;
    model_shared_ = std::make_shared<const vision::StereoModel>(m);
    image_size_ = m.image;
    pipes_->set_model(m);
    fundamental_ = vision::fundamental_matrix(m);
    filter_.reset();
    epipolar_.reset();
  }

  void ensure_camera(double t) {
    if (!camera_ || camera_open_ || t < next_open_s_) return;
    next_open_s_ = t + cfg_.camera.reconnect_period_s;
    if (camera_->open()) {
      camera_open_ = true;
      spdlog::info("camera: {}", camera_->describe());
      last_frame_s_ = t;  // the timeout counts from the connection
    } else {
      log_.repeat("camera open", "cannot open " + camera_->describe() + "; retrying");
    }
  }

  // Fieldbus thread: keep the encoder samples with the time they were taken,
  // from the PLC's scan line fitted to the arrivals (encoder_clock.hpp).
  void on_holding_write(const plc::HoldingWrite& w) {
    const auto& snap = *w.snapshot;
    bool encoder = false;
    for (plc::EntryId id : w.entries) {
      const std::string& n = map_->entry(id).name;
      if (n == names::encoder_counter || n == names::encoder_theta1) encoder = true;
    }
    if (!encoder) return;
    const plc::Decoded t1 = snap.get(names::encoder_theta1), d2 = snap.get(names::encoder_d2),
                       t3 = snap.get(names::encoder_theta3), c = snap.get(names::encoder_counter);
    if (!t1.valid() || !d2.valid() || !t3.valid() || !c.valid()) return;
    vision::EncoderSample s;
    s.joints = {t1.value, d2.value, t3.value};
    s.counter = c.code;
    // The PLC's own clock of the sample, when it writes one (optional).
    double plc_time_s = std::numeric_limits<double>::quiet_NaN();
    if (map_->find(names::encoder_time)) {
      const plc::Decoded et = snap.get(names::encoder_time);
      if (et.valid()) plc_time_s = et.value;
    }
    std::lock_guard lock(encoder_mutex_);
    s.time_s = encoder_clock_.stamp(static_cast<double>(w.rx_time_ns) * 1e-9, s.counter, plc_time_s);
    encoders_.push(s);
  }

  vision::EncoderAt encoder_at(double t) {
    std::lock_guard lock(encoder_mutex_);
    return encoders_.at(t);
  }

  void handle_commands(double t) {
    const auto holding = image_->holding();
    if (install_.valid()) {
      // A new command while ACCEPT's model is still being written (a PLC
      // that did not wait for the acknowledgement): ACCEPT completes first,
      // so its acknowledgement is not superseded unseen. The wait is the
      // rest of the install's writes, a few ms.
      const plc::Decoded seq = holding->get(names::command_seq);
      if (seq.valid() && static_cast<std::uint16_t>(seq.code) != install_seq_) {
        install_.wait();
        poll_install();
      }
    }
    const auto req = handshake_.on_holding(*holding, t);
    log_.flag("plc link", handshake_.plc_link_ok(t), handshake_.plc_link_ok(t) ? spdlog::level::info : spdlog::level::warn);
    const plc::Decoded h0 = holding->get(names::gripper_height);
    gripper_height_m_ = h0.valid() ? h0.value : 0.0;
    if (!req) return;
    spdlog::info("command: {} (seq {}, param {})", plc::to_string(req->command), req->seq, req->param);
    using R = vision::CommandResult;
    switch (req->command) {
      case Command::calib_start: {
        if (session_->state() == vision::CalibrationState::collecting ||
            session_->state() == vision::CalibrationState::solving) {
          handshake_.refuse(req->seq, CommandError::busy);
          return;
        }
        pending_calib_.clear();
        auto sc = cfg_.calibration.session;
        if (req->param > 0) {
          // The parameter counts samples (LED detections); the session counts frames.
          const long leds = static_cast<long>(sc.led_heights_m.size());
          sc.target_frames = (req->param + leds - 1) / leds;
          sc.min_fit_frames = std::min<long>(sc.min_fit_frames, std::max<long>(10, sc.target_frames / 2));
        }
        session_ = make_session(sc);
        session_->start();
        handshake_.completed(req->seq);
        log_.change("calibration", "collecting");
        break;
      }
      case Command::calib_done: {
        drain_calibration_frames(t, true);
        if (session_->done() != R::ok) {
          handshake_.refuse(req->seq, CommandError::not_allowed_now);
          return;
        }
        save_samples();
        if (session_->state() == vision::CalibrationState::failed) {
          handshake_.failed(req->seq, CommandError::execution_failed);
          log_.change("calibration", std::string("failed: ") + session_->outcome()->message, spdlog::level::warn);
          return;
        }
        handshake_.executing(req->seq);
        done_seq_ = req->seq;
        auto job = session_->take_job();
        log_.change("calibration", "solving");
        solve_ = std::async(std::launch::async, [j = std::move(*job)] { return std::make_pair(j.id, j.run()); });
        break;
      }
      case Command::calib_accept: {
        const vision::StereoModel* m = session_->pending_model();
        if (!m) {
          handshake_.refuse(req->seq, CommandError::not_allowed_now);
          return;
        }
        handshake_.executing(req->seq);
        // Two atomic file writes with fsyncs (model_store.hpp): on a worker,
        // so the loop keeps publishing with the old model meanwhile.
        install_seq_ = req->seq;
        install_model_ = *m;
        install_ = std::async(std::launch::async, [this] { return store_.install(*install_model_); });
        break;
      }
      case Command::calib_reject:
        if (session_->reject() != R::ok) {
          handshake_.refuse(req->seq, CommandError::not_allowed_now);
          return;
        }
        handshake_.completed(req->seq);
        log_.change("calibration", "rejected");
        break;
      case Command::calib_abort:
        pending_calib_.clear();
        session_->abort();
        handshake_.completed(req->seq);
        log_.change("calibration", "aborted");
        break;
      case Command::reset_faults:
        model_file_error_ = false;
        handshake_.completed(req->seq);
        break;
      case Command::none:
        break;
    }
  }

  // The model install started by ACCEPT, once its writes are done.
  void poll_install() {
    if (!install_.valid() || install_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return;
    const std::string err = install_.get();
    if (!err.empty()) {
      spdlog::error("model install: {}", err);
      model_file_error_ = true;
      handshake_.failed(install_seq_, CommandError::execution_failed);
      install_model_.reset();
      return;
    }
    model_file_error_ = false;
    activate(*install_model_);
    install_model_.reset();
    session_->accept();
    handshake_.completed(install_seq_);
    log_.change("calibration", "accepted; model installed at " + store_.path());
  }

  void poll_solve() {
    if (!solve_.valid() || solve_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return;
    auto [id, outcome] = solve_.get();
    session_->finish(id, std::move(outcome));
    const auto& o = session_->outcome();
    if (session_->state() == vision::CalibrationState::completed) {
      const auto f = o->headline();
      spdlog::info("calibration: completed; held-out mean {:.2f} mm, max {:.2f} mm over {} points",
                   f->mae_ed_m * 1e3, f->max_ed_m * 1e3, f->holdout_samples);
      handshake_.completed(done_seq_);
      log_.change("calibration", "awaiting decision");
    } else if (session_->state() == vision::CalibrationState::failed) {
      handshake_.failed(done_seq_, CommandError::execution_failed);
      log_.change("calibration", "failed: " + (o ? o->message : std::string()), spdlog::level::warn);
    }
  }

  // The raw samples in the tdh-calib schema, fit and held-out frames in two
  // files, so `tdh-calib solve --samples ... --holdout ...` re-solves offline.
  void save_samples() {
    const auto& samples = session_->samples();
    if (samples.empty()) return;
    try {
      const std::vector<std::string> extra{"frame", "led", "theta3", "time"};
      std::string fit = config::samples_csv_header(extra), hold = fit;
      for (const auto& p : samples) {
        // The same fields the solver fits (to_sample), in the CSV's row.
        const vision::CalibrationSample cs = to_sample(p);
        const config::SampleRow row{cs.p0, cs.theta1_rad, cs.left_px, cs.right_px, cs.d2_m};
        config::append_sample_row(p.holdout ? hold : fit, row,
                                  {static_cast<double>(p.frame), static_cast<double>(p.led), p.joints.theta3_rad,
                                   p.time_s});
      }
      char stamp[32];
      const std::time_t now = std::time(nullptr);
      std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", std::gmtime(&now));
      const std::string dir = cfg_.calibration.samples_dir;
      std::filesystem::create_directories(dir);
      const std::string base = dir + "/" + stamp;
      config::write_file_atomic(base + "-calibration.csv", fit);
      config::write_file_atomic(base + "-holdout.csv", hold);
      config::write_file_atomic(dir + "/latest-calibration.csv", fit);
      config::write_file_atomic(dir + "/latest-holdout.csv", hold);
      spdlog::info("calibration: {} samples saved to {}-{{calibration,holdout}}.csv (re-solve offline with tdh-calib)",
                   samples.size(), base);
    } catch (const std::exception& e) {
      log_.repeat("calibration samples", std::string("cannot save: ") + e.what(), spdlog::level::err);
    }
  }

  // Mean distance of the matched LEDs to their epipolar lines under the
  // active model, in ideal pixels (thesis 4.2.2).
  double led_epipolar_px(const LedObservation& leds) const {
    double sum = 0.0;
    for (std::size_t i = 0; i < leds.left_px.size(); ++i) {
      const vision::Vec2 l = vision::undistort_observed(*model_, vision::CameraSide::left, leds.left_px[i]);
      const vision::Vec2 r = vision::undistort_observed(*model_, vision::CameraSide::right, leds.right_px[i]);
      const Eigen::Vector3d line = fundamental_ * l.homogeneous();
      sum += std::abs(line.dot(r.homogeneous())) / line.head<2>().norm();
    }
    return leds.left_px.empty() ? NAN : sum / static_cast<double>(leds.left_px.size());
  }

  void feed_epipolar(double residual_px) {
    const auto ch = epipolar_.add(residual_px);
    if (ch == vision::EpipolarChange::became_degraded)
      spdlog::warn("model degraded: epipolar residual median {:.2f} px (camera knocked out of alignment? recalibrate)",
                   epipolar_.status().median_px);
    else if (ch == vision::EpipolarChange::recovered)
      spdlog::info("model healthy again: epipolar residual median {:.2f} px", epipolar_.status().median_px);
  }

  // Calibration frames whose encoder samples have come: each takes the
  // joints at its capture time from a line through the samples around it.
  // A frame waits at most max_pending_s (final: no more waiting, at DONE).
  void drain_calibration_frames(double t, bool final) {
    while (!pending_calib_.empty()) {
      const PendingCalibFrame& p = pending_calib_.front();
      vision::EncoderAt q;
      {
        std::lock_guard lock(encoder_mutex_);
        q = encoders_.fitted_at(p.capture_time_s, cfg_.calibration.encoder_fit_samples);
      }
      if (q.status == vision::EncoderLookup::too_new && !final && t - p.capture_time_s < cfg_.calibration.max_pending_s)
        return;  // its samples are on their way
      if (q.ok() && session_->state() == vision::CalibrationState::collecting) {
        session_->add_frame(p.capture_time_s, q.joints, p.leds.left_px, p.leds.right_px);
      } else if (!q.ok()) {
        log_.repeat("calibration frame", std::string("dropped, no encoder samples around its capture time: ") +
                                             vision::to_string(q.status));
      }
      pending_calib_.pop_front();
    }
  }

  void process(const StereoFrame& f) {
    const double t0 = now_s();
    pub_.capture_time_s = f.capture_time_s;
    if (f.left.cols > 0) image_size_ = {f.left.cols, f.left.rows};
    const vision::EncoderAt q = encoder_at(f.capture_time_s);
    encoder_ok_ = q.ok();
    if (!q.ok()) log_.repeat("encoders", std::string("no joints at the capture time: ") + vision::to_string(q.status));
    pub_.have_result = false;
    ++counters_.frames;
    info_ = FrameInfo{};
    info_.joints_ok = q.ok();
    if (q.ok()) info_.joints = q.joints;
    if (session_->state() == vision::CalibrationState::collecting) {
      // Calibration mode: LEDs instead of the pipe (thesis 3.6.2). The frame
      // waits for the encoder samples after it (drain_calibration_frames,
      // from the loop after every frame and wake-up).
      const int n = static_cast<int>(session_->config().led_heights_m.size());
      LedObservation leds = leds_->locate(f.left, f.right, n);
      ++counters_.calibration_frames;
      if (!leds.ok) ++counters_.calibration_frames_rejected;
      info_.calibration = true;
      info_.leds_ok = leds.ok;
      info_.why = leds.why;
      info_.leds_left_px = leds.left_px;
      info_.leds_right_px = leds.right_px;
      info_.leds_expected = n;
      if (leds.ok) {
        if (model_) feed_epipolar(led_epipolar_px(leds));
        pending_calib_.push_back({f.capture_time_s, std::move(leds)});
      } else {
        log_.repeat("calibration frame", "LEDs not used: " + leds.why, spdlog::level::debug);
      }
      pub_.processing_s = now_s() - t0;
      return;
    }
    if (!model_ || !q.ok()) return;
    const PipeObservation pipe = pipes_->locate(f.left, f.right, q.joints.theta1_rad, gripper_height_m_);
    if (std::isfinite(pipe.epipolar_residual_px)) {
      feed_epipolar(pipe.epipolar_residual_px);
      counters_.epipolar_sum_px += pipe.epipolar_residual_px;
      ++counters_.epipolar_n;
    }
    info_.located = true;
    info_.found = pipe.found;
    info_.why = pipe.why;
    info_.grab_m = pipe.grab_point_m;
    info_.axis_dir = pipe.axis_dir;
    info_.quality = pipe.quality;
    info_.epipolar_px = pipe.epipolar_residual_px;
    if (!pipe.found) {
      ++counters_.no_pipe;
      if (pipe.why.rfind("low_confidence", 0) == 0) ++counters_.low_confidence;
      log_.repeat("pipe", "not found: " + pipe.why, spdlog::level::debug);
      pub_.processing_s = now_s() - t0;
      return;
    }
    const vision::Vec3 d0 = pipe.axis_dir;
    vision::Vec2 xy = pipe.grab_point_m.head<2>();
    const double publish_s = now_s() + cfg_.filter.lead_s;
    if (cfg_.filter.enabled) {
      filter_.update(f.capture_time_s, xy);
      if (auto e = filter_.predict(publish_s)) xy = e->position_m;
    }
    counters_.confidence_sum += pipe.quality;
    ++counters_.confidence_n;
    pub_.ik = solve_setpoints(cfg_.robot, xy);
    pub_.have_result = true;
    pub_.grab_m = {xy.x(), xy.y(), gripper_height_m_};
    pub_.axis0 = d0.normalized();
    pub_.quality = pipe.quality;
    pub_.stereo_points = pipe.stereo_points;
    pub_.fit_rms_m = pipe.fit_rms_m;
    pub_.processing_s = now_s() - t0;
  }

  void publish(double t, bool new_frame) {
    const bool cam_fresh = camera_open_ && t - last_frame_s_ <= cfg_.camera.timeout_s;
    const bool left_ok = cam_fresh && camera_->left_ok();
    const bool right_ok = cam_fresh && camera_->right_ok();
    log_.flag("camera ok", cam_fresh, cam_fresh ? spdlog::level::info : spdlog::level::warn);
    bool enc_fresh, plc_clock;
    {
      std::lock_guard lock(encoder_mutex_);
      enc_fresh = !encoders_.empty() && t - encoders_.newest().time_s <= cfg_.health.encoder_max_age_s;
      plc_clock = encoder_clock_.using_plc_time();
    }
    if (enc_fresh) log_.flag("encoder samples timed by the PLC clock (encoder_time)", plc_clock);
    const bool link = handshake_.plc_link_ok(t);
    const bool calibrating = session_->state() == vision::CalibrationState::collecting ||
                             session_->state() == vision::CalibrationState::solving;
    const bool valid_result = new_frame && pub_.have_result && pub_.ik.ok() && cam_fresh && link && enc_fresh &&
                              model_.has_value() && !calibrating;
    if (new_frame) handshake_.on_result(valid_result, pub_.capture_time_s, t);
    if (valid_result) ++counters_.results;

    FaultCode fault = FaultCode::none;
    if (!left_ok && !right_ok) fault = FaultCode::cameras_lost;
    else if (!left_ok) fault = FaultCode::camera_left_lost;
    else if (!right_ok) fault = FaultCode::camera_right_lost;
    else if (model_file_error_) fault = FaultCode::model_file_error;
    else if (!link) fault = FaultCode::plc_link_lost;
    else if (!enc_fresh) fault = FaultCode::encoder_stale;
    else if (session_->state() == vision::CalibrationState::failed) fault = FaultCode::calibration_failed;
    else if (!model_) fault = FaultCode::no_calibration;
    log_.change("fault", std::to_string(static_cast<int>(fault)),
                fault == FaultCode::none ? spdlog::level::info : spdlog::level::warn);
    if (static_cast<int>(fault) != last_fault_) {
#if defined(TDH_SERVICE_WEB)
      if (fault != FaultCode::none) on_fault_entry(static_cast<int>(fault));
#endif
      last_fault_ = static_cast<int>(fault);
      if (static_cast<std::size_t>(last_fault_) < counters_.fault_entries.size()) ++counters_.fault_entries[last_fault_];
    }

    const auto state = session_->state();
    const auto& outcome = session_->outcome();
    image_->update_input([&](plc::InputUpdate& u) {
      handshake_.write(u, t);
      // Beyond the handshake's own age rule: no results without the camera,
      // the PLC link or fresh encoders, whatever their age.
      if (!cam_fresh || !link || !enc_fresh || !model_ || calibrating)
        u.set_bit(names::status, names::bit_results_valid, false);
      u.set_bit(names::status, names::bit_online, true);
      u.set_bit(names::status, names::bit_camera_left_ok, left_ok);
      u.set_bit(names::status, names::bit_camera_right_ok, right_ok);
      u.set_bit(names::status, names::bit_calibrated, model_.has_value());
      u.set_bit(names::status, names::bit_calibrating, calibrating);
      u.set_bit(names::status, names::bit_calibration_done,
                state == vision::CalibrationState::completed || state == vision::CalibrationState::accepted);
      u.set_bit(names::status, names::bit_calibration_failed, state == vision::CalibrationState::failed);
      u.set_bit(names::status, names::bit_model_degraded, epipolar_.status().degraded);
      u.set_bit(names::status, names::bit_fault,
                fault != FaultCode::none && fault != FaultCode::no_calibration);
      u.set(names::fault_code, static_cast<double>(fault));
      if (new_frame) {
        if (pub_.have_result) {
          u.set(names::grab_x, pub_.grab_m.x());
          u.set(names::grab_y, pub_.grab_m.y());
          u.set(names::grab_z, pub_.grab_m.z());
          u.set(names::axis_x, pub_.axis0.x());
          u.set(names::axis_y, pub_.axis0.y());
          u.set(names::axis_z, pub_.axis0.z());
          u.set(names::detection_quality, pub_.quality);
          u.set(names::stereo_points, pub_.stereo_points);
          u.set(names::axis_fit_rms, pub_.fit_rms_m);
        } else {
          for (auto n : {names::grab_x, names::grab_y, names::grab_z, names::axis_x, names::axis_y, names::axis_z,
                         names::detection_quality, names::axis_fit_rms})
            u.set_invalid(n);
          u.set(names::stereo_points, 0);
        }
        // The same code path as link-test: IK set-points and target_in_reach.
        write_setpoints(u, pub_.have_result ? &pub_.ik : nullptr);
        u.set(names::capture_time, pub_.capture_time_s);
        u.set(names::processing_latency, pub_.processing_s);
      }
      u.set(names::calib_phase, static_cast<double>(phase_of(state)));
      u.set(names::calib_samples, static_cast<double>(session_->progress().frames *
                                                      static_cast<long>(session_->config().led_heights_m.size())));
      u.set(names::calib_progress, session_->progress().percent);
      const std::optional<vision::ModelFigures> fig =
          outcome ? outcome->headline() : (model_ ? std::optional(model_->figures) : std::nullopt);
      if (fig && fig->holdout_samples > 0) {
        u.set(names::accuracy_points, static_cast<double>(fig->holdout_samples));
        u.set(names::accuracy_mae, fig->mae_ed_m);
        u.set(names::accuracy_max, fig->max_ed_m);
        u.set(names::accuracy_rms, rms_ed_m(*fig));
      }
    });
    publish_web(t);
  }

  // The web page's copy of a frame pair with what the loop found in it, at
  // most frame_rate_hz and only while a page watches; after the frame's
  // snapshot is out (the two copies, ~0.1 ms at 640x480, are never in its
  // latency), republished at once with the frame.
  void hand_frame_to_web(const StereoFrame& f) {
#if defined(TDH_SERVICE_WEB)
    const double t = now_s();
    if (!web_ || !last_web_snap_ || !web_->wants_frame(t)) return;
    web_->frame_taken(t);
    auto wf = std::make_shared<web::WebFrame>();
    wf->id = f.id;
    wf->capture_time_s = f.capture_time_s;
    wf->left = f.left.clone();
    wf->right = f.right.clone();
    wf->joints_ok = info_.joints_ok;
    wf->theta1_rad = info_.joints_ok ? info_.joints.theta1_rad : 0.0;
    wf->calibrating = info_.calibration;
    wf->leds_left_px = info_.leds_left_px;
    wf->leds_right_px = info_.leds_right_px;
    wf->leds_expected = info_.leds_expected;
    wf->pipe_found = info_.found;
    wf->why = info_.why;
    wf->grab_m = info_.grab_m;
    wf->axis_dir = info_.axis_dir;
    wf->quality = info_.quality;
    wf->epipolar_px = info_.epipolar_px;
    web_frame_ = wf;
    auto s = std::make_shared<web::WebSnapshot>(*last_web_snap_);
    s->frame = web_frame_;
    last_web_snap_ = s;
    web_->publish(std::move(s));
#else
    (void)f;
#endif
  }

  // One snapshot per loop pass for the web threads: plain data, never
  // written after the swap.
  void publish_web(double t) {
#if defined(TDH_SERVICE_WEB)
    if (!web_) return;
    auto s = std::make_shared<web::WebSnapshot>();
    s->seq = ++web_seq_;
    s->time_s = t;
    s->fault_code = last_fault_;
    s->counters = counters_;
    s->frame = web_frame_;
    s->model = model_shared_;
    s->calibration_state = vision::to_string(session_->state());
    s->calibration_percent = session_->progress().percent;
    s->calibration_frames = session_->progress().frames;
    const auto& outcome = session_->outcome();
    if (outcome) {
      s->last_calibration_message = outcome->message;
      if (const auto f = outcome->headline()) s->last_calibration = figures_of(*f);
    }
    if (model_) s->active_model = figures_of(model_->figures);
    s->epipolar_median_px = epipolar_.status().median_px;
    s->model_degraded = epipolar_.status().degraded;
    last_web_snap_ = s;
    web_->publish(std::move(s));
#else
    (void)t;
#endif
  }

  // What the loop found in the last frame, for the image log.
  struct FrameInfo {
    bool calibration = false, leds_ok = false;
    bool located = false, found = false;
    std::string why;
    vision::Vec3 grab_m = vision::Vec3::Zero(), axis_dir = vision::Vec3::UnitZ();
    double quality = 0.0;
    bool joints_ok = false;
    vision::Joints joints;
    double epipolar_px = NAN;
    std::vector<vision::Vec2> leds_left_px, leds_right_px;
    int leds_expected = 0;
  };

#if defined(TDH_SERVICE_WEB)
  std::string fault_name(int code) const {
    const plc::Entry* e = map_->find(names::fault_code);
    const plc::EnumValue* v = e ? e->enum_by_value(static_cast<std::uint16_t>(code)) : nullptr;
    std::string n = v ? v->name : std::to_string(code);
    std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return n;
  }

  std::string result_json(const std::string& reason, const FrameInfo& i, std::uint64_t frame_id, double capture_s) const {
    nlohmann::json j;
    j["reason"] = reason;
    j["frame"] = frame_id;
    j["capture_time_s"] = capture_s;
    j["mode"] = i.calibration ? "calibration" : "pipe";
    j["fault"] = fault_name(last_fault_);
    j["plane_height_m"] = gripper_height_m_;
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
                                   "--theta1 {:.17g} --plane-height {:.17g} --json",
                                   i.joints.theta1_rad, gripper_height_m_);
    return j.dump(2);
  }

  // A reason as a directory name: lower case, words joined by '_', at most 48 characters.
  static std::string slug(const std::string& text) {
    std::string out;
    for (unsigned char c : text) {
      if (std::isalnum(c)) out += static_cast<char>(std::tolower(c));
      else if (!out.empty() && out.back() != '_') out += '_';
      if (out.size() >= 48) break;
    }
    while (!out.empty() && out.back() == '_') out.pop_back();
    return out.empty() ? "no_pipe" : out;
  }

  void offer_images(const std::string& reason, const StereoFrame& f, const FrameInfo& i) {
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

  // Loop thread, after the frame's snapshot is out: the frames worth a look
  // later, each reason at most once per min_interval_s; frames around a
  // fault always.
  void log_images(const StereoFrame& f) {
    const double t = now_s();
    const auto& c = image_log_->config();
    std::string reason;
    if (fault_frames_left_ > 0) {
      --fault_frames_left_;
      reason = "fault_" + fault_name(fault_logged_);
    } else if (info_.calibration && !info_.leds_ok) {
      reason = "leds_rejected";
    } else if (info_.located && !info_.found) {
      reason = slug(info_.why.substr(0, info_.why.find(':')));
    } else if (info_.located && info_.found && info_.quality < c.low_confidence) {
      reason = "low_confidence";
    }
    if (!reason.empty() && (reason.rfind("fault_", 0) == 0 || image_log_->due(reason, t))) offer_images(reason, f, info_);
    // The one before the next fault.
    preroll_.left = f.left.clone();
    preroll_.right = f.right.clone();
    preroll_.id = f.id;
    preroll_.capture_time_s = f.capture_time_s;
    preroll_info_ = info_;
  }

  void on_fault_entry(int code) {
    if (!image_log_) return;
    fault_logged_ = code;
    fault_frames_left_ = 1 + image_log_->config().fault_frames_after;
    if (!preroll_.left.empty()) offer_images("fault_" + fault_name(code) + "_before", preroll_, preroll_info_);
  }
#endif

#if defined(TDH_SERVICE_WEB)
  static web::CalibrationFigures figures_of(const vision::ModelFigures& f) {
    web::CalibrationFigures w;
    w.valid = f.holdout_samples > 0;
    w.holdout_points = static_cast<int>(f.holdout_samples);
    w.mae_m = f.mae_ed_m;
    w.max_m = f.max_ed_m;
    w.rms_m = rms_ed_m(f);
    return w;
  }
#endif

  config::YamlReader root_;
  ServiceConfig cfg_;
  ModelStore store_;
  StateLog log_;
  std::shared_ptr<const plc::RegisterMap> map_;
  std::unique_ptr<plc::RegisterImage> image_;
  plc::Handshake handshake_;
  std::unique_ptr<drivers::modbus::ModbusServers> servers_;
  Notifier notifier_;
#if defined(TDH_SERVICE_CAN)
  drivers::can::CanBusConfig can_cfg_;
  std::shared_ptr<const plc::CanMap> can_map_;
  std::unique_ptr<drivers::can::CanLink> can_link_;
  std::unique_ptr<drivers::can::CanBridge> can_bridge_;
  std::jthread can_thread_;
#endif
  std::optional<config::YamlReader> camera_section_;
  std::unique_ptr<FrameSource> camera_;
  bool camera_open_ = false;
  std::unique_ptr<PipeLocator> pipes_;
  std::unique_ptr<LedLocator> leds_;
  std::unique_ptr<vision::CalibrationSession> session_;
  std::future<std::pair<std::uint64_t, vision::CalibrationOutcome>> solve_;
  // After store_ and the model it writes: destroyed first, so a stop during
  // an install waits for its writes to finish.
  std::optional<vision::StereoModel> install_model_;
  std::uint16_t install_seq_ = 0;
  std::future<std::string> install_;
  std::uint16_t done_seq_ = 0;
  std::optional<vision::StereoModel> model_;
  Eigen::Matrix3d fundamental_ = Eigen::Matrix3d::Zero();
  bool model_file_error_ = false;
  vision::ImageSize image_size_;
  vision::GrabPointFilter filter_;
  std::mutex encoder_mutex_;
  vision::EncoderHistory encoders_;
  vision::EncoderClock encoder_clock_;  // guarded by encoder_mutex_ like encoders_
  struct PendingCalibFrame {
    double capture_time_s;
    LedObservation leds;
  };
  std::deque<PendingCalibFrame> pending_calib_;  // loop thread only
  vision::EpipolarMonitor epipolar_;
  bool encoder_ok_ = false;
  double gripper_height_m_ = 0.0;
  double last_frame_s_ = -1e9;
  double next_open_s_ = 0.0;
  Published pub_;
  LoopStats stats_;
  std::shared_ptr<const vision::StereoModel> model_shared_;  // the active model, for the web page
#if defined(TDH_SERVICE_WEB)
  web::WebConfig web_cfg_;
  std::unique_ptr<web::ImageLog> image_log_;  // before web_, which lists it: destroyed after it
  std::unique_ptr<web::WebService> web_;
  std::shared_ptr<const web::WebFrame> web_frame_;
  std::shared_ptr<const web::WebSnapshot> last_web_snap_;
  std::uint64_t web_seq_ = 0;
#endif
  web::LoopCounters counters_;
  int last_fault_ = 0;
  FrameInfo info_;
#if defined(TDH_SERVICE_WEB)
  FrameInfo preroll_info_;
  StereoFrame preroll_;
  int fault_frames_left_ = 0, fault_logged_ = 0;
#endif
};

}  // namespace

int run_service(const RunOptions& options, const std::atomic<bool>& stop) {
  config::YamlReader root = config::YamlReader::load_file(options.config_file);
  const ServiceConfig cfg = parse_service_config(root);
  configure_logging(cfg.logging.level);
  Service s(options, root);
  return s.run(stop);
}

}  // namespace tdh::service
