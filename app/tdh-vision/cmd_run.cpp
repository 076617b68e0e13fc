// `tdh-vision run --config config/vision.yaml`: the headless service
// (app/service). SIGTERM and SIGINT stop it cleanly within a second.
#include "subcommand.hpp"

#include "tdh/config/config_error.hpp"
#include "tdh/service/service.hpp"

#include <atomic>
#include <csignal>
#include <iostream>
#include <memory>

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

struct RunOptions {
  std::string config = "config/vision.yaml";
  std::string model;
};

int run(const RunOptions& o) {
  struct sigaction sa{};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGTERM, &sa, nullptr);
  ::sigaction(SIGINT, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
  try {
    return tdh::service::run_service({o.config, o.model}, g_stop);
  } catch (const tdh::config::ConfigError& e) {
    std::cerr << "tdh-vision run: " << e.what() << "\n";
    return tdh::app::kExitUsage;
  }
}

const tdh::app::Subcommand reg{"run", "Run the vision service (headless; systemd unit tdh-vision.service)",
                               [](CLI::App& sub) {
                                 auto opts = std::make_shared<RunOptions>();
                                 sub.add_option("--config", opts->config, "vision.yaml")->capture_default_str();
                                 sub.add_option("--model", opts->model, "override model.path of the config");
                                 return [opts] { return run(*opts); };
                               }};

}  // namespace
