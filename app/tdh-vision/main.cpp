// tdh-vision: the vision box's service and its offline subcommands.
#include "subcommand.hpp"

#include <algorithm>
#include <exception>
#include <iostream>

namespace tdh::app {
std::vector<SubcommandEntry>& subcommand_registry() {
  static std::vector<SubcommandEntry> registry;
  return registry;
}
}  // namespace tdh::app

int main(int argc, char** argv) {
  using namespace tdh::app;
  CLI::App app{"TDH Vision: stereo pipe localisation for the top deck handler"};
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
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitUsage;
  }
  for (auto& [sub, run] : runs) {
    if (sub->parsed()) {
      try {
        return run();
      } catch (const std::exception& e) {
        std::cerr << "tdh-vision " << sub->get_name() << ": " << e.what() << "\n";
        return kExitUsage;
      }
    }
  }
  return kExitUsage;
}
