#include "tdh/service/state_log.hpp"

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>

#include <algorithm>
#include <sstream>
#include <thread>

namespace tdh::service {
namespace {

struct Capture {
  std::ostringstream out;
  std::shared_ptr<spdlog::logger> previous = spdlog::default_logger();
  Capture() {
    auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(out);
    auto logger = std::make_shared<spdlog::logger>("capture", sink);
    logger->set_pattern("%v");
    spdlog::set_default_logger(logger);
  }
  ~Capture() { spdlog::set_default_logger(previous); }
  int lines() const {
    const std::string s = out.str();
    return static_cast<int>(std::count(s.begin(), s.end(), '\n'));
  }
};

TEST(StateLog, OneLinePerStateChange) {
  Capture cap;
  StateLog log;
  EXPECT_TRUE(log.change("camera", "ok"));
  for (int k = 0; k < 100; ++k) EXPECT_FALSE(log.change("camera", "ok"));
  EXPECT_TRUE(log.change("camera", "lost"));
  EXPECT_TRUE(log.flag("plc link", true));
  EXPECT_EQ(cap.lines(), 3);
  EXPECT_NE(cap.out.str().find("camera: lost"), std::string::npos);
  EXPECT_EQ(log.last("plc link"), "yes");
}

TEST(StateLog, RateLimitsRepeatsAndCountsTheSuppressed) {
  Capture cap;
  StateLog log(0.05);
  EXPECT_TRUE(log.repeat("modbus", "client error"));
  for (int k = 0; k < 500; ++k) log.repeat("modbus", "client error");
  EXPECT_EQ(cap.lines(), 1);
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  EXPECT_TRUE(log.repeat("modbus", "client error"));
  EXPECT_NE(cap.out.str().find("(500 more since the last report)"), std::string::npos);
}

}  // namespace
}  // namespace tdh::service
