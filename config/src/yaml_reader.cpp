#include "tdh/config/yaml_reader.hpp"

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <sstream>

namespace tdh::config {

namespace {
std::string mark_line(const YAML::Mark& mark) {
  return mark.line >= 0 ? "line " + std::to_string(mark.line + 1) : std::string{};
}
}  // namespace

YamlReader YamlReader::load_file(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw ConfigError(file, "", "cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return load_string(ss.str(), file);
}

YamlReader YamlReader::load_string(const std::string& text, const std::string& name) {
  try {
    YAML::Node root = YAML::Load(text);
    if (!root.IsMap()) throw ConfigError(name, "", "expected a YAML mapping at the top level");
    return YamlReader(root, name);
  } catch (const YAML::Exception& e) {
    throw ConfigError(name, mark_line(e.mark), "YAML syntax error: " + e.msg);
  }
}

bool YamlReader::has(const std::string& key) const {
  // A scalar or a list where a mapping belongs is an error, not an empty
  // mapping: `logging: debug` must not start on the defaults.
  if (!node_.IsMap()) fail("", "expected a mapping of keys");
  // One lookup: yaml-cpp finds a key by comparing it with every key of the
  // mapping in turn.
  const YAML::Node n = node_[key];
  return n.IsDefined() && !n.IsNull();
}

YAML::Node YamlReader::at(const std::string& key) const {
  if (!node_.IsMap()) fail("", "expected a mapping");
  YAML::Node n = node_[key];
  if (!n.IsDefined() || n.IsNull()) fail(key, "missing required key");
  return n;
}

void YamlReader::fail(const std::string& key, const std::string& what) const {
  throw ConfigError(file_, key.empty() ? path_ : key_path(key), what);
}

YamlReader YamlReader::child(const std::string& key) const { return YamlReader(at(key), file_, key_path(key)); }

std::optional<YamlReader> YamlReader::optional_child(const std::string& key) const {
  if (!has(key)) return std::nullopt;
  return child(key);
}

YamlReader YamlReader::section(const std::string& key) const {
  YamlReader c = child(key);
  if (!c.node().IsMap()) c.fail("", "expected a mapping of keys, got " + std::string(c.node().IsSequence() ? "a list" : "'" + c.node().Scalar() + "'"));
  return c;
}

std::optional<YamlReader> YamlReader::optional_section(const std::string& key) const {
  if (!has(key)) return std::nullopt;
  return section(key);
}

std::vector<YamlReader> YamlReader::sequence(const std::string& key) const {
  YAML::Node n = at(key);
  if (!n.IsSequence()) fail(key, "expected a sequence");
  std::vector<YamlReader> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    out.emplace_back(n[i], file_, key_path(key) + "[" + std::to_string(i) + "]");
  }
  return out;
}

std::vector<std::string> YamlReader::keys() const {
  std::vector<std::string> out;
  if (!node_.IsMap()) return out;
  for (const auto& kv : node_) {
    // YAML allows a mapping or a sequence as a key ("? {a: 1}\n: 2"); no
    // file of ours has one, and it must not escape as yaml-cpp's conversion
    // error instead of naming the file and where.
    if (!kv.first.IsScalar()) {
      const std::string line = mark_line(kv.first.Mark());
      fail("", (line.empty() ? std::string{} : line + ": ") + "a key must be a name, not a " +
                   (kv.first.IsSequence() ? "sequence" : kv.first.IsMap() ? "mapping" : "null"));
    }
    out.push_back(kv.first.Scalar());
  }
  return out;
}

template <>
std::string YamlReader::get<std::string>(const std::string& key, Range) const {
  YAML::Node n = at(key);
  if (!n.IsScalar()) fail(key, "expected a string");
  return n.Scalar();
}

template <>
bool YamlReader::get<bool>(const std::string& key, Range) const {
  YAML::Node n = at(key);
  try {
    if (!n.IsScalar()) throw YAML::Exception(n.Mark(), "not a scalar");
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    fail(key, "expected true or false, got '" + (n.IsScalar() ? n.Scalar() : std::string("a non-scalar")) + "'");
  }
}

namespace {
// A number where `r`'s key names it in messages (a key of the map, or an
// element of a list, "key[2]").
double to_double(const YamlReader& r, const YAML::Node& n, const std::string& key, Range range) {
  double v = 0.0;
  try {
    if (!n.IsScalar()) throw YAML::Exception(n.Mark(), "not a scalar");
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    r.fail(key, "expected a number, got '" + (n.IsScalar() ? n.Scalar() : std::string("a non-scalar")) + "'");
  }
  if (!std::isfinite(v)) r.fail(key, "expected a finite number");
  if (v < range.min || v > range.max) {
    std::ostringstream os;
    os << "value " << v << " out of range [" << range.min << ", " << range.max << "]";
    r.fail(key, os.str());
  }
  return v;
}
}  // namespace

template <>
double YamlReader::get<double>(const std::string& key, Range range) const {
  return to_double(*this, at(key), key, range);
}

template <>
float YamlReader::get<float>(const std::string& key, Range range) const {
  return static_cast<float>(get<double>(key, range));
}

namespace {
template <typename I>
I get_integer(const YamlReader& r, const std::string& key, Range range) {
  double v = r.get<double>(key, range);
  if (v != std::floor(v)) r.fail(key, "expected an integer");
  if (v < static_cast<double>(std::numeric_limits<I>::min()) || v > static_cast<double>(std::numeric_limits<I>::max())) {
    r.fail(key, "integer out of range for its type");
  }
  return static_cast<I>(v);
}
}  // namespace

template <>
int YamlReader::get<int>(const std::string& key, Range range) const { return get_integer<int>(*this, key, range); }
template <>
long YamlReader::get<long>(const std::string& key, Range range) const { return get_integer<long>(*this, key, range); }
template <>
unsigned YamlReader::get<unsigned>(const std::string& key, Range range) const {
  return get_integer<unsigned>(*this, key, range);
}
template <>
unsigned long YamlReader::get<unsigned long>(const std::string& key, Range range) const {
  return get_integer<unsigned long>(*this, key, range);
}

std::vector<double> YamlReader::get_doubles(const std::string& key, std::size_t expected_size) const {
  YAML::Node n = at(key);
  if (!n.IsSequence() || n.size() != expected_size) {
    fail(key, "expected a list of " + std::to_string(expected_size) + " numbers");
  }
  // Each element is read where it is: wrapping it in a node of its own
  // would merge the whole document's node memory into that node, element
  // by element (yaml-cpp), which made a register map of a few hundred
  // entries take milliseconds to load.
  std::vector<double> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    out.push_back(to_double(*this, n[i], key + "[" + std::to_string(i) + "]", {}));
  }
  return out;
}

std::string YamlReader::get_enum(const std::string& key, const std::vector<std::string>& allowed) const {
  std::string v = get<std::string>(key);
  if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    fail(key, "'" + v + "' is not one of: " + list);
  }
  return v;
}

void YamlReader::reject_unknown_keys(const std::vector<std::string>& known) const {
  if (!node_.IsMap()) fail("", "expected a mapping of keys");
  for (const auto& k : keys()) {
    if (std::find(known.begin(), known.end(), k) == known.end()) fail(k, "unknown key");
  }
}

}  // namespace tdh::config
