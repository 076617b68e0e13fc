#include "tdh/drivers/modbus/request.hpp"
#include "tdh/drivers/modbus/server.hpp"

#include "tdh/drivers/clock.hpp"

#include <spdlog/spdlog.h>

#include <cerrno>
#include <stdexcept>

namespace tdh::drivers::modbus {

RtuServer::RtuServer(plc::RegisterImage& image, RtuServerConfig cfg)
    : image_(image), cfg_(std::move(cfg)), warn_limit_(cfg_.repeat_interval_s) {}

RtuServer::~RtuServer() { stop(); }

void RtuServer::start() {
  if (thread_.joinable()) return;
  ctx_ = make_rtu_context(cfg_.device, cfg_.baud, cfg_.parity, cfg_.data_bits, cfg_.stop_bits);
  modbus_set_slave(ctx_.get(), cfg_.unit_id);
  if (modbus_connect(ctx_.get()) != 0) {
    throw std::runtime_error("modbus RTU: cannot open " + cfg_.device + ": " + modbus_error_text(errno));
  }
  // Wake up regularly to see stop requests; a frame in progress still gets
  // libmodbus' byte timeout.
  modbus_set_indication_timeout(ctx_.get(), 0, 200000);
  stop_ = false;
  spdlog::info("modbus RTU: serving unit {} on {} at {} baud {}{}{}", cfg_.unit_id, cfg_.device, cfg_.baud,
               cfg_.data_bits, cfg_.parity, cfg_.stop_bits);
  thread_ = std::thread([this] { run(); });
}

void RtuServer::stop() {
  if (!thread_.joinable()) return;
  stop_ = true;
  thread_.join();
  ctx_.reset();
}

ServerStats RtuServer::stats() const {
  ServerStats s;
  s.requests = requests_;
  s.exceptions = exceptions_;
  s.writes = writes_;
  s.dropped = dropped_;
  return s;
}

void RtuServer::run() {
  std::uint8_t req[MODBUS_RTU_MAX_ADU_LENGTH];
  while (!stop_) {
    const int rc = modbus_receive(ctx_.get(), req);
    if (rc == 0) continue;  // addressed to another unit: libmodbus ignores it
    if (rc < 0) {
      if (errno == ETIMEDOUT) continue;
      // Bad CRC, garbage or a truncated frame: discard what is buffered and resynchronise.
      std::uint64_t suppressed = 0;
      if (warn_limit_.allow(drivers::monotonic_s(), suppressed))
        spdlog::warn("modbus RTU: {}: discarding input{}", modbus_error_text(errno),
                     suppressed ? " (" + std::to_string(suppressed) + " more since the last line)" : std::string());
      ++dropped_;
      modbus_flush(ctx_.get());
      continue;
    }
    RequestResult r = handle_request(ctx_.get(), req, rc, image_, plc::RegisterImage::now_ns());
    ++requests_;
    if (r.outcome == RequestResult::Outcome::exception) ++exceptions_;
    if (r.wrote) ++writes_;
    if (r.outcome == RequestResult::Outcome::malformed) {
      ++dropped_;
      modbus_flush(ctx_.get());
    }
  }
}

}  // namespace tdh::drivers::modbus
