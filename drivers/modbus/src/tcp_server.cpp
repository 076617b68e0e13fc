#include "tdh/drivers/modbus/request.hpp"
#include "tdh/drivers/modbus/server.hpp"
#include "tdh/plc/names.hpp"

#include <spdlog/spdlog.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <vector>

namespace tdh::drivers::modbus {

namespace {

constexpr std::size_t kMbapLength = 7;  // transaction, protocol, length, unit
// Refusals from one address are logged at once, then summed and logged at
// most this often: a host retrying a refused write every scan must not fill
// the journal, and the engineer still sees who it is.
constexpr std::int64_t kRefusalLogIntervalNs = 10'000'000'000;
// The refusal counters are published in the input block at most this often.
constexpr std::int64_t kDiagnosticPeriodNs = 50'000'000;

struct Connection {
  int fd = -1;
  std::uint32_t address = 0;  // IPv4, host byte order
  ClientRights rights;
  std::string peer;  // "ip:port", built once at accept for the log lines
  std::array<std::uint8_t, MODBUS_TCP_MAX_ADU_LENGTH> buf{};
  std::size_t len = 0;
  std::int64_t last_activity_ns = 0;
  std::int64_t frame_start_ns = 0;  // first byte of the frame now being assembled
};

std::string peer_name(const sockaddr_in& a) {
  char ip[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &a.sin_addr, ip, sizeof ip);
  return std::string(ip) + ":" + std::to_string(ntohs(a.sin_port));
}

std::int64_t seconds_to_ns(double s) { return static_cast<std::int64_t>(s * 1e9); }

// Rate-limited log of refusals, per address and kind ("write", "read",
// "connection"). Bounded: beyond kSources distinct sources the one logged
// longest ago is reported and replaced, so a scan of the whole subnet costs
// a fixed amount of memory.
class RefusalLog {
 public:
  void note(std::uint32_t address, const char* kind, const std::string& first_text, std::int64_t now) {
    for (auto& s : sources_) {
      if (s.address == address && s.kind == kind) {
        if (now - s.logged_ns >= kRefusalLogIntervalNs) {
          report(s, now, 1);
        } else {
          ++s.suppressed;
        }
        return;
      }
    }
    if (sources_.size() >= kSources) {
      auto oldest = std::min_element(sources_.begin(), sources_.end(),
                                     [](const Source& a, const Source& b) { return a.logged_ns < b.logged_ns; });
      if (oldest->suppressed > 0) report(*oldest, now, 0);
      sources_.erase(oldest);
    }
    spdlog::warn("modbus TCP: refused {} from {}: {} (further refusals from it are summed every {} s)", kind,
                 ipv4_to_string(address), first_text, kRefusalLogIntervalNs / 1'000'000'000);
    sources_.push_back({address, kind, now, 0});
  }
  // Reports the sums of sources quiet for a whole interval and forgets them.
  void flush(std::int64_t now) {
    for (std::size_t i = sources_.size(); i-- > 0;) {
      Source& s = sources_[i];
      if (now - s.logged_ns < kRefusalLogIntervalNs) continue;
      if (s.suppressed > 0) report(s, now, 0);
      sources_.erase(sources_.begin() + static_cast<std::ptrdiff_t>(i));
    }
  }

 private:
  struct Source {
    std::uint32_t address;
    const char* kind;
    std::int64_t logged_ns;
    std::uint64_t suppressed;
  };
  static constexpr std::size_t kSources = 32;
  void report(Source& s, std::int64_t now, std::uint64_t extra) {
    spdlog::warn("modbus TCP: refused {} more {}s from {} in the last {:.0f} s", s.suppressed + extra, s.kind,
                 ipv4_to_string(s.address), static_cast<double>(now - s.logged_ns) * 1e-9);
    s.logged_ns = now;
    s.suppressed = 0;
  }
  std::vector<Source> sources_;
};

std::string refused_request_text(const std::uint8_t* pdu, std::size_t pdu_len, const AccessPolicy& access) {
  char buf[160];
  const unsigned fc = pdu[0];
  const unsigned address = pdu_len >= 3 ? static_cast<unsigned>((pdu[1] << 8) | pdu[2]) : 0u;
  const bool write = is_write_function(pdu[0]);
  const std::string list = write ? (access.write_clients ? access.write_clients->to_string() : "")
                                 : (access.read_clients ? access.read_clients->to_string() : "");
  std::snprintf(buf, sizeof buf, "FC%02u at %u, exception 01: not in modbus_tcp.%s (%s)", fc, address,
                write ? "write_clients" : "read_clients", list.c_str());
  return buf;
}

}  // namespace

// The serving thread's state. The request path (epoll_wait, recv, framing,
// read_words, modbus_reply's send) allocates nothing, takes no lock shared
// with the publisher and logs nothing: the interest set lives in the kernel
// (epoll) instead of a pollfd vector rebuilt per wake-up, connections sit in
// a vector reserved for max_clients at start, and the reply is built from a
// stack copy of the requested words. Only accept, drop and timeouts
// allocate or log.
// One thread serves every client: answering a request costs about 2 us of
// server time (bench/modbus: the answer path alone, the same as libmodbus'
// modbus_reply), so a request that arrives while another is being answered
// waits at most that; a thread per client would only add context switches
// on the box's two cores.
struct TcpServer::Impl {
  int listen_fd = -1;
  int wake_fd = -1;
  int epoll_fd = -1;
  ContextPtr ctx;  // TCP backend used to build replies on each connection's socket
  std::vector<std::unique_ptr<Connection>> conns;
  std::atomic<std::uint64_t> requests{0}, exceptions{0}, writes{0}, connections{0}, refused{0}, dropped{0},
      idle_closed{0}, active{0}, writes_refused{0};
  RefusalLog refusal_log;
  // The diagnostic entries of the map (absent in older maps: not published).
  const plc::Entry* diag_writes = nullptr;
  const plc::Entry* diag_connections = nullptr;
  bool diag_dirty = false;
  std::int64_t diag_published_ns = 0;
  ~Impl() {
    if (ctx) modbus_set_socket(ctx.get(), -1);  // the sockets are ours, not the context's
    for (auto& c : conns) ::close(c->fd);
    for (int fd : {listen_fd, wake_fd, epoll_fd}) {
      if (fd >= 0) ::close(fd);
    }
  }
};

TcpServer::TcpServer(plc::RegisterImage& image, TcpServerConfig cfg)
    : image_(image), cfg_(std::move(cfg)), impl_(std::make_unique<Impl>()) {}

TcpServer::~TcpServer() { stop(); }

void TcpServer::start() {
  if (thread_.joinable()) return;
  Impl& im = *impl_;
  im.ctx = make_tcp_context("127.0.0.1", cfg_.port);
  im.listen_fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (im.listen_fd < 0) throw std::runtime_error(std::string("modbus TCP: socket: ") + std::strerror(errno));
  int one = 1;
  ::setsockopt(im.listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(cfg_.port);
  if (::inet_pton(AF_INET, cfg_.bind.c_str(), &addr.sin_addr) != 1) {
    throw std::runtime_error("modbus TCP: bind address '" + cfg_.bind + "' is not an IPv4 address");
  }
  if (::bind(im.listen_fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    throw std::runtime_error("modbus TCP: cannot bind " + cfg_.bind + ":" + std::to_string(cfg_.port) + ": " +
                             std::strerror(errno));
  }
  if (::listen(im.listen_fd, 16) != 0) throw std::runtime_error(std::string("modbus TCP: listen: ") + std::strerror(errno));
  socklen_t alen = sizeof addr;
  ::getsockname(im.listen_fd, reinterpret_cast<sockaddr*>(&addr), &alen);
  bound_port_ = ntohs(addr.sin_port);
  im.wake_fd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  im.epoll_fd = ::epoll_create1(EPOLL_CLOEXEC);
  if (im.wake_fd < 0 || im.epoll_fd < 0) {
    throw std::runtime_error(std::string("modbus TCP: eventfd/epoll: ") + std::strerror(errno));
  }
  // data.ptr: the Connection, or nullptr for the listening socket and the
  // address of wake_fd for the stop event.
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.ptr = nullptr;
  ::epoll_ctl(im.epoll_fd, EPOLL_CTL_ADD, im.listen_fd, &ev);
  ev.data.ptr = &im.wake_fd;
  ::epoll_ctl(im.epoll_fd, EPOLL_CTL_ADD, im.wake_fd, &ev);
  im.conns.reserve(static_cast<std::size_t>(cfg_.max_clients));
  im.diag_writes = image_.map().find(plc::names::modbus_writes_refused);
  im.diag_connections = image_.map().find(plc::names::modbus_connections_refused);
  stop_ = false;
  spdlog::info("modbus TCP: serving {} input + {} holding registers on {}:{} (max {} clients, {} per address, "
               "idle timeout {} s)",
               image_.map().input_size(), image_.map().holding_size(), cfg_.bind, bound_port_, cfg_.max_clients,
               cfg_.max_clients_per_address, cfg_.idle_timeout_s);
  const auto& acc = cfg_.access;
  if (acc.write_clients) {
    spdlog::info("modbus TCP: writes only from {}", acc.write_clients->to_string());
  } else if (acc.read_clients) {
    spdlog::info("modbus TCP: reads and writes only from {}", acc.read_clients->to_string());
  } else {
    spdlog::warn("modbus TCP: any client that reaches {}:{} may write (set modbus_tcp.write_clients to the PLC's "
                 "address at commissioning)", cfg_.bind, bound_port_);
  }
  if (acc.write_clients && acc.read_clients) {
    spdlog::info("modbus TCP: reads also from {}", acc.read_clients->to_string());
  }
  thread_ = std::thread([this] { run(); });
}

void TcpServer::stop() {
  if (!thread_.joinable()) return;
  stop_ = true;
  std::uint64_t one = 1;
  [[maybe_unused]] ssize_t n = ::write(impl_->wake_fd, &one, sizeof one);
  thread_.join();
}

ServerStats TcpServer::stats() const {
  const Impl& im = *impl_;
  ServerStats s;
  s.requests = im.requests;
  s.exceptions = im.exceptions;
  s.writes = im.writes;
  s.connections = im.connections;
  s.refused = im.refused;
  s.writes_refused = im.writes_refused;
  s.dropped = im.dropped;
  s.idle_closed = im.idle_closed;
  s.active = im.active;
  return s;
}

void TcpServer::run() {
  Impl& im = *impl_;
  const std::int64_t frame_timeout_ns = seconds_to_ns(cfg_.frame_timeout_s);
  const std::int64_t idle_timeout_ns = seconds_to_ns(cfg_.idle_timeout_s);
  auto drop = [&](Connection* c, const char* why, bool garbage) {
    if (garbage) {
      spdlog::warn("modbus TCP: dropping {}: {}", c->peer, why);
      ++im.dropped;
    } else {
      spdlog::info("modbus TCP: {} {}", c->peer, why);
    }
    ::epoll_ctl(im.epoll_fd, EPOLL_CTL_DEL, c->fd, nullptr);
    ::close(c->fd);
    auto it = std::find_if(im.conns.begin(), im.conns.end(), [c](const auto& p) { return p.get() == c; });
    im.conns.erase(it);
    im.active = im.conns.size();
  };

  // Serves every complete frame in the connection's buffer (a client may
  // pipeline requests). False: the connection was dropped.
  auto serve = [&](Connection* c, std::int64_t now) {
    while (c->len >= kMbapLength) {
      const int flen = tcp_frame_length(c->buf.data(), c->len);
      if (flen < 0) {
        drop(c, "not a Modbus TCP frame (bad MBAP header)", true);
        return false;
      }
      if (flen == 0) break;
      const auto frame = static_cast<std::size_t>(flen);
      modbus_set_socket(im.ctx.get(), c->fd);
      // Counted before the exception reply goes out, so a client that has it
      // finds it counted.
      if (frame > kMbapLength && is_write_function(c->buf[kMbapLength]) && !c->rights.write) ++im.writes_refused;
      const RequestResult r =
          handle_request(im.ctx.get(), c->buf.data(), flen, image_, now, c->rights);
      ++im.requests;
      if (r.outcome == RequestResult::Outcome::exception) ++im.exceptions;
      if (r.outcome == RequestResult::Outcome::refused) {
        // Rare by design (a misconfigured or hostile host): the log and the
        // counters may allocate here.
        ++im.exceptions;
        const bool write = is_write_function(r.function);
        im.diag_dirty = true;
        im.refusal_log.note(c->address, write ? "write" : "read",
                            refused_request_text(c->buf.data() + kMbapLength, frame - kMbapLength, cfg_.access),
                            now);
      }
      if (r.wrote) ++im.writes;
      if (r.outcome == RequestResult::Outcome::malformed) {
        drop(c, "frame length does not match its function", true);
        return false;
      }
      if (r.outcome == RequestResult::Outcome::send_failed) {
        drop(c, "reply could not be sent", false);
        return false;
      }
      std::memmove(c->buf.data(), c->buf.data() + frame, c->len - frame);
      c->len -= frame;
      c->frame_start_ns = now;
    }
    return true;
  };

  auto accept_one = [&](std::int64_t now) {
    sockaddr_in peer{};
    socklen_t plen = sizeof peer;
    const int fd = ::accept4(im.listen_fd, reinterpret_cast<sockaddr*>(&peer), &plen, SOCK_CLOEXEC);
    if (fd < 0) return;
    const std::uint32_t address = ntohl(peer.sin_addr.s_addr);
    const ClientRights rights = cfg_.access.rights_of(address);
    const auto same_address = std::count_if(im.conns.begin(), im.conns.end(),
                                            [&](const auto& c) { return c->address == address; });
    const char* why = nullptr;
    std::string text;
    if (!rights.read && !rights.write) {
      why = "not in modbus_tcp.read_clients or write_clients";
    } else if (static_cast<int>(im.conns.size()) >= cfg_.max_clients) {
      why = "max_clients reached";
    } else if (same_address >= cfg_.max_clients_per_address) {
      why = "max_clients_per_address reached for it";
    }
    if (why != nullptr) {
      ++im.refused;  // before the close, so a client that sees it closed finds it counted
      ::close(fd);
      im.diag_dirty = true;
      im.refusal_log.note(address, "connection",
                          "port " + std::to_string(ntohs(peer.sin_port)) + " closed: " + why + " (" +
                              std::to_string(im.conns.size()) +
                              " connected, " + std::to_string(same_address) + " from this address)",
                          now);
      return;
    }
    int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    // A client that stops reading must not stall the server thread.
    timeval tv{0, 200000};
    ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
    auto c = std::make_unique<Connection>();
    c->fd = fd;
    c->address = address;
    c->rights = rights;
    c->peer = peer_name(peer);
    c->last_activity_ns = now;
    epoll_event ev{};
    ev.events = EPOLLIN;  // a hang-up shows as readable: recv returns 0
    ev.data.ptr = c.get();
    if (::epoll_ctl(im.epoll_fd, EPOLL_CTL_ADD, fd, &ev) != 0) {
      spdlog::error("modbus TCP: epoll_ctl: {}", std::strerror(errno));
      ::close(fd);
      return;
    }
    im.conns.push_back(std::move(c));
    ++im.connections;
    im.active = im.conns.size();
    spdlog::info("modbus TCP: client {} connected ({} active){}", im.conns.back()->peer, im.conns.size(),
                 rights.write ? "" : ", read only");
  };

  std::array<epoll_event, 16> events;
  while (!stop_) {
    const int n = ::epoll_wait(im.epoll_fd, events.data(), static_cast<int>(events.size()), 100);
    if (n < 0 && errno != EINTR) {
      spdlog::error("modbus TCP: epoll_wait: {}", std::strerror(errno));
      break;
    }
    const std::int64_t now = plc::RegisterImage::now_ns();
    bool pending_accept = false;
    for (int k = 0; k < n; ++k) {
      void* tag = events[static_cast<std::size_t>(k)].data.ptr;
      if (tag == nullptr) {
        pending_accept = true;  // after the requests of this wake-up: they are waiting already
        continue;
      }
      if (tag == &im.wake_fd) continue;  // stop_ is checked by the loop
      auto* c = static_cast<Connection*>(tag);
      const std::uint32_t what = events[static_cast<std::size_t>(k)].events;
      if (what & EPOLLERR) {
        drop(c, "socket error", false);
        continue;
      }
      const ssize_t got = ::recv(c->fd, c->buf.data() + c->len, c->buf.size() - c->len, MSG_DONTWAIT);
      if (got == 0 || (got < 0 && errno != EAGAIN && errno != EINTR)) {
        if (c->len > 0) {
          drop(c, "closed in the middle of a request", true);
        } else {
          drop(c, "disconnected", false);
        }
        continue;
      }
      if (got < 0) continue;
      if (c->len == 0) c->frame_start_ns = now;
      c->len += static_cast<std::size_t>(got);
      c->last_activity_ns = now;
      serve(c, now);
    }

    // Timeouts: an unfinished frame, or a silent client.
    for (std::size_t i = im.conns.size(); i-- > 0;) {
      Connection* c = im.conns[i].get();
      if (c->len > 0 && now - c->frame_start_ns > frame_timeout_ns) {
        drop(c, "truncated frame (timeout)", true);
      } else if (now - c->last_activity_ns > idle_timeout_ns) {
        ++im.idle_closed;
        drop(c, "idle timeout, closed", false);
      }
    }
    if (pending_accept) accept_one(now);
    im.refusal_log.flush(now);
    if (im.diag_dirty && now - im.diag_published_ns >= kDiagnosticPeriodNs) {
      // Counters wrap at 16 bits as the map's wrapping u16 entries do.
      const auto wrap = [](std::uint64_t v) { return static_cast<double>(v & 0xFFFFu); };
      image_.update_input([&](plc::InputUpdate& u) {
        if (im.diag_writes) u.set(im.diag_writes->name, wrap(im.writes_refused));
        if (im.diag_connections) u.set(im.diag_connections->name, wrap(im.refused));
      });
      im.diag_dirty = false;
      im.diag_published_ns = now;
    }
  }
  modbus_set_socket(im.ctx.get(), -1);
  for (auto& c : im.conns) ::close(c->fd);
  im.conns.clear();
  im.active = 0;
}

}  // namespace tdh::drivers::modbus
