#pragma once
// What every Modbus subcommand of tdh-regs shares: --map, --tcp/--rtu
// options, connecting, reading whole blocks and rendering decoded values.
#include "tdh/drivers/modbus/client.hpp"
#include "tdh/plc/codec.hpp"
#include "tdh/plc/register_map.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace tdh::regs {

struct LinkOptions {
  std::string map_file = "config/register_map.yaml";
  std::string tcp;  // HOST:PORT
  std::string rtu;  // serial device
  int baud = 19200;
  std::string parity = "E";
  int stop_bits = 1;
  int unit_id = 1;
  double timeout_s = 1.0;
  bool json = false;
};

void add_map_option(CLI::App& sub, LinkOptions& o);
void add_link_options(CLI::App& sub, LinkOptions& o, bool with_json = true);

// Loads the map; prints the error and returns nullptr on failure (exit 2).
std::shared_ptr<const plc::RegisterMap> load_map_or_report(const LinkOptions& o);

// Connects; prints the error and returns nullopt on failure (exit 1).
std::optional<drivers::modbus::Client> connect_or_report(const LinkOptions& o);

// Reads a whole block in one request (one consistent snapshot).
drivers::modbus::Status read_block(drivers::modbus::Client& c, const plc::RegisterMap& map, plc::Block b,
                                   std::vector<std::uint16_t>& words);

// Human text of a decoded value: number, enum name, bit names, or INVALID(...).
std::string value_text(const plc::Entry& e, const plc::Decoded& d);
std::string raw_text(const plc::Entry& e, const plc::Decoded& d);
nlohmann::json value_json(const plc::Entry& e, const plc::Decoded& d);

// Resolves a NAME or an address: "12" (input, 0-based), "300013", "400006"
// (Modicon), "h5" (holding, 0-based). nullptr if nothing maps there.
const plc::Entry* resolve(const plc::RegisterMap& map, const std::string& token);

}  // namespace tdh::regs
