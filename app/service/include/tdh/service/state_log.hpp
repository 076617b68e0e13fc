#pragma once
// Logging for a service that runs for months: one line when a condition
// changes (camera lost, camera back, link up, model degraded, ...), and
// repeated events (a bad frame, a fieldbus error) at most once per interval,
// with the count of those suppressed. Through spdlog, to stderr, which
// systemd's journal captures with the unit's name and a timestamp.
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>
#include <unordered_map>

namespace tdh::service {

class StateLog {
 public:
  using Clock = std::chrono::steady_clock;
  explicit StateLog(double repeat_interval_s = 10.0) : interval_(std::chrono::duration<double>(repeat_interval_s)) {}

  // Logs when `value` differs from the last value of `key` (the first value
  // is logged too, at info). Returns true when it logged.
  bool change(std::string_view key, std::string_view value, spdlog::level::level_enum level = spdlog::level::info);
  // A yes/no condition (its own name: a string literal would otherwise
  // convert to bool before string_view).
  bool flag(std::string_view key, bool value, spdlog::level::level_enum level = spdlog::level::info) {
    return change(key, value ? std::string_view("yes") : std::string_view("no"), level);
  }
  // A recurring event: logged at most once per interval per key.
  bool repeat(std::string_view key, std::string_view message, spdlog::level::level_enum level = spdlog::level::warn);

  // For tests: the value last logged for a key ("" if none).
  std::string last(std::string_view key) const;

 private:
  struct Repeat {
    Clock::time_point last;
    std::uint64_t suppressed = 0;
    bool logged = false;
  };
  std::chrono::duration<double> interval_;
  std::unordered_map<std::string, std::string> states_;
  std::unordered_map<std::string, Repeat> repeats_;
};

// Applies logging.level to the default logger, with a compact pattern (the
// journal adds its own timestamp; stderr alone keeps ours).
void configure_logging(const std::string& level);

}  // namespace tdh::service
