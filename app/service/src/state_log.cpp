#include "tdh/service/state_log.hpp"

#include <spdlog/sinks/stdout_sinks.h>

namespace tdh::service {

bool StateLog::change(std::string_view key, std::string_view value, spdlog::level::level_enum level) {
  auto [it, inserted] = states_.try_emplace(std::string(key), std::string(value));
  if (!inserted) {
    if (it->second == value) return false;
    it->second = value;
  }
  spdlog::log(level, "{}: {}", key, value);
  return true;
}

bool StateLog::repeat(std::string_view key, std::string_view message, spdlog::level::level_enum level) {
  const auto now = Clock::now();
  Repeat& r = repeats_[std::string(key)];
  if (r.logged && now - r.last < interval_) {
    ++r.suppressed;
    return false;
  }
  if (r.suppressed > 0)
    spdlog::log(level, "{}: {} ({} more since the last report)", key, message, r.suppressed);
  else
    spdlog::log(level, "{}: {}", key, message);
  r.logged = true;
  r.last = now;
  r.suppressed = 0;
  return true;
}

std::string StateLog::last(std::string_view key) const {
  auto it = states_.find(std::string(key));
  return it == states_.end() ? std::string() : it->second;
}

void configure_logging(const std::string& level) {
  auto logger = spdlog::stderr_logger_mt("tdh-vision");
  logger->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%l%$ %v");
  logger->set_level(spdlog::level::from_str(level));
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

}  // namespace tdh::service
