#pragma once
// The box's read-only web server: cpp-httplib (Debian's libcpp-httplib-dev)
// parses requests, routes them and writes responses; this driver owns the
// connections around it, so that nothing a client does can hold a thread or
// memory for long:
//   - the request line and headers must arrive whole, within
//     header_timeout_s and max_header_bytes: else 408 or 431, then close;
//   - a client that does not read its response for write_timeout_s is
//     dropped (counted as slow);
//   - more than max_clients connections at once: 503 at once, written
//     without blocking from the accepting thread, then close;
//   - only GET and HEAD: anything else 405 (nothing on the web can command
//     the robot or the calibration);
//   - unknown paths 404.
// Every refusal is counted; every request is logged at debug level.
// Handlers run on the server's threads: they must only read published data.
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace tdh::config {
class YamlReader;
}

namespace tdh::drivers::http {

struct HttpServerConfig {
  bool enabled = true;
  std::string bind = "0.0.0.0";
  int port = 8080;                   // never the PLC's Modbus port (502)
  // Connections served at once (each holds a thread while open); beyond: 503.
  // A browser keeps up to 6 connections to the box open (Chromium's and
  // Firefox's limit per host; the operator page polls 6 JSON routes and the
  // two images at once), so 32 serves five pages with room for Prometheus
  // and a tdh-regs or curl.
  int max_clients = 32;
  std::size_t max_header_bytes = 8192;  // request line + headers; beyond: 431
  double header_timeout_s = 5.0;     // the whole request head must arrive in this; else 408
  double write_timeout_s = 2.0;      // a response not read for this long: connection dropped
  double keep_alive_s = 5.0;         // idle time between requests of one connection
  // The server's workers (they parse, build JSON and encode JPEGs) run this
  // much nicer than the process (at most 19): the loop's thread gets the CPU
  // first when both want it.
  int thread_nice = 10;
  // Optionally in Linux's idle scheduling class (SCHED_IDLE): a worker then
  // runs only on a core no other thread wants, and the loop's thread, when it
  // wakes for a frame, takes the core from it at once instead of waiting for
  // the end of its time slice. Off by default: on a box whose cores other
  // work keeps busy the pages then starve (measured: 2.7 frames a second a
  // page instead of 8 at a load of 6 on two cores, bench/service/README.md).
  bool thread_idle = false;
};
// Reads a `web:`-style map's server keys; `extra_keys` are the caller's own
// keys of the same map (validated by the caller).
HttpServerConfig load_http_server_config(const config::YamlReader& section, const std::vector<std::string>& extra_keys);

struct HttpRequest {
  std::string method;  // GET or HEAD
  std::string path;
  std::map<std::string, std::string> query;
  std::map<std::string, std::string> headers;  // names as sent
  std::string remote;                          // address:port
  std::string header(const std::string& name) const;  // case-insensitive, "" when absent
  std::string param(const std::string& name) const;   // query parameter, "" when absent
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "text/plain; charset=utf-8";
  std::string body;
  // Sent after `body`, in order, without a copy: a large body shared by
  // many answers (a frame's JPEG) costs no allocation and no copy per answer.
  std::vector<std::shared_ptr<const std::string>> shared;
  std::map<std::string, std::string> headers;
};

using HttpHandler = std::function<void(const HttpRequest&, HttpResponse&)>;

struct HttpCounters {
  std::atomic<std::uint64_t> connections{0};
  std::atomic<std::uint64_t> requests{0};        // answered by a route (any status)
  std::atomic<std::uint64_t> not_found{0};       // 404
  std::atomic<std::uint64_t> bad_request{0};     // 400, 414
  std::atomic<std::uint64_t> unauthorized{0};    // 401 (set by the routes)
  std::atomic<std::uint64_t> method_not_allowed{0};  // 405
  std::atomic<std::uint64_t> header_timeout{0};  // 408
  std::atomic<std::uint64_t> header_too_large{0};  // 431
  std::atomic<std::uint64_t> busy{0};            // 503, too many connections
  std::atomic<std::uint64_t> slow_client{0};     // dropped: did not read its response
  std::atomic<int> active{0};                    // connections open now
};

class HttpServer {
 public:
  explicit HttpServer(HttpServerConfig cfg);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Exact paths; register before start().
  void get(const std::string& path, HttpHandler handler);
  // Binds and starts the accepting thread. Throws std::runtime_error naming
  // the address when it cannot bind.
  void start();
  void stop();  // closes the listener, waits for the connections to end (at most ~0.2 s each)
  int port() const;  // the bound port (useful with port 0)
  // The listening socket's accept queue limit as the kernel holds it
  // (4 * max_clients + 16, at most SOMAXCONN); -1 before start().
  int listen_backlog() const;
  const HttpServerConfig& config() const { return cfg_; }
  const HttpCounters& counters() const { return counters_; }
  HttpCounters& counters() { return counters_; }

 private:
  struct Impl;
  HttpServerConfig cfg_;
  HttpCounters counters_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tdh::drivers::http
