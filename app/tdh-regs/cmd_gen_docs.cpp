// `tdh-regs gen-docs --map config/register_map.yaml --out docs/`: writes
// register_map.md and register_tags.csv from the map.
#include "regs_common.hpp"
#include "subcommand.hpp"
#include "tdh/config/atomic_file.hpp"
#include "tdh/plc/docgen.hpp"

#include <filesystem>
#include <iostream>

namespace {

using namespace tdh;

struct GenOptions {
  regs::LinkOptions link;
  std::string out = "docs";
};

int run_gen(const GenOptions& o) {
  auto map = regs::load_map_or_report(o.link);
  if (!map) return app::kExitUsage;
  std::filesystem::create_directories(o.out);
  const auto md = (std::filesystem::path(o.out) / "register_map.md").string();
  const auto csv = (std::filesystem::path(o.out) / "register_tags.csv").string();
  config::write_file_atomic(md, plc::render_register_map_markdown(*map));
  config::write_file_atomic(csv, plc::render_register_tags_csv(*map));
  std::cout << "wrote " << md << " and " << csv << "\n";
  return app::kExitOk;
}

const app::Subcommand reg{"gen-docs", "Generate docs/register_map.md and docs/register_tags.csv from the map",
                          [](CLI::App& sub) {
                            auto o = std::make_shared<GenOptions>();
                            regs::add_map_option(sub, o->link);
                            sub.add_option("--out", o->out, "Output directory")->capture_default_str();
                            return [o] { return run_gen(*o); };
                          }};

}  // namespace
