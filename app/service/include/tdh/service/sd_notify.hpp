#pragma once
// systemd's readiness and watchdog protocol (sd_notify(3)), implemented
// directly: one datagram "READY=1", "WATCHDOG=1", "STOPPING=1" or
// "STATUS=..." to the AF_UNIX socket named by $NOTIFY_SOCKET (a leading '@'
// is the abstract namespace). Eleven lines of socket code are smaller than a
// build and runtime dependency on libsystemd, and the unit works the same
// without systemd: with no NOTIFY_SOCKET every call is a no-op.
#include <chrono>
#include <optional>
#include <string>

namespace tdh::service {

class Notifier {
 public:
  // Reads NOTIFY_SOCKET and WATCHDOG_USEC (WATCHDOG_PID, when set, must be ours).
  static Notifier from_environment();
  Notifier() = default;
  explicit Notifier(std::string socket_path, std::optional<std::chrono::microseconds> watchdog = std::nullopt);

  bool enabled() const { return !path_.empty(); }
  // The watchdog interval systemd expects pings within, when enabled.
  std::optional<std::chrono::microseconds> watchdog_interval() const { return watchdog_; }

  bool ready() const { return send("READY=1"); }
  bool stopping() const { return send("STOPPING=1"); }
  bool watchdog() const { return send("WATCHDOG=1"); }
  bool status(const std::string& text) const { return send("STATUS=" + text); }
  // Sends one datagram; false when disabled or the send failed.
  bool send(const std::string& message) const;

 private:
  std::string path_;
  std::optional<std::chrono::microseconds> watchdog_;
};

}  // namespace tdh::service
