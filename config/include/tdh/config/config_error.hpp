#pragma once
// Errors from reading configuration and data files. Every message names the
// file and the key (or line) that is wrong and what was expected, so that a
// technician can fix the file without reading code.
#include <stdexcept>
#include <string>

namespace tdh::config {

class ConfigError : public std::runtime_error {
 public:
  // file: path as given by the user; where: a YAML key path ("cameras.left.fx")
  // or "line 12"; what: what is wrong and what was expected.
  ConfigError(std::string file, std::string where, const std::string& what)
      : std::runtime_error(format(file, where, what)), file_(std::move(file)), where_(std::move(where)) {}

  const std::string& file() const { return file_; }
  const std::string& where() const { return where_; }

 private:
  static std::string format(const std::string& file, const std::string& where, const std::string& what) {
    std::string msg = file;
    if (!where.empty()) msg += ": " + where;
    return msg + ": " + what;
  }
  std::string file_;
  std::string where_;
};

}  // namespace tdh::config
