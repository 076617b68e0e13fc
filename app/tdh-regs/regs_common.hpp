#pragma once
// What every Modbus subcommand of tdh-regs shares: finding the register map,
// --tcp/--rtu options, connecting (and comparing the box's map_version with
// the local map), reading whole blocks and rendering decoded values.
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

// Where the map is looked for when --map is not given, in this order: the
// environment variable, the source tree or a copy next to the engineer's
// work (relative to the current directory), the Debian package's conffile.
inline constexpr const char* kMapEnv = "TDH_REGISTER_MAP";
inline constexpr const char* kLocalMap = "config/register_map.yaml";
inline constexpr const char* kSystemMap = "/etc/tdh-vision/register_map.yaml";

struct MapChoice {
  std::string path;                 // the file to load; empty when none was found
  std::string origin;               // "--map", "$TDH_REGISTER_MAP", "./config/register_map.yaml", ...
  std::vector<std::string> tried;   // one line per place looked at, with what was there
};
// The search order: --map (taken as given, no fallback), $TDH_REGISTER_MAP,
// ./config/register_map.yaml, /etc/tdh-vision/register_map.yaml. `given` is
// --map ("" when not given).
MapChoice find_map(const std::string& given);
// find_map, then load. Prints what went wrong (every path tried when none was
// found, or the file's own error) and returns nullptr: exit 2. With verbose,
// says which file it used and why.
std::shared_ptr<const plc::RegisterMap> load_map(const std::string& given, bool verbose, const std::string& tool);

struct LinkOptions {
  std::string map_file;  // --map; empty: the search order
  bool verbose = false;
  bool force = false;    // write although the box's map_version differs
  std::string tcp;       // HOST:PORT
  std::string rtu;       // serial device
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

// The box named by the options, as it appears in messages ("127.0.0.1:1502", "/dev/ttyUSB0").
std::string peer_text(const LinkOptions& o);

// The box's map_version against the local map's version.
struct MapVersionCheck {
  bool checked = false;           // the local map has a map_version entry to compare
  bool read_ok = false;           // the box answered the read
  bool valid = false;             // ... with a valid code
  std::uint16_t box = 0;
  std::uint16_t local = 0;
  std::string error;              // why it could not be read
  bool match() const { return !checked || (read_ok && valid && box == local); }
  // The warning in words ("" when they match).
  std::string warning(const std::string& peer, const std::string& map_file) const;
};
MapVersionCheck check_map_version(drivers::modbus::Client& c, const plc::RegisterMap& map);

struct Connection {
  drivers::modbus::Client client;
  MapVersionCheck version;
};
// Connects and reads map_version; nullopt with `error` set when the box
// cannot be reached.
std::optional<Connection> open_connection(const LinkOptions& o, const plc::RegisterMap& map, std::string& error);
// The same, and says so on stderr: the error (exit 1), or a warning in words
// when the box's map_version differs from the local map's.
std::optional<Connection> connect_or_report(const LinkOptions& o, const plc::RegisterMap& map);

// Reads a whole block in one request (one consistent snapshot).
drivers::modbus::Status read_block(drivers::modbus::Client& c, const plc::RegisterMap& map, plc::Block b,
                                   std::vector<std::uint16_t>& words);
// Decodes one entry from its block's words (words[0] = address 0).
plc::Decoded decode_in(const plc::Entry& e, const std::vector<std::uint16_t>& block_words);

// The raw code in hex, and the JSON object of an entry (its text is
// plc::value_text: at its resolution, enum names, bit fields as their code).
std::string raw_text(const plc::Entry& e, const plc::Decoded& d);
nlohmann::json value_json(const plc::Entry& e, const plc::Decoded& d);
// The value as a JSON number at its resolution (null when invalid).
nlohmann::json number_json(const plc::Entry& e, const plc::Decoded& d);

// Resolves a NAME or an address: "12" (input, 0-based), "300013", "400006"
// (Modicon), "h5" (holding, 0-based). nullptr if nothing maps there.
const plc::Entry* resolve(const plc::RegisterMap& map, const std::string& token);

// Whether stdout is a terminal (colour and redraws only then).
bool stdout_is_tty();

}  // namespace tdh::regs
