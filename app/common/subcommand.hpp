#pragma once
// Subcommands of the multi-command tools (tdh-vision, tdh-regs, tdh-calib)
// register themselves from their own cmd_*.cpp file, so that each one
// (link-test, locate, leds, run, ...) lives in one place:
//
//   static const tdh::app::Subcommand reg{"locate", "Locate the pipe in a stereo pair",
//       [](CLI::App& sub) {
//         auto opts = std::make_shared<Options>();
//         sub.add_option("--model", opts->model)->required();
//         return [opts] { return run_locate(*opts); };   // exit status
//       }};
#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

namespace tdh::app {

// Exit statuses shared by every command line tool of the project.
inline constexpr int kExitOk = 0;
inline constexpr int kExitCommError = 1;  // a peer did not answer or the link failed
inline constexpr int kExitUsage = 2;      // bad usage, bad input file or failed validation

using SubcommandRun = std::function<int()>;
using SubcommandSetup = std::function<SubcommandRun(CLI::App&)>;

struct SubcommandEntry {
  std::string name;
  std::string description;
  SubcommandSetup setup;
};

inline std::vector<SubcommandEntry>& subcommand_registry() {
  static std::vector<SubcommandEntry> registry;
  return registry;
}

struct Subcommand {
  Subcommand(std::string name, std::string description, SubcommandSetup setup) {
    subcommand_registry().push_back({std::move(name), std::move(description), std::move(setup)});
  }
};

}  // namespace tdh::app
