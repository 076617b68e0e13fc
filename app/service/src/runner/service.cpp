// The thin runner around the pure cycle (cycle.hpp): it owns every piece of
// I/O the cycle must not do. It reads the camera, takes the encoder writes
// the fieldbus threads receive, runs the detector the cycle asks for, writes
// the cycle's register values into the image the transports serve, runs the
// model install and the calibration solve on workers, writes the sample
// files, logs, and pings the systemd watchdog.
#include "tdh/service/service.hpp"

#include "tdh/config/atomic_file.hpp"
#include "tdh/config/samples_csv.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/camera/source_config.hpp"
#include "tdh/drivers/clock.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/service/cycle.hpp"
#include "tdh/service/model_store.hpp"
#include "tdh/service/sd_notify.hpp"
#include "tdh/service/state_log.hpp"
#include "tdh/service/transports.hpp"
#include "tdh/vision/image_view.hpp"
#include "web_feed.hpp"

#include <fmt/format.h>
#include <malloc.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <future>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

namespace tdh::service {

namespace names = plc::names;

namespace {

double now_s() { return drivers::monotonic_s(); }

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

class Runner {
 public:
  Runner(const RunOptions& opt, ServiceConfig cfg)
      : cfg_(std::move(cfg)),
        store_(opt.model_path.empty() ? cfg_.model.path : opt.model_path,
               opt.model_path.empty() ? cfg_.model.backup_path : opt.model_path + ".bak"),
        log_(cfg_.logging.repeat_interval_s) {
    map_ = plc::load_register_map(cfg_.contract.register_map_path);
    image_ = std::make_unique<plc::RegisterImage>(map_);
    transports_ = make_transports(cfg_.fieldbus, *image_, map_, cfg_.contract.register_map_path);
    if (cfg_.camera_source) camera_ = make_frame_source(*cfg_.camera_source);
    if (camera_ && cfg_.camera_source->kind == drivers::camera::CameraConfig::Kind::gige &&
        cfg_.camera_source->gige.auto_exposure.enabled) {
      const auto& g = cfg_.camera_source->gige;
      exposure_.emplace(g.auto_exposure, drivers::camera::ExposureSetting{g.exposure_us, g.gain});
    }
    pipes_ = make_pipe_locator(cfg_.detect.pipe);
    leds_ = make_led_locator(cfg_.detect.leds, cfg_.detect.led_match);
    int counter_bits = 16;
    if (const plc::Entry* c = map_->find(names::encoder_counter))  // the counter wraps at its contract width
      counter_bits = (c->type == plc::ValueType::u32 || c->type == plc::ValueType::i32) ? 32 : 16;
    has_encoder_time_ = map_->find(names::encoder_time) != nullptr;
    LoadedModel l = store_.load();
    if (!l.error.empty()) spdlog::error("model: {}", l.error);
    if (l.model && cfg_.health.scene.enabled)
      scene_check_ = std::make_shared<const vision::StereoConsistencyCheck>(*l.model, cfg_.health.scene.check);
    if (l.model) {
      spdlog::info("model: {} ({} from {}), held-out mean error {:.1f} mm{}", vision::to_string(l.model->method),
                   to_string(l.source), l.source == ModelSource::backup ? store_.backup_path() : store_.path(),
                   l.model->figures.mae_ed_m * 1e3,
                   l.notes.choice.empty() ? std::string()
                                          : fmt::format("; chosen {}: {}", l.notes.choice, l.notes.choice_reason));
      pipes_->set_model(*l.model);
    } else {
      spdlog::warn("model: none at {}: not calibrated; results need an in-situ calibration", store_.path());
    }
    if (l.model && l.cameras.known())
      spdlog::info("model: calibrated with the camera pair {} / {}", l.cameras.left, l.cameras.right);
    cycle_ = std::make_unique<Cycle>(cfg_, cfg_.contract.handshake, counter_bits, l.model, !l.error.empty(),
                                     l.cameras, l.notes);
    if (const auto& ref = cfg_.calibration.reference; !ref.survey_file.empty()) {
      // A bad survey file stops the start, naming the file and the line.
      std::vector<SurveyPose> poses =
          group_survey(config::read_reference_points(ref.survey_file, cfg_.calibration.session.led_heights_m));
      spdlog::info("reference: {} surveyed poses from {} (CALIB_REFERENCE)", poses.size(), ref.survey_file);
      cycle_->set_survey(std::move(poses));
    }
    if (cfg_.web) web_ = std::make_unique<WebFeed>(*cfg_.web, *image_, map_);
  }

  int run(const std::atomic<bool>& stop) {
    image_->set_holding_listener([this](const plc::HoldingWrite& w) { on_holding_write(w); });
    // The first publish before any port opens: a PLC's first read gets the
    // documented start-up values (docs/operations.md), never an empty block.
    pass(nullptr, 0.0);
    for (auto& t : transports_) {
      try {
        t->start();
      } catch (const std::exception& e) {
        spdlog::error("fieldbus: {}", e.what());
        for (auto& s : transports_) s->stop();
        return 1;
      }
      spdlog::info("{}", t->describe());
    }
    if (web_) web_->start();
    if (camera_) {
      camera_->open();
      spdlog::info("camera: {}", camera_->describe());
    }
    notifier_ = Notifier::from_environment();
    double watchdog_period = cfg_.health.watchdog_period_s;
    if (watchdog_period <= 0.0 && notifier_.watchdog_interval())
      watchdog_period = 0.5 * static_cast<double>(notifier_.watchdog_interval()->count()) * 1e-6;
    notifier_.ready();
    spdlog::info("tdh-vision run: ready");

    double last_ping = 0.0;
    StereoFrame frame;
    while (!stop.load(std::memory_order_relaxed)) {
      bool got = false;
      double ready_s = 0.0;
      if (camera_) {
        // Waits at most 10 ms: the watchdogs run whether or not a frame
        // comes (camera-ok and results-valid drop within 100 ms).
        got = camera_->next(frame, 0.01) == FrameStatus::ok;
        ready_s = now_s();
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
      pass(got ? &frame : nullptr, ready_s);
      const double t = now_s();
      stats_.maybe_log(t);
      if (watchdog_period > 0.0 && t - last_ping >= watchdog_period) {
        notifier_.watchdog();
        last_ping = t;
      }
    }
    spdlog::info("tdh-vision run: stopping");
    notifier_.stopping();
    image_->update_input([&](plc::InputUpdate& u) {
      u.set_bit(names::status, names::bit_online, false);
      u.set_bit(names::status, names::bit_results_valid, false);
      u.set_bit(names::status, names::bit_target_in_reach, false);
    });
    for (auto& t : transports_) t->stop();
    if (web_) web_->stop();
    if (camera_) camera_->close();
    if (solve_.valid()) solve_.wait();
    if (install_.valid()) install_.wait();
    if (scene_.valid()) scene_.wait();
    if (locator_build_.valid()) locator_build_.wait();
    return 0;
  }

 private:
  // One pass of the cycle (cycle.hpp): encoders, detection, update, I/O.
  void pass(StereoFrame* frame, double ready_s) {
    CycleInput in;
    in.camera_configured = camera_ != nullptr;
    {
      std::vector<EncoderReading> readings;
      {
        std::lock_guard lock(encoder_mutex_);
        readings.swap(encoder_queue_);
      }
      cycle_->add_encoders(readings);
    }
    in.holding = image_->holding();
    if (const auto seq = cycle_->install_in_flight()) {
      // A new command while ACCEPT's model is still being written (a PLC
      // that did not wait for the acknowledgement): ACCEPT completes first,
      // so its acknowledgement is not superseded unseen. The wait is the
      // rest of the install's writes, a few ms.
      const plc::Decoded cs = in.holding->get(names::command_seq);
      if (cs.valid() && static_cast<std::uint16_t>(cs.code) != *seq) install_.wait();
    }
    if (install_.valid() && install_.wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
      try {
        in.install_error = install_.get();
      } catch (const std::exception& e) {
        in.install_error = e.what();
      }
    }
    if (solve_.valid() && solve_.wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
      try {
        in.solve = solve_.get();
      } catch (const std::exception& e) {
        in.internal_error = std::string("calibration solve: ") + e.what();
      }
    }
    if (locator_build_.valid() && locator_build_.wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
      // The locator for the PLC's pipe size, built on a worker: in use from
      // this pass's frame on. One built for a model replaced meanwhile is
      // built again for the new one.
      try {
        std::unique_ptr<PipeLocator> built = locator_build_.get();
        if (locator_build_generation_ == scene_generation_) {
          pipes_ = std::move(built);
          in.locator_built_m = locator_build_m_;
        } else {
          start_locator_build(locator_build_m_);
        }
      } catch (const std::exception& e) {
        in.internal_error = std::string("pipe locator: ") + e.what();
      }
    }
    std::optional<FrameFindings> findings;
    float f_contrast = -1.0f;  // the pipe's contrast against the deck in this pair (-1: not measured)
    if (scene_.valid() && scene_.wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
      try {
        auto [generation, result] = scene_.get();
        // A check of the model that was active when it started: a new model
        // since then makes its verdict moot.
        if (generation == scene_generation_) in.scene = std::move(result);
      } catch (const std::exception& e) {
        in.internal_error = std::string("scene check: ") + e.what();
      }
    }
    if (frame) {
      FrameInput f;
      f.capture_time_s = frame->capture_time_s;
      f.image = {frame->left.cols, frame->left.rows};
      f.left_ok = frame->left_ok;
      f.right_ok = frame->right_ok;
      f.cameras = frame->cameras;
      f.images_unpaired = frame->images_unpaired;
      f.images_incomplete = frame->images_incomplete;
      const FrameTask task = cycle_->task_for(frame->capture_time_s, *in.holding);
      if (task.kind == DetectKind::pipe) start_scene_check(*frame);
      try {
        if (task.kind == DetectKind::leds) f.leds = leds_->locate(frame->left, frame->right, task.expected_leds);
        else if (task.kind == DetectKind::pipe)
          f.pipe = pipes_->locate(frame->left, frame->right, task.theta1_rad, task.plane_height_m);
        if (task.marker && cycle_->model()) {
          std::optional<vision::MarkerPipe> pipe;  // to refuse a marker the pipe hides
          if (f.pipe && f.pipe->found)
            pipe = vision::MarkerPipe{f.pipe->grab_point_m, f.pipe->axis_dir,
                                      f.pipe->diameter_m > 0.0 ? f.pipe->diameter_m : cycle_->pipe_diameter_m()};
          const auto& mk = cfg_.health.marker;
          f.marker = vision::check_marker(frame->left, frame->right, *cycle_->model(), cfg_.robot.geometry, task.joints,
                                          mk.offset, mk.finder, pipe);
        }
      } catch (const std::exception& e) {
        in.internal_error = std::string("detector: ") + e.what();
      }
      f.processing_s = now_s() - ready_s;
      if (f.pipe) f_contrast = f.pipe->contrast_dn;
      if (web_) {
        findings = findings_of(task, f);
        findings->pipe_diameter_m = cycle_->pipe_diameter_m();  // the job's size the locator used
      }
      in.frame = std::move(f);
    }
    in.now_s = now_s();
    CycleOutput out;
    const CycleResult r = cycle_->update(in, out);
    if (r != CycleResult::ok) {
      log_.repeat("cycle", std::string("pass skipped: ") + to_string(r), spdlog::level::err);
      return;
    }
    image_->update_input([&](plc::InputUpdate& u) { write_registers(out, u); });
    const double published_s = now_s();
    if (frame) stats_.add(published_s - ready_s, published_s - frame->capture_time_s);
    act(out);
    if (frame && exposure_) auto_expose(*frame, f_contrast);
    // After the snapshot: never in its latency.
    if (web_)
      web_->after_pass(out, *cycle_, frame, findings ? &*findings : nullptr, frame ? published_s - ready_s : 0.0,
                       frame ? published_s - frame->capture_time_s : 0.0);
  }

  void act(CycleOutput& out) {
    for (const LogEvent& e : out.log) {
      switch (e.kind) {
        case LogKind::line: spdlog::log(e.level, "{}", e.text); break;
        case LogKind::change: log_.change(e.key, e.text, e.level); break;
        case LogKind::repeat: log_.repeat(e.key, e.text, e.level); break;
      }
    }
    if (out.activated) {
      pipes_->set_model(*out.activated);
      ++scene_generation_;
      scene_check_ = cfg_.health.scene.enabled ? std::make_shared<const vision::StereoConsistencyCheck>(
                                                     *out.activated, cfg_.health.scene.check)
                                               : nullptr;
    }
    if (out.build_locator_m) start_locator_build(*out.build_locator_m);
    if (out.save_samples) save_samples(*out.save_samples);
    if (out.solve) {
      solve_ = std::async(std::launch::async, [j = std::move(*out.solve)] { return std::make_pair(j.id, j.run()); });
    }
    if (out.install) {
      // Two atomic file writes with fsyncs (model_store.hpp): on a worker,
      // so the loop keeps publishing with the old model meanwhile.
      install_model_ = std::move(out.install->model);
      install_ = std::async(std::launch::async, [this, cameras = out.install->cameras, keep = out.install->keep_notes,
                                                 notes = std::move(out.install->notes)] {
        return store_.install(*install_model_, cameras, keep, notes);
      });
    }
  }

  // The auto-exposure (camera.gige.auto_exposure) on this pair's grey
  // levels; not while the calibration collects (one exposure for its LEDs).
  void auto_expose(const StereoFrame& frame, float pipe_contrast_dn) {
    if (cycle_->calibration_state() == vision::CalibrationState::collecting) return;
    // A pair with a camera lost carries a black stand-in for its image.
    if (!frame.left_ok || !frame.right_ok) return;
    drivers::camera::ExposureMeasure m;
    m.capture_time_s = frame.capture_time_s;
    m.left = {frame.exposure_us[0], frame.gain_db[0]};
    m.right = {frame.exposure_us[1], frame.gain_db[1]};
    const cv::Mat* img[2] = {&frame.left, &frame.right};
    for (int i = 0; i < 2; ++i) {
      const vision::ExposureStats s = vision::exposure_stats(*img[i]);
      // No signal at all (a camera starting, a capped lens): nothing to
      // steer by, and no exposure would tell how far to go.
      if (s.p98 <= 1) return;
      m.level_dn[i] = s.median;
      m.saturated[i] = s.saturated;
    }
    m.pipe_contrast_dn = pipe_contrast_dn;
    const drivers::camera::ExposureSetting before = exposure_->setting();
    const auto next = exposure_->update(m);
    if (!next) return;
    const std::string err = camera_->set_exposure(next->exposure_us, next->gain_db);
    if (!err.empty()) {
      log_.repeat("auto-exposure", "auto-exposure: " + err, spdlog::level::warn);
      return;
    }
    spdlog::info("auto-exposure: deck level {:.0f} / {:.0f} DN (target {:.0f}), saturated {:.1f} %, pipe contrast {}: "
                 "exposure {:.0f} -> {:.0f} us, gain {:.1f} -> {:.1f} dB",
                 m.level_dn[0], m.level_dn[1], exposure_->config().target_level_dn,
                 100.0 * std::max(m.saturated[0], m.saturated[1]),
                 pipe_contrast_dn >= 0.0f ? fmt::format("{:.0f} DN", pipe_contrast_dn) : std::string("not measured"),
                 before.exposure_us, next->exposure_us, before.gain_db, next->gain_db);
  }

  // A pipe locator for another pipe size (the PLC's pipe_diameter) with the
  // active model, on a worker: its band-width tables take tens of ms, which
  // the loop's frames must not wait for. The loop swaps it in when done.
  void start_locator_build(double diameter_m) {
    vision::PipeLocatorConfig c = cfg_.detect.pipe;
    c.pipe_diameter_m = diameter_m;
    locator_build_m_ = diameter_m;
    locator_build_generation_ = scene_generation_;
    spdlog::info("pipe size: building the pipe detector for {:.1f} mm", diameter_m * 1e3);
    locator_build_ = std::async(std::launch::async, [c, model = cycle_->model()] {
      std::unique_ptr<PipeLocator> p = make_pipe_locator(c);
      if (model) p->set_model(*model);
      return p;
    });
  }

  // The scene's epipolar check (health.scene) on a copy of the pair, on a
  // worker, at most every period_s and one at a time: its cost (tens of ms)
  // never delays a frame's registers.
  void start_scene_check(const StereoFrame& frame) {
    const double t = now_s();
    if (!scene_check_ || scene_.valid() || t < next_scene_s_ || !frame.left_ok || !frame.right_ok) return;
    next_scene_s_ = t + cfg_.health.scene.period_s;
    scene_ = std::async(std::launch::async, [check = scene_check_, g = scene_generation_, l = frame.left.clone(),
                                             r = frame.right.clone()] { return std::make_pair(g, check->measure(l, r)); });
  }

  // The raw samples in the tdh-calib schema, fit and held-out frames in two
  // files, so `tdh-calib solve --samples ... --holdout ...` re-solves offline.
  void save_samples(const SamplesAction& a) {
    try {
      char stamp[32];
      const std::time_t now = std::time(nullptr);
      std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", std::gmtime(&now));
      const std::string dir = cfg_.calibration.samples_dir;
      std::filesystem::create_directories(dir);
      const std::string base = dir + "/" + stamp;
      config::write_file_atomic(base + "-calibration.csv", a.fit_csv);
      config::write_file_atomic(base + "-holdout.csv", a.holdout_csv);
      config::write_file_atomic(dir + "/latest-calibration.csv", a.fit_csv);
      config::write_file_atomic(dir + "/latest-holdout.csv", a.holdout_csv);
      spdlog::info("calibration: {} samples saved to {}-{{calibration,holdout}}.csv (re-solve offline with tdh-calib)",
                   a.samples, base);
    } catch (const std::exception& e) {
      log_.repeat("calibration samples", std::string("cannot save: ") + e.what(), spdlog::level::err);
    }
  }

  // Fieldbus thread: queue the encoder values with their arrival time; the
  // cycle times them by the PLC's scan line (encoder_clock.hpp).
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
    EncoderReading r;
    r.rx_time_s = static_cast<double>(w.rx_time_ns) * 1e-9;
    r.joints = {t1.value, d2.value, t3.value};
    r.counter = static_cast<std::uint32_t>(c.code);
    if (has_encoder_time_) {
      const plc::Decoded et = snap.get(names::encoder_time);
      if (et.valid()) r.plc_time_s = et.value;
    }
    std::lock_guard lock(encoder_mutex_);
    encoder_queue_.push_back(r);
  }

  ServiceConfig cfg_;
  ModelStore store_;
  StateLog log_;
  std::shared_ptr<const plc::RegisterMap> map_;
  std::unique_ptr<plc::RegisterImage> image_;
  std::vector<std::unique_ptr<Transport>> transports_;
  Notifier notifier_;
  std::unique_ptr<FrameSource> camera_;
  std::optional<drivers::camera::AutoExposure> exposure_;
  std::unique_ptr<PipeLocator> pipes_;
  std::unique_ptr<LedLocator> leds_;
  std::unique_ptr<Cycle> cycle_;
  bool has_encoder_time_ = false;
  std::mutex encoder_mutex_;
  std::vector<EncoderReading> encoder_queue_;  // guarded by encoder_mutex_
  std::future<std::pair<std::uint64_t, vision::CalibrationOutcome>> solve_;
  // After store_ and the model it writes: destroyed first, so a stop during
  // an install waits for its writes to finish.
  std::optional<vision::StereoModel> install_model_;
  std::future<std::string> install_;
  std::shared_ptr<const vision::StereoConsistencyCheck> scene_check_;  // of the active model; null: off
  std::uint64_t scene_generation_ = 0;  // counts model activations
  std::future<std::pair<std::uint64_t, vision::StereoConsistency>> scene_;
  std::future<std::unique_ptr<PipeLocator>> locator_build_;  // the pipe locator for another size
  double locator_build_m_ = 0.0;
  std::uint64_t locator_build_generation_ = 0;  // scene_generation_ (the model) it was started with
  double next_scene_s_ = 0.0;
  LoopStats stats_;
  std::unique_ptr<WebFeed> web_;  // the operator page; after image_, which it reads
};

}  // namespace

// The loop's working set is allocated again every frame (band points,
// candidates, the frame pair) and the web threads' answers beside it. With
// glibc's defaults the freed top of a heap goes back to the kernel and large
// blocks are mmap'ed and unmapped, so the next frame takes its memory back
// in page faults, and an unmap interrupts the other core to flush its TLB.
// With four pages open that was about 450 page faults a second, 40 with
// these settings (perf stat, 8 s). Blocks under 4 MB come from the heap, and
// up to 32 MB of free heap top stays mapped: the box's resident size then
// stays at its peak working set instead of shrinking between frames.
void keep_heap_mapped() {
  ::mallopt(M_MMAP_THRESHOLD, 4 << 20);
  ::mallopt(M_TRIM_THRESHOLD, 32 << 20);
}

int run_service(const RunOptions& options, const std::atomic<bool>& stop) {
  keep_heap_mapped();
  ServiceConfig cfg = load_service_config(options.config_file);
  configure_logging(cfg.logging.level);
  Runner r(options, std::move(cfg));
  return r.run(stop);
}

}  // namespace tdh::service
