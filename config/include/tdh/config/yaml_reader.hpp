#pragma once
// Typed, validated access to a YAML document. Keys are addressed by dotted
// paths from the document root so that every error names the exact key.
//
//   YamlReader r = YamlReader::load_file("config/robot.yaml");
//   double a3 = r.get<double>("robot.a3_m", {.min = 0.1, .max = 5.0});
//   YamlReader cams = r.child("cameras");
#include "tdh/config/config_error.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace tdh::config {

struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
};

class YamlReader {
 public:
  YamlReader(YAML::Node node, std::string file, std::string path = "")
      : node_(std::move(node)), file_(std::move(file)), path_(std::move(path)) {}

  // Parses a file; a missing file or a YAML syntax error is a ConfigError
  // naming the file and the line.
  static YamlReader load_file(const std::string& file);
  // Parses text; `name` stands in for the file name in messages.
  static YamlReader load_string(const std::string& text, const std::string& name);

  // Whether the mapping has the key (null counts as absent). On a node that
  // is not a mapping it fails: a section given as a scalar or a list is an
  // error, never an empty section.
  bool has(const std::string& key) const;
  YamlReader child(const std::string& key) const;             // required map/sequence
  std::optional<YamlReader> optional_child(const std::string& key) const;
  // A key whose value must be a mapping (a config section): a scalar or a
  // list there is an error naming the key.
  YamlReader section(const std::string& key) const;
  std::optional<YamlReader> optional_section(const std::string& key) const;
  std::vector<YamlReader> sequence(const std::string& key) const;  // required sequence
  std::vector<std::string> keys() const;                      // keys of this map

  // Scalars. Numbers must be finite and within the range; an integer key
  // rejects fractional values.
  template <typename T>
  T get(const std::string& key, Range range = {}) const;
  template <typename T>
  T get_or(const std::string& key, T fallback, Range range = {}) const {
    return has(key) ? get<T>(key, range) : fallback;
  }
  std::vector<double> get_doubles(const std::string& key, std::size_t expected_size) const;
  // A string that must be one of `allowed`.
  std::string get_enum(const std::string& key, const std::vector<std::string>& allowed) const;

  // Keys present in this map that are not in `known` are an error (typos are
  // caught at load time, not discovered on the rig). A node that is not a
  // mapping fails too.
  void reject_unknown_keys(const std::vector<std::string>& known) const;

  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
  std::string key_path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }
  const YAML::Node& node() const { return node_; }

 private:
  YAML::Node at(const std::string& key) const;  // required
  YAML::Node node_;
  std::string file_;
  std::string path_;
};

}  // namespace tdh::config
