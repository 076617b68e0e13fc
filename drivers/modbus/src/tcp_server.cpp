#include "tdh/drivers/modbus/request.hpp"
#include "tdh/drivers/modbus/server.hpp"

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
#include <cstring>
#include <memory>
#include <stdexcept>
#include <vector>

namespace tdh::drivers::modbus {

namespace {

constexpr std::size_t kMbapLength = 7;  // transaction, protocol, length, unit

struct Connection {
  int fd = -1;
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
      idle_closed{0}, active{0};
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
  stop_ = false;
  spdlog::info("modbus TCP: serving {} input + {} holding registers on {}:{} (max {} clients, idle timeout {} s)",
               image_.map().input_size(), image_.map().holding_size(), cfg_.bind, bound_port_, cfg_.max_clients,
               cfg_.idle_timeout_s);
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
  return {im.requests, im.exceptions, im.writes, im.connections, im.refused, im.dropped, im.idle_closed, im.active};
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
      const std::uint16_t protocol = static_cast<std::uint16_t>((c->buf[2] << 8) | c->buf[3]);
      const std::uint16_t mbap_len = static_cast<std::uint16_t>((c->buf[4] << 8) | c->buf[5]);
      if (protocol != 0 || mbap_len < 2 || mbap_len > MODBUS_TCP_MAX_ADU_LENGTH - 6) {
        drop(c, "not a Modbus TCP frame (bad MBAP header)", true);
        return false;
      }
      const std::size_t frame = 6u + mbap_len;
      if (c->len < frame) break;
      modbus_set_socket(im.ctx.get(), c->fd);
      const RequestResult r = handle_request(im.ctx.get(), c->buf.data(), static_cast<int>(frame), image_, now);
      ++im.requests;
      if (r.outcome == RequestResult::Outcome::exception) ++im.exceptions;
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
    if (static_cast<int>(im.conns.size()) >= cfg_.max_clients) {
      spdlog::warn("modbus TCP: refusing {}: {} clients already connected", peer_name(peer), cfg_.max_clients);
      ::close(fd);
      ++im.refused;
      return;
    }
    int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    // A client that stops reading must not stall the server thread.
    timeval tv{0, 200000};
    ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
    auto c = std::make_unique<Connection>();
    c->fd = fd;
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
    spdlog::info("modbus TCP: client {} connected ({} active)", im.conns.back()->peer, im.conns.size());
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
  }
  modbus_set_socket(im.ctx.get(), -1);
  for (auto& c : im.conns) ::close(c->fd);
  im.conns.clear();
  im.active = 0;
}

}  // namespace tdh::drivers::modbus
