#include "tdh/drivers/http/server.hpp"

#include "tdh/config/yaml_reader.hpp"

#include <httplib.h>
#include <spdlog/spdlog.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <regex>
#include <stdexcept>
#include <thread>
#include <vector>

namespace tdh::drivers::http {

HttpServerConfig load_http_server_config(const config::YamlReader& s, const std::vector<std::string>& extra_keys) {
  std::vector<std::string> known{"enabled",          "bind",           "port",           "max_clients",
                                 "max_header_bytes", "header_timeout_s", "write_timeout_s", "keep_alive_s",
                                 "thread_nice",      "thread_idle"};
  known.insert(known.end(), extra_keys.begin(), extra_keys.end());
  s.reject_unknown_keys(known);
  HttpServerConfig c;
  c.enabled = s.get_or<bool>("enabled", c.enabled);
  c.bind = s.get_or<std::string>("bind", c.bind);
  c.port = s.get_or<int>("port", c.port, {.min = 0, .max = 65535});
  c.max_clients = s.get_or<int>("max_clients", c.max_clients, {.min = 1, .max = 256});
  c.max_header_bytes = static_cast<std::size_t>(
      s.get_or<int>("max_header_bytes", static_cast<int>(c.max_header_bytes), {.min = 1024, .max = 65536}));
  c.header_timeout_s = s.get_or<double>("header_timeout_s", c.header_timeout_s, {.min = 0.1, .max = 60});
  c.write_timeout_s = s.get_or<double>("write_timeout_s", c.write_timeout_s, {.min = 0.1, .max = 60});
  c.keep_alive_s = s.get_or<double>("keep_alive_s", c.keep_alive_s, {.min = 0.0, .max = 600});
  c.thread_nice = s.get_or<int>("thread_nice", c.thread_nice, {.min = 0, .max = 19});
  c.thread_idle = s.get_or<bool>("thread_idle", c.thread_idle);
  return c;
}

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

std::string HttpRequest::header(const std::string& name) const {
  const std::string n = lower(name);
  for (const auto& [k, v] : headers)
    if (lower(k) == n) return v;
  return {};
}

std::string HttpRequest::param(const std::string& name) const {
  const auto it = query.find(name);
  return it == query.end() ? std::string() : it->second;
}

namespace {

using Clock = std::chrono::steady_clock;

// Set on the accepting thread while it refuses a connection inline: the pool
// is full, so the socket gets a 503 without ever reaching a worker.
thread_local bool tl_refuse = false;
// Set by the pre-routing handler when it refuses a method: the connection
// is closed after the response (its body, if any, is not read).
thread_local bool tl_close = false;

// The calling thread's nice value set `nice` above the process' (its main
// thread's; Linux keeps one per thread; at most 19): on a box whose cores the loop shares with the web
// threads, the scheduler then gives the loop the CPU first when both want
// it. Raising is always allowed; a failure leaves the thread as it was.
void lower_priority(int nice, bool idle) {
  if (idle) {
    // Always allowed (a thread may lower its own class); a failure leaves it as it was.
    const sched_param none{};
    if (::pthread_setschedparam(::pthread_self(), SCHED_IDLE, &none) != 0)
      spdlog::debug("http: the workers stay in the normal scheduling class (SCHED_IDLE refused)");
  }
  if (nice <= 0) return;
  errno = 0;
  const int process = ::getpriority(PRIO_PROCESS, static_cast<id_t>(::getpid()));  // the main thread's
  if (errno == 0) ::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), std::min(19, process + nice));
}

// At most n connections at once, one worker each; the n+1-th is refused by
// running its task on the accepting thread with tl_refuse set (the
// connection handler then writes the 503 without blocking and closes).
class BoundedPool : public httplib::TaskQueue {
 public:
  BoundedPool(int n, int nice, bool idle) {
    for (int i = 0; i < n; ++i)
      workers_.emplace_back([this, nice, idle] {
        lower_priority(nice, idle);
        work();
      });
    size_ = static_cast<std::size_t>(n);
  }
  void enqueue(std::function<void()> fn) override {
    {
      std::unique_lock lock(mutex_);
      if (busy_ + jobs_.size() < size_) {
        jobs_.push_back(std::move(fn));
        cond_.notify_one();
        return;
      }
    }
    tl_refuse = true;
    fn();
    tl_refuse = false;
  }
  void shutdown() override {
    {
      std::lock_guard lock(mutex_);
      shutdown_ = true;
    }
    cond_.notify_all();
    for (auto& t : workers_) t.join();
    workers_.clear();
  }

 private:
  void work() {
    for (;;) {
      std::function<void()> fn;
      {
        std::unique_lock lock(mutex_);
        cond_.wait(lock, [&] { return shutdown_ || !jobs_.empty(); });
        if (jobs_.empty()) return;
        fn = std::move(jobs_.front());
        jobs_.pop_front();
        ++busy_;
      }
      tl_pool = this;
      tl_released = false;
      fn();
      tl_pool = nullptr;
      release();
    }
  }

 public:
  // The connection's slot is free (called once per job; later calls do nothing).
  void release() {
    if (tl_released) return;
    tl_released = true;
    std::lock_guard lock(mutex_);
    --busy_;
  }

 private:
  static thread_local BoundedPool* tl_pool;
  static thread_local bool tl_released;
  friend void release_slot();
  std::mutex mutex_;
  std::condition_variable cond_;
  std::deque<std::function<void()>> jobs_;
  std::vector<std::thread> workers_;
  std::size_t busy_ = 0, size_ = 0;
  bool shutdown_ = false;
};

thread_local BoundedPool* BoundedPool::tl_pool = nullptr;
thread_local bool BoundedPool::tl_released = false;

void release_slot() {
  if (BoundedPool::tl_pool) BoundedPool::tl_pool->release();
}

std::string peer_of(int fd, bool local) {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  if ((local ? getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len)
             : getpeername(fd, reinterpret_cast<sockaddr*>(&a), &len)) != 0)
    return {};
  char buf[INET6_ADDRSTRLEN] = {};
  if (a.ss_family == AF_INET)
    inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(&a)->sin_addr, buf, sizeof buf);
  else if (a.ss_family == AF_INET6)
    inet_ntop(AF_INET6, &reinterpret_cast<sockaddr_in6*>(&a)->sin6_addr, buf, sizeof buf);
  return buf;
}

int port_of(int fd, bool local) {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  if ((local ? getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len)
             : getpeername(fd, reinterpret_cast<sockaddr*>(&a), &len)) != 0)
    return 0;
  if (a.ss_family == AF_INET) return ntohs(reinterpret_cast<sockaddr_in*>(&a)->sin_port);
  if (a.ss_family == AF_INET6) return ntohs(reinterpret_cast<sockaddr_in6*>(&a)->sin6_port);
  return 0;
}

// One connection's socket as httplib's Stream: the bytes of the request head
// read ahead by read_head() come first; reads and writes wait in short
// slices so a stopping server is not held by a silent client.
class ConnStream : public httplib::Stream {
 public:
  ConnStream(int fd, const HttpServerConfig& cfg, const std::atomic<bool>& stopping, int stop_fd)
      : fd_(fd), cfg_(cfg), stopping_(stopping), stop_fd_(stop_fd) {}

  bool is_readable() const override { return !pending_.empty() || wait(POLLIN, cfg_.header_timeout_s); }
  bool is_writable() const override { return wait(POLLOUT, cfg_.write_timeout_s); }
  ssize_t read(char* ptr, size_t size) override {
    if (!pending_.empty()) {
      const std::size_t n = std::min(size, pending_.size());
      std::memcpy(ptr, pending_.data(), n);
      pending_.erase(0, n);
      return static_cast<ssize_t>(n);
    }
    if (!wait(POLLIN, cfg_.header_timeout_s)) return -1;
    for (;;) {
      const ssize_t n = ::recv(fd_, ptr, size, 0);
      if (n < 0 && errno == EINTR) continue;
      return n;
    }
  }
  ssize_t write(const char* ptr, size_t size) override {
    if (slow_) return -1;
    const auto deadline = Clock::now() + std::chrono::duration<double>(cfg_.write_timeout_s);
    std::size_t off = 0;
    while (off < size) {
      const ssize_t n = ::send(fd_, ptr + off, size - off, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        off += static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        const double left = std::chrono::duration<double>(deadline - Clock::now()).count();
        if (left > 0.0 && wait(POLLOUT, left)) continue;
        if (!stopping_.load()) slow_ = true;
        return -1;
      }
      return -1;
    }
    return static_cast<ssize_t>(size);
  }
  // httplib asks for both on every request; they are the connection's, so
  // asked of the kernel once (four system calls a request otherwise).
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    if (remote_port_ < 0) {
      remote_ip_ = peer_of(fd_, false);
      remote_port_ = port_of(fd_, false);
    }
    ip = remote_ip_;
    port = remote_port_;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    if (local_port_ < 0) {
      local_ip_ = peer_of(fd_, true);
      local_port_ = port_of(fd_, true);
    }
    ip = local_ip_;
    port = local_port_;
  }
  socket_t socket() const override { return fd_; }

  enum class Head { ok, closed, idle, timeout, too_large, stopping };
  // Reads until a complete request head (blank line) is buffered, within
  // the size and time limits. `first`: the connection's first request, whose
  // head must start within header_timeout_s; later ones may wait keep_alive_s.
  Head read_head(bool first) {
    const auto t0 = Clock::now();
    auto deadline = t0 + std::chrono::duration<double>(first ? cfg_.header_timeout_s : cfg_.keep_alive_s);
    bool started = !pending_.empty();
    if (started) deadline = t0 + std::chrono::duration<double>(cfg_.header_timeout_s);
    char buf[4096];
    for (;;) {
      const std::size_t end = head_end();
      if (end != std::string::npos) {
        if (end > cfg_.max_header_bytes) return Head::too_large;
        drop_accept_encoding(end);
        return Head::ok;
      }
      if (pending_.size() > cfg_.max_header_bytes) return Head::too_large;
      if (stopping_.load()) return Head::stopping;
      const double left = std::chrono::duration<double>(deadline - Clock::now()).count();
      if (left <= 0.0) return started || first ? Head::timeout : Head::idle;
      if (!wait(POLLIN, left)) continue;
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return Head::closed;
      if (!started) {
        started = true;
        deadline = Clock::now() + std::chrono::duration<double>(cfg_.header_timeout_s);
      }
      pending_.append(buf, static_cast<std::size_t>(n));
    }
  }
  bool slow() const { return slow_; }

 private:
  // Debian's cpp-httplib is built with brotli and zlib and compresses every
  // text and JSON response a browser accepts compressed, brotli at its
  // highest quality: that was half the box's CPU with four pages open, for
  // a few kB on a local network. The request's Accept-Encoding is removed
  // from its head before httplib parses it, so every response goes plain.
  void drop_accept_encoding(std::size_t head_len) {
    static constexpr std::string_view kName = "accept-encoding:";
    std::size_t line = pending_.find('\n');  // the request line stays
    while (line != std::string::npos && line + 1 < head_len) {
      const std::size_t start = line + 1;
      const std::size_t next = pending_.find('\n', start);
      const bool match = pending_.size() - start >= kName.size() &&
                         std::equal(kName.begin(), kName.end(), pending_.begin() + static_cast<std::ptrdiff_t>(start),
                                    [](char a, char b) { return a == std::tolower(static_cast<unsigned char>(b)); });
      if (match && next != std::string::npos) {
        pending_.erase(start, next + 1 - start);
        head_len -= next + 1 - start;
        continue;  // `line` still ends the previous line
      }
      line = next;
    }
  }
  std::size_t head_end() const {
    const std::size_t a = pending_.find("\r\n\r\n");
    const std::size_t b = pending_.find("\n\n");
    if (a == std::string::npos && b == std::string::npos) return std::string::npos;
    return a != std::string::npos && (b == std::string::npos || a < b) ? a + 4 : b + 2;
  }
  // Waits for the event up to timeout_s, giving up when stopping: the
  // server's stop descriptor becomes readable then, so an idle connection
  // sleeps until its client or the stop wakes it (no periodic wakeups).
  bool wait(short events, double timeout_s) const {
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
    for (;;) {
      const double left = std::chrono::duration<double>(deadline - Clock::now()).count();
      if (left <= 0.0 || stopping_.load()) return false;
      pollfd p[2] = {{fd_, events, 0}, {stop_fd_, POLLIN, 0}};
      const int ms = std::max(1, static_cast<int>(std::ceil(std::min(left, 3600.0) * 1000.0)));
      const int r = ::poll(p, stop_fd_ >= 0 ? 2 : 1, ms);
      if (r > 0 && p[0].revents != 0) return true;
      if (r > 0) return false;  // stopping
      if (r < 0 && errno != EINTR) return false;
    }
  }
  int fd_;
  const HttpServerConfig& cfg_;
  const std::atomic<bool>& stopping_;
  int stop_fd_;
  std::string pending_;
  bool slow_ = false;
  mutable std::string remote_ip_, local_ip_;
  mutable int remote_port_ = -1, local_port_ = -1;
};

// A short response written whole or not at all, without waiting (refusals).
void write_refusal(int fd, int status, const char* reason, const std::string& extra_headers) {
  const std::string body = std::to_string(status) + " " + reason + "\n";
  const std::string msg = "HTTP/1.1 " + std::to_string(status) + " " + reason +
                          "\r\nContent-Type: text/plain\r\nConnection: close\r\n" + extra_headers +
                          "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
  (void)::send(fd, msg.data(), msg.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
}

void close_socket(int fd) {
  ::shutdown(fd, SHUT_RDWR);
  ::close(fd);
}

}  // namespace

struct HttpServer::Impl : public httplib::Server {
  Impl(HttpServer& owner) : owner_(owner) {}

  // Replaces httplib's own keep-alive loop (a private virtual of Server,
  // overridden here) with one that enforces the head's limits first.
  bool process_and_close_socket(socket_t sock) override {
    HttpCounters& c = owner_.counters_;
    c.connections.fetch_add(1, std::memory_order_relaxed);
    if (tl_refuse) {
      c.busy.fetch_add(1, std::memory_order_relaxed);
      write_refusal(sock, 503, "Service Unavailable", "Retry-After: 1\r\n");
      spdlog::debug("http: {} refused: more than {} connections", peer_of(sock, false), owner_.cfg_.max_clients);
      close_socket(sock);
      return true;
    }
    c.active.fetch_add(1, std::memory_order_relaxed);
    // httplib writes a response's head and body in separate sends: with
    // Nagle's algorithm the body waits for the client's delayed ACK of the
    // head, 40 ms on Linux, on every keep-alive request.
    const int one = 1;
    ::setsockopt(sock, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    ConnStream strm(sock, owner_.cfg_, stopping_, stop_fd_);
    for (int n = 0;; ++n) {
      const auto head = strm.read_head(n == 0);
      if (head == ConnStream::Head::timeout) {
        c.header_timeout.fetch_add(1, std::memory_order_relaxed);
        write_refusal(sock, 408, "Request Timeout", "");
        spdlog::debug("http: {} refused: request head not complete in {} s", peer_of(sock, false),
                      owner_.cfg_.header_timeout_s);
        break;
      }
      if (head == ConnStream::Head::too_large) {
        c.header_too_large.fetch_add(1, std::memory_order_relaxed);
        write_refusal(sock, 431, "Request Header Fields Too Large", "");
        spdlog::debug("http: {} refused: request head over {} bytes", peer_of(sock, false),
                      owner_.cfg_.max_header_bytes);
        break;
      }
      if (head != ConnStream::Head::ok) break;
      bool closed = false;
      tl_close = false;
      const bool ok = process_request(strm, stopping_.load() || n >= 99, closed, [](httplib::Request&) {});
      if (strm.slow()) {
        c.slow_client.fetch_add(1, std::memory_order_relaxed);
        spdlog::debug("http: {} dropped: response not read in {} s", peer_of(sock, false),
                      owner_.cfg_.write_timeout_s);
        break;
      }
      if (!ok || closed || tl_close || n >= 99) break;
    }
    c.active.fetch_sub(1, std::memory_order_relaxed);
    release_slot();  // before the close, so a client that reconnects at once finds it free
    close_socket(sock);
    return true;
  }

  HttpServer& owner_;
  std::atomic<bool> stopping_{false};
  int stop_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);  // readable once stopping
  ~Impl() override {
    if (stop_fd_ >= 0) ::close(stop_fd_);
  }
  std::thread thread_;
  int port_ = 0;
  int listen_fd_ = -1;  // the listening socket, as the socket options saw it
};

HttpServer::HttpServer(HttpServerConfig cfg) : cfg_(std::move(cfg)), impl_(std::make_unique<Impl>(*this)) {
  Impl& s = *impl_;
  const int n = cfg_.max_clients, nice = cfg_.thread_nice;
  const bool idle = cfg_.thread_idle;
  s.new_task_queue = [n, nice, idle] { return new BoundedPool(n, nice, idle); };
  s.set_read_timeout(std::chrono::duration<double>(cfg_.header_timeout_s));
  s.set_write_timeout(std::chrono::duration<double>(cfg_.write_timeout_s));
  s.set_payload_max_length(64 * 1024);
  // SO_REUSEADDR only: httplib's default adds SO_REUSEPORT, which would let
  // a second box process share the port silently.
  s.set_socket_options([&s](socket_t sock) {
    const int one = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    s.listen_fd_ = sock;
  });
  s.set_pre_routing_handler([](const httplib::Request& req, httplib::Response& res) {
    if (req.method == "GET" || req.method == "HEAD") return httplib::Server::HandlerResponse::Unhandled;
    // Read-only: commands stay with the PLC.
    tl_close = true;
    res.status = 405;
    res.set_header("Allow", "GET, HEAD");
    res.set_header("Connection", "close");
    res.set_content("405 Method Not Allowed: this server is read-only\n", "text/plain");
    return httplib::Server::HandlerResponse::Handled;
  });
  s.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return;
    const char* why = res.status == 404 ? "Not Found" : res.status == 400 ? "Bad Request" : "Error";
    res.set_content(std::to_string(res.status) + " " + why + "\n", "text/plain");
  });
  s.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
    counters_.requests.fetch_add(1, std::memory_order_relaxed);
    switch (res.status) {
      case 400:
      case 414: counters_.bad_request.fetch_add(1, std::memory_order_relaxed); break;
      case 404: counters_.not_found.fetch_add(1, std::memory_order_relaxed); break;
      case 405: counters_.method_not_allowed.fetch_add(1, std::memory_order_relaxed); break;
      default: break;
    }
    spdlog::debug("http: {}:{} {} {} -> {} ({} bytes)", req.remote_addr, req.remote_port, req.method, req.path,
                  res.status, res.body.empty() ? res.content_length_ : res.body.size());
  });
}

HttpServer::~HttpServer() { stop(); }

void HttpServer::get(const std::string& path, HttpHandler handler) {
  static const std::regex special(R"([.^$|()\[\]{}*+?\\])");
  const std::string pattern = std::regex_replace(path, special, R"(\$&)");
  impl_->Get(pattern, [h = std::move(handler)](const httplib::Request& rq, httplib::Response& rs) {
    HttpRequest r;
    r.method = rq.method;
    r.path = rq.path;
    for (const auto& [k, v] : rq.params) r.query.emplace(k, v);
    for (const auto& [k, v] : rq.headers) r.headers.emplace(k, v);
    r.remote = rq.remote_addr + ":" + std::to_string(rq.remote_port);
    HttpResponse o;
    h(r, o);
    rs.status = o.status;
    for (const auto& [k, v] : o.headers) rs.set_header(k, v);
    if (o.shared.empty()) {
      rs.set_content(std::move(o.body), o.content_type.c_str());
      return;
    }
    auto parts = std::make_shared<std::vector<std::shared_ptr<const std::string>>>();
    parts->reserve(o.shared.size() + 1);
    std::size_t total = o.body.size();
    if (!o.body.empty()) parts->push_back(std::make_shared<const std::string>(std::move(o.body)));
    for (auto& p : o.shared) {
      if (!p || p->empty()) continue;
      total += p->size();
      parts->push_back(std::move(p));
    }
    if (total == 0) {
      rs.set_content(std::string(), o.content_type.c_str());
      return;
    }
    // Written from the parts themselves: httplib asks for `want` bytes from
    // `offset` on, in as many calls as the socket takes.
    rs.set_content_provider(total, o.content_type, [parts](std::size_t offset, std::size_t want, httplib::DataSink& sink) {
      for (const auto& p : *parts) {
        if (offset >= p->size()) {
          offset -= p->size();
          continue;
        }
        const std::size_t n = std::min(want, p->size() - offset);
        if (!sink.write(p->data() + offset, n)) return false;
        want -= n;
        offset = 0;
        if (want == 0) break;
      }
      return true;
    });
  });
}

void HttpServer::start() {
  Impl& s = *impl_;
  if (cfg_.port == 0) {
    s.port_ = s.bind_to_any_port(cfg_.bind);
    if (s.port_ < 0) throw std::runtime_error("web: cannot bind " + cfg_.bind + " (any port)");
  } else {
    if (!s.bind_to_port(cfg_.bind, cfg_.port))
      throw std::runtime_error("web: cannot bind " + cfg_.bind + ":" + std::to_string(cfg_.port) + ": " +
                               std::strerror(errno));
    s.port_ = cfg_.port;
  }
  // httplib listens with a backlog of 5 (CPPHTTPLIB_LISTEN_BACKLOG, compiled
  // into Debian's library). A burst of more connections than that (browser
  // tabs, a scraper, the web test's 40 at once) waited in SYN retries (1 s,
  // then 3 s) instead of being served or refused at once, and meanwhile the
  // silent ones' header timeouts freed slots, so clients beyond max_clients
  // were served late rather than refused. Listening again on the bound
  // socket sets the backlog.
  const int backlog = std::min(SOMAXCONN, 4 * cfg_.max_clients + 16);
  if (s.listen_fd_ < 0 || ::listen(s.listen_fd_, backlog) != 0)
    spdlog::warn("web: the listen backlog stays httplib's 5: {}", s.listen_fd_ < 0 ? "no socket" : std::strerror(errno));
  // The accepting thread keeps the process' priority: it only accepts and
  // writes the 503s, and a niced one let the listen backlog fill on a busy
  // box, so that clients beyond max_clients waited in SYN retries instead of
  // being refused at once.
  // spdlog's registry is created on first use, inside libspdlog: made here,
  // before the server's threads, it is never first created on one of them
  // while another logs (a hand-over ThreadSanitizer cannot see in the
  // uninstrumented library).
  spdlog::default_logger_raw();
  s.thread_ = std::thread([&s] { s.listen_after_bind(); });
  // httplib's stop() only ends a listener that is already running.
  const auto until = Clock::now() + std::chrono::seconds(2);
  while (!s.is_running() && Clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void HttpServer::stop() {
  Impl& s = *impl_;
  if (!s.thread_.joinable()) return;
  s.stopping_ = true;
  if (s.stop_fd_ >= 0) {
    const std::uint64_t one = 1;
    (void)!::write(s.stop_fd_, &one, sizeof one);
  }
  s.stop();
  s.thread_.join();
}

int HttpServer::port() const { return impl_->port_; }

int HttpServer::listen_backlog() const {
  // For a listening socket Linux reports the accept queue's limit in tcpi_sacked.
  tcp_info info{};
  socklen_t len = sizeof info;
  if (impl_->listen_fd_ < 0 || ::getsockopt(impl_->listen_fd_, IPPROTO_TCP, TCP_INFO, &info, &len) != 0) return -1;
  return static_cast<int>(info.tcpi_sacked);
}

}  // namespace tdh::drivers::http
