#pragma once
// The main() of every multi-command tool: builds the CLI from the registered
// subcommands, parses, runs the chosen one and maps errors to exit statuses.
#include "subcommand.hpp"

#include <algorithm>
#include <exception>
#include <iostream>

namespace tdh::app {

inline int run_subcommands(const std::string& tool, const std::string& description, int argc, char** argv) {
  CLI::App app{description, tool};
  app.require_subcommand(1);
  auto& registry = subcommand_registry();
  std::sort(registry.begin(), registry.end(),
            [](const SubcommandEntry& a, const SubcommandEntry& b) { return a.name < b.name; });
  std::vector<std::pair<CLI::App*, SubcommandRun>> runs;
  for (auto& entry : registry) {
    CLI::App* sub = app.add_subcommand(entry.name, entry.description);
    runs.emplace_back(sub, entry.setup(*sub));
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitUsage;
  }
  for (auto& [sub, run] : runs) {
    if (sub->parsed()) {
      try {
        return run();
      } catch (const std::exception& e) {
        std::cerr << tool << " " << sub->get_name() << ": " << e.what() << "\n";
        return kExitUsage;
      }
    }
  }
  return kExitUsage;
}

}  // namespace tdh::app
