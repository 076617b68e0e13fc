// tdh-simplc: the soft PLC, the motion controller, the encoders and the
// simulated world in one process (thesis Figure 2-1 / Appendix A: the PLC
// polls the vision box, passes the joint set-points to the motion controller
// and runs the pipe-handling programs).
//
//   tdh-simplc --scenario config/scenarios/default.yaml --vision tcp://127.0.0.1:1502|rtu:/dev/ttyX|can:vcan0
//              --program tripout|calibrate|reference|idle|jog [--duration S] [--seed N]
//              [--truth-log FILE.csv|.jsonl] [--pipes N] [--jog T1_DEG,D2_M,T3_DEG]
//              [--camera-shm NAME [--fps N]]
//              [--camera gige [--gige-left ADDR] [--gige-right ADDR] [--gige-serials L,R]]
//              [--confirm-cameras] [--pipe-diameter M] [--pipe-diameter-at S:M ...] [--hang-pipe]
//
// --camera-shm renders the world at each camera tick into the shared-memory
// ring NAME (sim_plc/feed CameraFeed), which the vision box reads as its
// cameras (camera: {type: shm, name: NAME}); without it nothing is rendered.
// --camera gige serves the renders as two GigE Vision cameras (Aravis' fake
// camera, sim_plc/feed GigeStereoFeed) on --gige-left / --gige-right
// (127.0.0.1 and 127.0.0.2; the second address must be on an interface, as
// in a test's network namespace), serials TDHSIM-L / TDHSIM-R: each image is
// rendered from the world at the instant the camera takes it, on its
// software trigger or free-running, as the box set it. --confirm-cameras is
// the operator's "camera replaced" button: while the box reports
// CAMERA_PAIR_CHANGED the PLC sends CONFIRM_CAMERAS once, beside any program.
// --pipe-diameter M writes the job's pipe size (holding pipe_diameter, metres)
// once connected, --pipe-diameter-at S:M a new size S seconds after start, as
// a PLC does when the job changes; a size the box refuses is logged with its
// exception (03 outside the contract's range). --hang-pipe (idle, jog): the
// elevator presents a pipe at the start and holds it there, as when an
// operator aims and focuses the cameras on a hanging pipe (the trip-out
// presents its own pipes).
//
// Exit codes: 0 ok (program finished, or --duration elapsed without a failure);
// 1 the vision box is unreachable at start or the link stayed lost for
// plc.link.link_lost_abort_s while the program needed it; 2 bad input
// (command line, scenario, register map); 3 the program failed (grab missed
// max_attempts times, calibration failed or rejected).
#include "tdh/config/config_error.hpp"
#include "tdh/plc/can_map.hpp"
#include "tdh/plc/handshake.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/plc/contract_io.hpp"
#include "tdh/sim/plc/fieldbus.hpp"
#include "tdh/sim/plc/scan_clock.hpp"
#include "tdh/sim/plc/soft_plc.hpp"
#include "tdh/sim/plc/truth_log.hpp"
#include "tdh/sim/scenario_plc.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/sim/world_state.hpp"
#ifdef TDH_SIMPLC_CAMERA_FEED
#include "tdh/sim/feed/camera_feed.hpp"
#include "tdh/sim/feed/gige_camera.hpp"
#endif

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <random>
#include <optional>
#include <sstream>
#include <string>
#include <vector>
#include <unistd.h>

namespace {

using namespace tdh::sim;
using namespace tdh::sim::plc;

constexpr int kExitOk = 0;
constexpr int kExitLink = 1;
constexpr int kExitBadInput = 2;
constexpr int kExitProgramFailed = 3;
constexpr double kDeg = M_PI / 180.0;

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

struct Options {
  std::string scenario;
  std::string vision = "tcp://127.0.0.1:1502";
  std::string program = "idle";
  std::string register_map = "config/register_map.yaml";
  double duration_s = 0.0;
  std::optional<unsigned> seed;
  std::string truth_log;
  int pipes = 0;
  std::string jog;
  double status_period_s = 1.0;
  std::string log_level = "info";
  std::string camera_shm;  // empty: no rendering
  double fps = 0.0;        // 0: the scenario's camera_feed.frame_rate_hz
  std::string camera;      // "gige": two GigE Vision cameras; "shm" or empty: --camera-shm
  std::string gige_left = "127.0.0.1", gige_right = "127.0.0.2";
  std::string gige_serials = "TDHSIM-L,TDHSIM-R";
  // Fault injection for the commissioning tests (seconds after start; < 0 never).
  std::string stop_camera_at;         // "S[:left|right]": the feed (or one camera) dies S s after start
  std::vector<std::string> knock_camera_at;  // "S:left|right:TILT,PAN,ROLL" (deg), each once
  double freeze_heartbeat_at_s = -1.0;  // the PLC heartbeat stops changing, as a PLC task that hangs
  std::string faults;  // faults commanded while running (FaultScript)
  bool confirm_cameras = false;  // send CONFIRM_CAMERAS once the box reports CAMERA_PAIR_CHANGED
  std::optional<double> pipe_diameter_m;        // written from the start
  std::vector<std::string> pipe_diameter_at;    // "S:M": a new size S s after start
  bool hang_pipe = false;  // idle / jog: a pipe hangs in the elevator from the start
};

// Faults commanded while the soft PLC runs, for the fault-storm soak
// (bench/service/storm.sh): lines appended to a file, read from where the
// file ended when the soft PLC started, so a restarted PLC does not replay
// the old ones:
//   camera_drop S          the camera feed stops for S seconds, then starts again
//   heartbeat_pause S      the PLC heartbeat stops changing for S seconds
//   heartbeat_jitter S H   for S seconds the heartbeat holds still for random spans of up to H seconds
// Each is logged when applied, with its CLOCK_MONOTONIC time (the clock of
// the truth log), so the soak can time the stop that follows.
class FaultScript {
 public:
  explicit FaultScript(std::string file, unsigned seed) : file_(std::move(file)), rng_(seed) {
    std::ifstream in(file_, std::ios::ate);
    if (in) offset_ = in.tellg();
  }
  void poll(double t) {
    if (t < next_poll_s_) return;
    next_poll_s_ = t + 0.05;
    std::ifstream in(file_);
    if (!in) return;
    in.seekg(offset_);
    std::string line;
    while (std::getline(in, line)) {
      if (in.eof()) break;  // a line still being written: read it whole next time
      offset_ += static_cast<std::streamoff>(line.size() + 1);
      apply(line, t);
    }
  }
  bool camera_dropped(double t) const { return t < camera_until_s_; }
  // Whether the heartbeat holds still this scan.
  bool hold_heartbeat(double t) {
    if (t < pause_until_s_ || t < hold_until_s_) return true;
    if (t < jitter_until_s_ && std::uniform_real_distribution<double>(0.0, 1.0)(rng_) < 0.05) {
      hold_until_s_ = t + std::uniform_real_distribution<double>(0.0, jitter_max_s_)(rng_);
      return true;
    }
    return false;
  }

 private:
  void apply(const std::string& line, double t) {
    std::istringstream ss(line);
    std::string what;
    double a = 0.0, b = 0.0;
    ss >> what >> a;
    if (what == "camera_drop" && a > 0.0) {
      camera_until_s_ = t + a;
    } else if (what == "heartbeat_pause" && a > 0.0) {
      pause_until_s_ = t + a;
    } else if (what == "heartbeat_jitter" && a > 0.0 && (ss >> b) && b > 0.0) {
      jitter_until_s_ = t + a;
      jitter_max_s_ = b;
    } else {
      spdlog::error("fault injection: {}: cannot apply '{}'", file_, line);
      return;
    }
    spdlog::warn("fault injection: {} at t={:.3f}", line, t);
  }
  std::string file_;
  std::streamoff offset_ = 0;
  std::mt19937 rng_;
  double next_poll_s_ = 0.0, camera_until_s_ = 0.0, pause_until_s_ = 0.0, hold_until_s_ = 0.0,
         jitter_until_s_ = 0.0, jitter_max_s_ = 0.0;
};

std::optional<Joints> parse_jog(const std::string& s) {
  std::stringstream ss(s);
  double a = 0, b = 0, c = 0;
  char k1 = 0, k2 = 0;
  if (!(ss >> a >> k1 >> b >> k2 >> c) || k1 != ',' || k2 != ',' || !ss.eof()) return std::nullopt;
  return Joints{a * kDeg, b, c * kDeg};
}

std::string status_line(const SoftPlc& plc, const VisionLink& link, const WorldState& w, double t0_s) {
  const auto& r = plc.last();
  const auto& n = plc.counters();
  const Joints& q = w.true_joints;
  return fmt::format(
      "t={:7.2f}s {}:{:<11} motion={:<8} q=({:+6.1f}deg {:5.3f}m {:+6.1f}deg) grabs {}/{} racked {} stops {} "
      "link={} gate={} ctr={} reads ok/fail {}/{}",
      r.t_s - t0_s, plc.program().name(), plc.program().state_name(), to_string(r.motion_mode), q.theta1_rad / kDeg,
      q.d2_m, q.theta3_rad / kDeg, n.grabs_succeeded, n.grabs_attempted, n.pipes_racked, n.safety_stops,
      r.ctx.vision.link_ok ? "up" : "DOWN", r.ctx.gate.usable ? "ok" : to_string(r.ctx.gate.reason),
      r.ctx.vision.result_counter, link.stats().reads_ok, link.stats().reads_failed);
}

// --stop-camera-at S[:left|right] and --knock-camera-at S:left|right:TILT,PAN,ROLL.
struct CameraFault {
  double at_s = -1.0;
  int camera = -1;  // -1: the whole feed, 0 left, 1 right
  Vec3 deg = Vec3::Zero();
  bool done = false;
};

int parse_side(const std::string& s) {
  if (s == "left") return 0;
  if (s == "right") return 1;
  return -2;
}

std::optional<double> parse_seconds(const std::string& s) {
  try {
    std::size_t n = 0;
    const double v = std::stod(s, &n);
    if (n != s.size() || !std::isfinite(v) || v < 0.0) return std::nullopt;
    return v;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

std::optional<CameraFault> parse_stop_camera(const std::string& text, std::string& err) {
  CameraFault f;
  const auto colon = text.find(':');
  const auto t = parse_seconds(text.substr(0, colon));
  if (!t) {
    err = "--stop-camera-at: expected S[:left|right] with S >= 0 seconds, got '" + text + "'";
    return std::nullopt;
  }
  f.at_s = *t;
  if (colon != std::string::npos) {
    f.camera = parse_side(text.substr(colon + 1));
    if (f.camera < 0) {
      err = "--stop-camera-at: the camera is 'left' or 'right', got '" + text.substr(colon + 1) + "'";
      return std::nullopt;
    }
  }
  return f;
}

std::optional<CameraFault> parse_knock(const std::string& text, std::string& err) {
  const auto c1 = text.find(':'), c2 = c1 == std::string::npos ? c1 : text.find(':', c1 + 1);
  CameraFault f;
  const auto t = parse_seconds(text.substr(0, c1));
  if (c2 == std::string::npos || !t) {
    err = "--knock-camera-at: expected S:left|right:TILT,PAN,ROLL (seconds, degrees), got '" + text + "'";
    return std::nullopt;
  }
  f.at_s = *t;
  f.camera = parse_side(text.substr(c1 + 1, c2 - c1 - 1));
  if (f.camera < 0) {
    err = "--knock-camera-at: the camera is 'left' or 'right', got '" + text.substr(c1 + 1, c2 - c1 - 1) + "'";
    return std::nullopt;
  }
  std::stringstream ss(text.substr(c2 + 1));
  std::string item;
  int i = 0;
  while (std::getline(ss, item, ',')) {
    if (i >= 3) break;
    try {
      std::size_t n = 0;
      f.deg[i] = std::stod(item, &n);
      if (n != item.size() || !std::isfinite(f.deg[i])) i = 99;
    } catch (const std::exception&) {
      i = 99;
    }
    ++i;
  }
  if (i != 3 || f.deg.cwiseAbs().maxCoeff() > 10.0) {
    err = "--knock-camera-at: TILT,PAN,ROLL are three angles in degrees, each within 10, got '" + text.substr(c2 + 1) +
          "'";
    return std::nullopt;
  }
  return f;
}

int run(const Options& o) {
  // ---- inputs: every problem here is exit 2 with a message naming the file/key.
  World world;
  PipesScenario pipes;
  PlcSpec spec;
  RenderOptions render;
  std::shared_ptr<const tdh::plc::RegisterMap> map;
  try {
    world = load_world(o.scenario);
    pipes = load_pipes(o.scenario);
    spec = load_plc_spec(o.scenario, world);
    render = load_render_options(o.scenario);
    map = tdh::plc::load_register_map(o.register_map);
  } catch (const tdh::config::ConfigError& e) {
    spdlog::error("{}", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return kExitBadInput;
  }
  const unsigned seed = o.seed.value_or(world.seed);
  std::string err;
  const auto url = parse_vision_url(o.vision, &err);
  if (!url) {
    spdlog::error("{}", err);
    return kExitBadInput;
  }
  std::optional<Joints> jog;
  if (o.program == "jog") {
    jog = parse_jog(o.jog);
    if (!jog) {
      spdlog::error("--jog: expected THETA1_DEG,D2_M,THETA3_DEG, got '{}'", o.jog);
      return kExitBadInput;
    }
  }
  if (o.hang_pipe && o.program != "idle" && o.program != "jog") {
    spdlog::error("--hang-pipe: only for the idle and jog programs, not {} (the trip-out presents its own pipes)",
                  o.program);
    return kExitBadInput;
  }
  std::unique_ptr<TruthLog> truth;
  if (!o.truth_log.empty()) {
    try {
      truth = std::make_unique<TruthLog>(o.truth_log);
    } catch (const std::exception& e) {
      spdlog::error("{}", e.what());
      return kExitBadInput;
    }
  }

  std::optional<CameraFault> stop_camera;
  std::vector<CameraFault> knocks;
  if (!o.stop_camera_at.empty()) {
    stop_camera = parse_stop_camera(o.stop_camera_at, err);
    if (!stop_camera) {
      spdlog::error("{}", err);
      return kExitBadInput;
    }
  }
  for (const std::string& k : o.knock_camera_at) {
    auto f = parse_knock(k, err);
    if (!f) {
      spdlog::error("{}", err);
      return kExitBadInput;
    }
    knocks.push_back(*f);
  }
  if ((stop_camera && o.camera_shm.empty() && o.camera != "gige") || (!knocks.empty() && o.camera_shm.empty())) {
    spdlog::error("--stop-camera-at needs a camera feed (--camera-shm NAME or --camera gige), --knock-camera-at "
                  "the shared-memory one");
    return kExitBadInput;
  }

  // The job's pipe size over time: (seconds after start, metres).
  std::vector<std::pair<double, double>> sizes;
  if (o.pipe_diameter_m) sizes.emplace_back(0.0, *o.pipe_diameter_m);
  for (const std::string& a : o.pipe_diameter_at) {
    const auto colon = a.find(':');
    double at = 0.0, m = 0.0;
    std::size_t n1 = 0, n2 = 0;
    bool ok = colon != std::string::npos;
    try {
      if (ok) {
        at = std::stod(a.substr(0, colon), &n1);
        m = std::stod(a.substr(colon + 1), &n2);
        ok = n1 == colon && n2 == a.size() - colon - 1 && at >= 0.0 && std::isfinite(m) && m > 0.0;
      }
    } catch (const std::exception&) {
      ok = false;
    }
    if (!ok) {
      spdlog::error("--pipe-diameter-at: expected S:M (seconds after start >= 0, diameter in metres), got '{}'", a);
      return kExitBadInput;
    }
    sizes.emplace_back(at, m);
  }
  std::stable_sort(sizes.begin(), sizes.end(), [](const auto& x, const auto& y) { return x.first < y.first; });

  // ---- the link: unreachable is exit 1, bounded by the connect timeout.
  auto codec = std::make_shared<const ContractCodec>(map, world.robot.geometry.limits);
  std::unique_ptr<VisionLink> link;
  try {
    std::shared_ptr<const tdh::plc::CanMap> can_map;
    if (url->kind == VisionUrl::Kind::can) can_map = tdh::plc::load_can_map(o.register_map, map);
    link = make_vision_link(*url, codec, {spec.link.connect_timeout_s, spec.link.response_timeout_s, 0.5}, can_map);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return kExitBadInput;
  }
  if (!link->open(&err)) {
    spdlog::error("{}", err);
    return kExitLink;
  }
  spdlog::info("vision link {} open; scenario '{}', program {}, scan {} ms, seed {}", link->describe(), world.name,
               o.program, spec.scan_period_s * 1000.0, seed);

  // ---- the program
  const Joints start = spec.tripout.ready;
  std::unique_ptr<Program> program;
  if (o.program == "tripout") {
    program = std::make_unique<TripoutProgram>(world.robot, spec.tripout, o.pipes);
  } else if (o.program == "calibrate") {
    program = std::make_unique<CalibrationProgram>(world.robot, world.sweep, spec.calibration, spec.tripout.ready);
  } else if (o.program == "reference") {
    // The taught poses are the survey's (tdh-calib synth's reference.csv).
    program = std::make_unique<ReferenceProgram>(reference_poses(world.sweep), spec.calibration, spec.tripout.ready);
  } else {
    if (jog) jog = MotionController(world.robot, start).clamp(*jog);
    program = std::make_unique<IdleProgram>(jog, spec.jog_speed_fraction);
  }

  const double t0 = monotonic_now_s();
  SoftPlc plc(world, pipes, spec, std::move(program), start, seed, t0);
  if (o.hang_pipe) plc.plant().present_next_pipe(t0);
  WorldTimeline timeline;
#ifdef TDH_SIMPLC_CAMERA_FEED
  // Declared after the timeline it reads, so it stops before the timeline goes.
  std::unique_ptr<feed::CameraFeed> camera;
  const double fps = o.fps > 0.0 ? o.fps : spec.camera_frame_rate_hz;
  auto start_camera = [&]() {
    camera = std::make_unique<feed::CameraFeed>(world, render, o.camera_shm, fps, seed);
    std::string cam_err;
    if (!camera->start([&timeline](double t_s) { return timeline.at(t_s); }, &cam_err)) {
      spdlog::error("camera feed {}: {}", o.camera_shm, cam_err);
      return false;
    }
    spdlog::info("camera feed: {} at {:.1f} fps", o.camera_shm, fps);
    return true;
  };
  if (!o.camera_shm.empty() && !start_camera()) return kExitBadInput;
  // The GigE Vision pair: powered up with their defaults; the box sets them.
  std::unique_ptr<feed::GigeStereoFeed> gige;
  auto start_gige = [&]() {
    feed::GigeStereoFeedConfig gc;
    gc.left_address = o.gige_left;
    gc.right_address = o.gige_right;
    const auto comma = o.gige_serials.find(',');
    gc.left_serial = o.gige_serials.substr(0, comma);
    gc.right_serial = o.gige_serials.substr(comma + 1);
    gige = std::make_unique<feed::GigeStereoFeed>(world, render, seed, gc);
    std::string err;
    if (!gige->start([&timeline](double t_s) { return timeline.at(t_s); }, &err)) {
      spdlog::error("--camera gige: {}", err);
      gige.reset();
      return false;
    }
    spdlog::info("GigE Vision cameras: {} on {}, {} on {}", gc.left_serial, gc.left_address, gc.right_serial,
                 gc.right_address);
    return true;
  };
  if (o.camera == "gige" && !start_gige()) return kExitBadInput;
#else
  if (!o.camera_shm.empty() || o.camera == "gige") {
    spdlog::error("--camera-shm / --camera gige: tdh-simplc was built without the camera feed (drivers/camera)");
    return kExitBadInput;
  }
#endif
  ScanClock clock(spec.scan_period_s, t0 + spec.scan_period_s);
  // The first write already carries the real encoder values, not zeros.
  PlcOutputs out;
  out.encoder = start;
  const bool tty = isatty(STDOUT_FILENO) != 0;
  double next_status_s = t0;
  int exit_code = kExitOk;
  std::uint64_t overruns_logged = 0;
  std::optional<std::uint16_t> frozen_heartbeat;
  std::optional<FaultScript> faults;
  if (!o.faults.empty()) faults.emplace(o.faults, seed);
  int held_heartbeat = -1;  // the value the fault script holds, -1 while it holds none
  [[maybe_unused]] bool camera_dropped = false;  // by the fault script, to be started again
  // --confirm-cameras: 0 waiting for CAMERA_PAIR_CHANGED, 1 sent, 2 answered.
  int confirm_state = 0;
  constexpr std::uint16_t kConfirmSeq = 40000;  // apart from the programs' own sequence numbers
  constexpr std::uint16_t kCameraPairChanged = static_cast<std::uint16_t>(tdh::plc::FaultCode::camera_pair_changed);

  while (!g_stop) {
    clock.begin_work();
    std::vector<std::string> injected;  // the faults injected in this scan, for the truth log
    const double t = monotonic_now_s();
    const VisionInput in = link->exchange(t, out);
    out = plc.scan(t, in, clock.deadline_s());
    for (const auto& [at, m] : sizes) {
      if (t - t0 >= at) out.pipe_diameter_m = m;
    }
    if (o.confirm_cameras && confirm_state == 0 && in.link_ok && in.plc_link_ok && in.fault_code == kCameraPairChanged) {
      spdlog::warn("the vision box reports CAMERA_PAIR_CHANGED: command CONFIRM_CAMERAS seq {}", kConfirmSeq);
      confirm_state = 1;
    }
    if (confirm_state == 1) {
      // Held until the box answers; the program's own command waits meanwhile.
      out.command = VisionCommand::confirm_cameras;
      out.command_seq = kConfirmSeq;
      if (in.link_ok && in.cmd_ack_seq == kConfirmSeq && in.cmd_ack_command == VisionCommand::confirm_cameras &&
          (in.cmd_state == CommandState::completed || in.cmd_state == CommandState::failed ||
           in.cmd_state == CommandState::refused)) {
        confirm_state = 2;
        if (in.cmd_state == CommandState::completed) {
          spdlog::info("CONFIRM_CAMERAS completed: the box keeps its model for the cameras fitted");
        } else {
          spdlog::error("CONFIRM_CAMERAS {} (fault_code {})", to_string(in.cmd_state), in.fault_code);
          exit_code = kExitProgramFailed;
          break;
        }
      }
    }
    if (o.freeze_heartbeat_at_s >= 0.0 && t - t0 >= o.freeze_heartbeat_at_s) {
      if (!frozen_heartbeat) {
        frozen_heartbeat = out.plc_heartbeat;
        spdlog::warn("fault injection: PLC heartbeat frozen at {}", *frozen_heartbeat);
        injected.push_back("fault:heartbeat_freeze");
      }
      out.plc_heartbeat = *frozen_heartbeat;
    }
    if (faults) {
      faults->poll(t);
      if (faults->hold_heartbeat(t)) {
        if (held_heartbeat < 0) held_heartbeat = out.plc_heartbeat;
        out.plc_heartbeat = static_cast<std::uint16_t>(held_heartbeat);
      } else {
        held_heartbeat = -1;
      }
    }
#ifdef TDH_SIMPLC_CAMERA_FEED
    if (faults && !o.camera_shm.empty()) {
      if (camera && faults->camera_dropped(t)) {
        camera->stop();
        camera.reset();
        camera_dropped = true;
      } else if (camera_dropped && !faults->camera_dropped(t)) {
        camera_dropped = false;
        if (!start_camera()) {
          exit_code = kExitBadInput;
          break;
        }
      }
    }
    if (faults && gige && faults->camera_dropped(t) && gige->running()) {
      gige->stop();  // unplugged; back with their defaults, as after a power cycle
      camera_dropped = true;
    } else if (gige && camera_dropped && !faults->camera_dropped(t)) {
      camera_dropped = false;
      if (!start_gige()) {
        exit_code = kExitBadInput;
        break;
      }
    }
    if (gige && stop_camera && !stop_camera->done && t - t0 >= stop_camera->at_s) {
      stop_camera->done = true;
      if (stop_camera->camera < 0) {
        gige->stop();
        spdlog::warn("fault injection: GigE Vision cameras stopped");
        injected.push_back("fault:camera_stop");
      } else {
        // One camera unplugged: the other goes on.
        gige->power(stop_camera->camera, false);
        injected.push_back(stop_camera->camera == 0 ? "fault:camera_stop:left" : "fault:camera_stop:right");
        spdlog::warn("fault injection: {} GigE Vision camera stopped", stop_camera->camera == 0 ? "left" : "right");
      }
    }
    if (camera && stop_camera && !stop_camera->done && t - t0 >= stop_camera->at_s) {
      stop_camera->done = true;
      if (stop_camera->camera < 0) {
        camera->stop();
        camera.reset();
        spdlog::warn("fault injection: camera feed stopped");
        injected.push_back("fault:camera_stop");
      } else {
        injected.push_back(stop_camera->camera == 0 ? "fault:camera_stop:left" : "fault:camera_stop:right");
        camera->fail_camera(stop_camera->camera);
        spdlog::warn("fault injection: {} camera failed", stop_camera->camera == 0 ? "left" : "right");
      }
    }
    for (CameraFault& k : knocks) {
      if (!camera || k.done || t - t0 < k.at_s) continue;
      k.done = true;
      camera->knock(k.camera, k.deg);
      injected.push_back(fmt::format("fault:knock:{}:{:g},{:g},{:g}", k.camera == 0 ? "left" : "right", k.deg.x(),
                                     k.deg.y(), k.deg.z()));
      spdlog::warn("fault injection: {} camera knocked by tilt {:.2f}, pan {:.2f}, roll {:.2f} deg",
                   k.camera == 0 ? "left" : "right", k.deg.x(), k.deg.y(), k.deg.z());
    }
#endif
    const WorldState w = plc.world_state();
    timeline.push(w);
    if (truth) truth->write(plc, w, injected);

    if (t >= next_status_s) {
      const std::string line = status_line(plc, *link, w, t0);
      if (tty) {
        std::printf("\r%s\033[K", line.c_str());
      } else {
        std::printf("%s\n", line.c_str());
      }
      std::fflush(stdout);
      next_status_s = t + (tty ? 0.1 : o.status_period_s);
    }

    if (plc.program().status() == ProgramStatus::finished) break;
    if (plc.program().status() == ProgramStatus::failed) {
      exit_code = kExitProgramFailed;
      break;
    }
    const double down_since = plc.supervisor().link_down_since_s();
    if (plc.needs_vision() && down_since >= 0.0 && t - down_since > spec.link.link_lost_abort_s) {
      spdlog::error("vision link {} lost for {:.1f} s ({}); stopping", link->describe(), t - down_since,
                    link->stats().last_error);
      exit_code = kExitLink;
      break;
    }
    if (o.duration_s > 0.0 && t - t0 >= o.duration_s) break;
    if (clock.end_and_wait()) {
      // One line per overrun, but never flood the log.
      if (clock.timing().overruns <= 10 || clock.timing().overruns % 100 == 0) {
        spdlog::warn("scan overrun #{} (scan {} took {:.2f} ms of {:.1f} ms)", clock.timing().overruns,
                     clock.timing().scans, clock.timing().max_work_s * 1000.0, spec.scan_period_s * 1000.0);
      }
      overruns_logged = clock.timing().overruns;
    }
  }
  // The robot is brought to rest before the process ends (the truth log shows it).
  if (truth) truth->flush();
  if (tty) std::printf("\n");
  const auto& n = plc.counters();
  const auto& tm = clock.timing();
  std::printf(
      "summary: program %s state %s; grabs attempted %d, succeeded %d; pipes racked %d; safety stops %d; scans %llu, "
      "overruns %llu, scan cpu mean %.3f ms max %.3f ms; link reads ok %llu failed %llu; exit %d\n",
      plc.program().name(), plc.program().state_name(), n.grabs_attempted, n.grabs_succeeded, n.pipes_racked,
      n.safety_stops, static_cast<unsigned long long>(tm.scans), static_cast<unsigned long long>(tm.overruns),
      tm.scans ? tm.cpu_total_s / static_cast<double>(tm.scans) * 1000.0 : 0.0, tm.cpu_max_s * 1000.0,
      static_cast<unsigned long long>(link->stats().reads_ok), static_cast<unsigned long long>(link->stats().reads_failed),
      exit_code);
  (void)overruns_logged;
#ifdef TDH_SIMPLC_CAMERA_FEED
  if (gige) {
    const feed::GigeStereoFeedStats gs = gige->stats();
    std::printf("gige cameras: captures %llu, images left %llu right %llu, without state %llu, render max %.2f ms\n",
                static_cast<unsigned long long>(gs.captures), static_cast<unsigned long long>(gs.images[0]),
                static_cast<unsigned long long>(gs.images[1]), static_cast<unsigned long long>(gs.no_state),
                gs.max_render_s * 1000.0);
  }
  if (camera) {
    const feed::CameraFeedStats cs = camera->stats();
    std::printf("camera: frames %llu, overruns %llu, ticks without state %llu, render max %.2f ms\n",
                static_cast<unsigned long long>(cs.frames_written), static_cast<unsigned long long>(cs.overruns),
                static_cast<unsigned long long>(cs.no_state), cs.max_render_s * 1000.0);
  }
#endif
  if (plc.program().status() == ProgramStatus::failed) {
    std::printf("program failed: %s\n", plc.program().failure().c_str());
  }
  std::fflush(stdout);
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"tdh-simplc: soft PLC, motion controller, encoders and simulated world for the TDH vision box"};
  app.add_option("--scenario", o.scenario, "Scenario YAML (config/scenarios/*.yaml)")->required()->check(CLI::ExistingFile);
  app.add_option("--vision", o.vision, "Vision box: tcp://HOST:PORT, rtu:/dev/ttyX?baud=115200 or can:IFACE")->capture_default_str();
  app.add_option("--program", o.program, "PLC program")
      ->check(CLI::IsMember({"tripout", "calibrate", "reference", "idle", "jog"}))
      ->capture_default_str();
  app.add_option("--register-map", o.register_map, "Register map YAML")->check(CLI::ExistingFile)->capture_default_str();
  app.add_option("--duration", o.duration_s, "Stop after S seconds (0: until the program ends or Ctrl-C)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--seed", o.seed, "Random seed (default: the scenario's)");
  app.add_option("--truth-log", o.truth_log, "Truth log FILE.csv or FILE.jsonl");
  app.add_option("--pipes", o.pipes, "Trip-out: stop after racking N pipes (0: no limit)")->check(CLI::NonNegativeNumber);
  app.add_option("--jog", o.jog, "Jog target THETA1_DEG,D2_M,THETA3_DEG (with --program jog)");
  app.add_option("--status-period", o.status_period_s, "Status line period when stdout is not a terminal (s)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--camera-shm", o.camera_shm, "Render the cameras into shared-memory ring NAME (default: none)");
  app.add_option("--fps", o.fps, "Camera frame rate (default: the scenario's camera_feed.frame_rate_hz)")
      ->check(CLI::Range(0.5, 200.0));
  app.add_option("--camera", o.camera, "Cameras: shm (the ring of --camera-shm) or gige (two GigE Vision cameras)")
      ->check(CLI::IsMember({"shm", "gige"}));
  app.add_option("--gige-left", o.gige_left, "Address of the left GigE Vision camera")->capture_default_str();
  app.add_option("--gige-right", o.gige_right, "Address of the right GigE Vision camera")->capture_default_str();
  app.add_option("--gige-serials", o.gige_serials, "Serial numbers of the two cameras, LEFT,RIGHT")
      ->check([](const std::string& v) {
        const auto c = v.find(',');
        return c == std::string::npos || c == 0 || c + 1 == v.size() ? std::string("expected LEFT,RIGHT") : std::string();
      })
      ->capture_default_str();
  app.add_option("--stop-camera-at", o.stop_camera_at,
                 "Fault injection: S[:left|right]: stop the camera feed S seconds after start, or fail one "
                 "camera (black, flagged invalid) while the other goes on (the robot must stop)");
  app.add_option("--knock-camera-at", o.knock_camera_at,
                 "Fault injection: S:left|right:TILT,PAN,ROLL: turn that camera by those degrees about its own "
                 "x, y, z axes S seconds after start, as a shock does (repeatable)");
  app.add_option("--freeze-heartbeat-at", o.freeze_heartbeat_at_s,
                 "Fault injection: stop changing the PLC heartbeat S seconds after start (the robot must stop)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--faults", o.faults,
                 "Fault injection while running: lines appended to FILE (camera_drop S, heartbeat_pause S, "
                 "heartbeat_jitter S H), for bench/service/storm.sh");
  app.add_flag("--confirm-cameras", o.confirm_cameras,
               "Send CONFIRM_CAMERAS once when the vision box reports CAMERA_PAIR_CHANGED (the operator's word "
               "that the replaced cameras sit as the old ones did)");
  app.add_flag("--hang-pipe", o.hang_pipe,
               "idle, jog: a pipe hangs in the elevator from the start and stays (to aim the cameras at, or a still "
               "scene with a pipe to find); the trip-out presents its own pipes");
  app.add_option("--pipe-diameter", o.pipe_diameter_m,
                 "Write the job's pipe size M (metres; holding pipe_diameter) once connected, e.g. 0.0889")
      ->check(CLI::PositiveNumber);
  app.add_option("--pipe-diameter-at", o.pipe_diameter_at,
                 "S:M: write the pipe size M (metres) S seconds after start, as at a job change (repeatable)");
  app.add_option("--log-level", o.log_level, "spdlog level")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitBadInput;
  }
  if (o.camera == "shm" && o.camera_shm.empty()) {
    std::fprintf(stderr, "tdh-simplc: --camera shm needs --camera-shm NAME\n");
    return kExitBadInput;
  }
  if (o.camera == "gige" && !o.camera_shm.empty()) {
    std::fprintf(stderr, "tdh-simplc: --camera gige and --camera-shm are two camera feeds; choose one\n");
    return kExitBadInput;
  }
  spdlog::set_default_logger(spdlog::stderr_color_mt("simplc"));
  spdlog::set_level(spdlog::level::from_str(o.log_level));
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGPIPE, SIG_IGN);
  return run(o);
}
