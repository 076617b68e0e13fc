// `tdh-vision link-test --config config/vision.yaml`: commissioning before
// the cameras. Serves the real register map on the configured fieldbuses
// with a synthetic, slowly moving grab point and live status, counts PLC
// heartbeats and acknowledges commands (a synthetic calibration runs through
// its phases), so an integrator proves the PLC program against the box.
// The servers, the handshake and the set-points are the service's own: the
// joint set-points are the TDH inverse kinematics of the synthetic grab
// point with the geometry of the config's `robot` section, written by
// service::write_setpoints (target_in_reach, and the invalid code instead of
// set-points the robot cannot reach).
#include "subcommand.hpp"
#include "tdh/plc/contract_config.hpp"
#include "tdh/plc/handshake.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/service/service_config.hpp"
#include "tdh/service/setpoints.hpp"
#include "tdh/service/transports.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <iostream>
#include <numbers>
#include <optional>
#include <thread>
#include <vector>

namespace {

using namespace tdh;
namespace n = plc::names;

struct LinkTestOptions {
  std::string config = "config/vision.yaml";
  int tcp_port = -1;
  std::string bind;
  std::string rtu_device;
  std::string can_iface;
  int baud = -1;
  std::string parity;
  int unit_id = -1;
  bool no_tcp = false;
  bool freeze = false;
  bool print_snapshot = false;
  double duration_s = 0.0;
  double result_period_s = 0.1;
  std::vector<double> scene_centre_m{0.0, 1.75};  // x0, y0 of the circle the grab point runs on
  double scene_radius_m = 0.2;
};

std::atomic<bool> g_stop{false};
void on_link_test_signal(int) { g_stop = true; }

// The synthetic scene: a grab point circling slowly in front of the robot
// (default centre x0 = 0, y0 = 1.75 m, radius 0.2 m, period 20 s) on the
// gripper plane z0 = h0, and a pipe axis swaying a little about vertical.
struct Synthetic {
  vision::Vec3 grab_m;
  vision::Vec3 axis;
};

Synthetic scene(double t, double h0_m, const LinkTestOptions& o) {
  const double w = 2.0 * std::numbers::pi / 20.0;
  Synthetic s;
  s.grab_m = {o.scene_centre_m[0] + o.scene_radius_m * std::sin(w * t),
              o.scene_centre_m[1] + o.scene_radius_m * std::cos(w * t), h0_m};
  const double sway = 0.02 * std::sin(0.5 * w * t);
  s.axis = {sway, 0.0, std::sqrt(1.0 - sway * sway)};
  return s;
}

struct CalibSim {
  plc::CalibPhase phase = plc::CalibPhase::idle;
  double samples = 0;
  double target = 200;
  double phase_start_s = 0;
  std::uint16_t seq = 0;  // CALIB_DONE in progress
  bool done_pending = false;
};

int run_link_test(const LinkTestOptions& o) {
  // The whole file exactly as `tdh-vision run` reads it (every section, unknown keys rejected).
  service::ServiceConfig cfg = service::load_service_config(o.config);
  const plc::ContractConfig& contract = cfg.contract;
  const service::RobotConfig& robot = cfg.robot;
  auto map = plc::load_register_map(contract.register_map_path);
  drivers::modbus::TcpServerConfig& tcp = cfg.fieldbus.tcp;
  drivers::modbus::RtuServerConfig& rtu = cfg.fieldbus.rtu;
  if (o.tcp_port >= 0) tcp.port = static_cast<std::uint16_t>(o.tcp_port);
  if (!o.bind.empty()) tcp.bind = o.bind;
  if (o.no_tcp) tcp.enabled = false;
  if (!o.rtu_device.empty()) {
    rtu.enabled = true;
    rtu.device = o.rtu_device;
  }
  if (o.baud > 0) rtu.baud = o.baud;
  if (!o.parity.empty()) rtu.parity = o.parity[0];
  if (o.unit_id > 0) rtu.unit_id = o.unit_id;
  drivers::can::CanBusConfig& can_cfg = cfg.fieldbus.can;
  if (!o.can_iface.empty()) {
    can_cfg.enabled = true;
    can_cfg.iface = o.can_iface;
  }

  plc::RegisterImage image(map);
  plc::Handshake hs(contract.handshake);
  auto transports = service::make_transports(cfg.fieldbus, image, map, contract.register_map_path);

  const auto t0 = std::chrono::steady_clock::now();
  auto clock_s = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  const double freeze_s = 12.5;  // --freeze: every time-dependent value as at t = 12.5 s
  auto now_s = [&] { return o.freeze ? freeze_s : clock_s(); };

  CalibSim cal;
  double h0_m = 0.0;
  std::optional<vision::IkStatus> last_ik;
  auto publish_result = [&](double t) {
    auto hold = image.holding();
    if (auto h = hold->get(n::gripper_height); h.valid()) h0_m = h.value;
    const Synthetic s = scene(t, h0_m, o);
    const vision::IkResult ik = service::solve_setpoints(robot, s.grab_m.head<2>());
    if (!last_ik || *last_ik != ik.status) {
      spdlog::info("link-test: grab point ({:.3f}, {:.3f}) m: inverse kinematics {}", s.grab_m.x(), s.grab_m.y(),
                   vision::to_string(ik.status));
      last_ik = ik.status;
    }
    // As the service: a grab point the robot cannot reach is not a valid result.
    hs.on_result(ik.ok(), t, t);
    image.update_input([&](plc::InputUpdate& u) {
      u.set_bit(n::status, n::bit_online, true);
      u.set_bit(n::status, n::bit_camera_left_ok, true);
      u.set_bit(n::status, n::bit_camera_right_ok, true);
      u.set_bit(n::status, n::bit_calibrated, true);
      u.set_bit(n::status, n::bit_fault, false);
      u.set(n::fault_code, 0);
      u.set(n::grab_x, s.grab_m.x());
      u.set(n::grab_y, s.grab_m.y());
      u.set(n::grab_z, s.grab_m.z());
      u.set("grab_x_f32", s.grab_m.x());
      u.set("grab_y_f32", s.grab_m.y());
      u.set("grab_z_f32", s.grab_m.z());
      service::write_setpoints(u, &ik);
      u.set(n::axis_x, s.axis.x());
      u.set(n::axis_y, s.axis.y());
      u.set(n::axis_z, s.axis.z());
      u.set(n::detection_quality, 0.93);
      u.set(n::stereo_points, 128);
      u.set(n::axis_fit_rms, 0.0008);
      u.set(n::capture_time, t);
      u.set(n::processing_latency, 0.0125);
      hs.write(u, t);
    });
  };

  auto handle_commands = [&](double t) {
    auto req = hs.on_holding(*image.holding(), t);
    if (req) {
      spdlog::info("link-test: command {} seq {} param {}", plc::to_string(req->command), req->seq, req->param);
      switch (req->command) {
        case plc::Command::calib_start:
          cal = CalibSim{};
          cal.phase = plc::CalibPhase::collecting;
          cal.target = req->param > 0 ? req->param : 200;
          cal.phase_start_s = t;
          hs.completed(req->seq);
          break;
        case plc::Command::calib_done:
          if (cal.phase != plc::CalibPhase::collecting) {
            hs.refuse(req->seq, plc::CommandError::not_allowed_now);
            break;
          }
          cal.phase = plc::CalibPhase::solving;
          cal.phase_start_s = t;
          cal.seq = req->seq;
          cal.done_pending = true;
          hs.executing(req->seq);
          break;
        case plc::Command::calib_accept:
        case plc::Command::calib_reject:
          if (cal.phase != plc::CalibPhase::awaiting_decision) {
            hs.refuse(req->seq, plc::CommandError::not_allowed_now);
            break;
          }
          cal.phase = req->command == plc::Command::calib_accept ? plc::CalibPhase::accepted : plc::CalibPhase::rejected;
          hs.completed(req->seq);
          break;
        case plc::Command::calib_abort:
          if (cal.done_pending) hs.failed(cal.seq, plc::CommandError::aborted);
          cal.done_pending = false;
          cal.phase = plc::CalibPhase::aborted;
          hs.completed(req->seq);
          break;
        case plc::Command::confirm_cameras:
        case plc::Command::calib_reference:
          // No cameras here, so no camera pair to confirm and no reference pose to record.
          hs.refuse(req->seq, plc::CommandError::not_allowed_now);
          break;
        case plc::Command::reset_faults:
        case plc::Command::none:
          hs.completed(req->seq);
          break;
      }
    }
    // The synthetic calibration: 20 samples/s while collecting, 1 s solving, 0.5 s testing.
    if (cal.phase == plc::CalibPhase::collecting) {
      cal.samples = std::min(cal.target, 20.0 * (t - cal.phase_start_s));
    } else if (cal.phase == plc::CalibPhase::solving && t - cal.phase_start_s > 1.0) {
      cal.phase = plc::CalibPhase::testing;
      cal.phase_start_s = t;
    } else if (cal.phase == plc::CalibPhase::testing && t - cal.phase_start_s > 0.5) {
      cal.phase = plc::CalibPhase::awaiting_decision;
      if (cal.done_pending) hs.completed(cal.seq);
      cal.done_pending = false;
    }
    const bool calibrating = cal.phase == plc::CalibPhase::collecting || cal.phase == plc::CalibPhase::solving ||
                             cal.phase == plc::CalibPhase::testing;
    image.update_input([&](plc::InputUpdate& u) {
      u.set_bit(n::status, n::bit_calibrating, calibrating);
      u.set_bit(n::status, n::bit_calibration_done, cal.phase == plc::CalibPhase::awaiting_decision);
      u.set(n::calib_phase, static_cast<double>(cal.phase));
      u.set(n::calib_samples, std::floor(cal.samples));
      u.set(n::calib_progress, 100.0 * cal.samples / cal.target);
      if (cal.phase == plc::CalibPhase::awaiting_decision || cal.phase == plc::CalibPhase::accepted) {
        u.set(n::accuracy_points, 40);
        u.set(n::accuracy_mae, 0.0042);
        u.set(n::accuracy_max, 0.0113);
        u.set(n::accuracy_rms, 0.0051);
      }
      hs.write(u, t);
    });
  };

  publish_result(now_s());
  handle_commands(now_s());
  // The transports as the service runs them (the CAN bridge sends the tx
  // frames of the map's can: section and writes received PLC frames into the
  // holding block).
  std::uint16_t tcp_port = 0;
  for (auto& t : transports) {
    t->start();
    if (t->tcp_port()) tcp_port = t->tcp_port();
    spdlog::info("link-test: {}", t->describe());
  }
  if (o.print_snapshot) {
    auto snap = image.input();
    nlohmann::json j;
    j["input_words"] = std::vector<std::uint16_t>(snap->words().begin(), snap->words().end());
    nlohmann::json values = nlohmann::json::object();
    for (plc::EntryId id : map->block_entries(plc::Block::input)) {
      auto d = snap->get(id);
      values[map->entry(id).name] = d.valid() ? nlohmann::json(d.value) : nlohmann::json(nullptr);
    }
    j["values"] = values;
    j["tcp_port"] = tcp_port;
    std::cout << j.dump() << std::endl;
  }
  spdlog::info("link-test: serving {} ({} input, {} holding registers){}", contract.register_map_path,
               map->input_size(), map->holding_size(), o.freeze ? ", values frozen" : "");

  std::signal(SIGINT, on_link_test_signal);
  std::signal(SIGTERM, on_link_test_signal);
  double next_result = clock_s() + o.result_period_s;
  double next_report = clock_s() + 1.0;
  std::uint32_t last_beats = 0;
  while (!g_stop) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const double wall = clock_s();
    if (o.duration_s > 0 && wall >= o.duration_s) break;
    const double t = now_s();
    if (!o.freeze && wall >= next_result) {
      publish_result(t);
      next_result += o.result_period_s;
    }
    handle_commands(t);
    if (wall >= next_report) {
      next_report += 1.0;
      const std::uint32_t beats = hs.heartbeats_seen();
      spdlog::info("link-test: PLC heartbeats {} (+{} in 1 s), plc_link_ok {}, results {}, last command seq {} {}",
                   beats, beats - last_beats, hs.plc_link_ok(t) ? "yes" : "NO", hs.result_counter(),
                   hs.current_command().seq, plc::to_string(hs.command_state()));
      last_beats = beats;
    }
  }
  for (auto& t : transports) t->stop();
  spdlog::info("link-test: stopped after {} PLC heartbeats", hs.heartbeats_seen());
  return app::kExitOk;
}

const app::Subcommand reg{
    "link-test", "Serve the register map with synthetic results to commission the PLC side", [](CLI::App& sub) {
      auto o = std::make_shared<LinkTestOptions>();
      sub.add_option("--config", o->config, "vision.yaml")->capture_default_str();
      sub.add_option("--tcp-port", o->tcp_port, "Override modbus_tcp.port");
      sub.add_option("--bind", o->bind, "Override modbus_tcp.bind");
      sub.add_flag("--no-tcp", o->no_tcp, "Do not serve Modbus TCP");
      sub.add_option("--rtu", o->rtu_device, "Serve Modbus RTU on this serial device");
      sub.add_option("--baud", o->baud, "Override modbus_rtu.baud");
      sub.add_option("--parity", o->parity, "Override modbus_rtu.parity")->check(CLI::IsMember({"N", "E", "O"}));
      sub.add_option("--unit", o->unit_id, "Override modbus_rtu.unit_id");
      sub.add_option("--can", o->can_iface, "Serve the CAN map on this SocketCAN interface (overrides can.iface)");
      sub.add_flag("--freeze", o->freeze, "Publish one fixed result (t = 12.5 s) and keep every value constant");
      sub.add_flag("--print-snapshot", o->print_snapshot, "Print the published input block as one JSON line");
      sub.add_option("--duration", o->duration_s, "Stop after this many seconds (0: until SIGINT/SIGTERM)");
      sub.add_option("--scene-centre", o->scene_centre_m, "x0,y0 (m) of the circle the synthetic grab point runs on")
          ->delimiter(',')
          ->expected(2)
          ->capture_default_str();
      sub.add_option("--scene-radius", o->scene_radius_m, "Radius (m) of that circle")
          ->check(CLI::Range(0.0, 5.0))
          ->capture_default_str();
      return [o] { return run_link_test(*o); };
    }};

}  // namespace
