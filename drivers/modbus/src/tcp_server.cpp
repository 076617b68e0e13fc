#include "tdh/drivers/modbus/request.hpp"
#include "tdh/drivers/modbus/server.hpp"

#include <spdlog/spdlog.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <vector>

namespace tdh::drivers::modbus {

namespace {

constexpr std::size_t kMbapLength = 7;  // transaction, protocol, length, unit

struct Connection {
  int fd = -1;
  std::string peer;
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

struct TcpServer::Impl {
  int listen_fd = -1;
  int wake_fd = -1;
  ContextPtr ctx;  // TCP backend used to build replies on each connection's socket
  std::vector<Connection> conns;
  std::atomic<std::uint64_t> requests{0}, exceptions{0}, writes{0}, connections{0}, refused{0}, dropped{0},
      idle_closed{0}, active{0};
  ~Impl() {
    if (ctx) modbus_set_socket(ctx.get(), -1);  // the sockets are ours, not the context's
    for (auto& c : conns) ::close(c.fd);
    if (listen_fd >= 0) ::close(listen_fd);
    if (wake_fd >= 0) ::close(wake_fd);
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
  std::vector<pollfd> fds;
  auto drop = [&](std::size_t i, const char* why, bool garbage) {
    if (garbage) {
      spdlog::warn("modbus TCP: dropping {}: {}", im.conns[i].peer, why);
      ++im.dropped;
    } else {
      spdlog::info("modbus TCP: {} {}", im.conns[i].peer, why);
    }
    ::close(im.conns[i].fd);
    im.conns.erase(im.conns.begin() + static_cast<std::ptrdiff_t>(i));
    im.active = im.conns.size();
  };

  while (!stop_) {
    fds.clear();
    fds.push_back({im.listen_fd, POLLIN, 0});
    fds.push_back({im.wake_fd, POLLIN, 0});
    for (const auto& c : im.conns) fds.push_back({c.fd, POLLIN, 0});
    const int rc = ::poll(fds.data(), fds.size(), 100);
    if (rc < 0 && errno != EINTR) {
      spdlog::error("modbus TCP: poll: {}", std::strerror(errno));
      break;
    }
    const std::int64_t now = plc::RegisterImage::now_ns();

    // Serve the connections polled this round (indices shift when one is dropped, so go backwards).
    for (std::size_t k = fds.size(); k-- > 2;) {
      const std::size_t i = k - 2;
      if (i >= im.conns.size() || fds[k].revents == 0) continue;
      Connection& c = im.conns[i];
      if (fds[k].revents & (POLLERR | POLLNVAL)) {
        drop(i, "socket error", false);
        continue;
      }
      const ssize_t n = ::recv(c.fd, c.buf.data() + c.len, c.buf.size() - c.len, MSG_DONTWAIT);
      if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR)) {
        if (c.len > 0) {
          drop(i, "closed in the middle of a request", true);
        } else {
          drop(i, "disconnected", false);
        }
        continue;
      }
      if (n < 0) continue;
      if (c.len == 0) c.frame_start_ns = now;
      c.len += static_cast<std::size_t>(n);
      c.last_activity_ns = now;
      // Every complete frame in the buffer (a client may pipeline requests).
      while (c.len >= kMbapLength) {
        const std::uint16_t protocol = static_cast<std::uint16_t>((c.buf[2] << 8) | c.buf[3]);
        const std::uint16_t mbap_len = static_cast<std::uint16_t>((c.buf[4] << 8) | c.buf[5]);
        if (protocol != 0 || mbap_len < 2 || mbap_len > MODBUS_TCP_MAX_ADU_LENGTH - 6) {
          drop(i, "not a Modbus TCP frame (bad MBAP header)", true);
          break;
        }
        const std::size_t frame = 6u + mbap_len;
        if (c.len < frame) break;
        modbus_set_socket(im.ctx.get(), c.fd);
        RequestResult r = handle_request(im.ctx.get(), c.buf.data(), static_cast<int>(frame), image_, now);
        ++im.requests;
        if (r.outcome == RequestResult::Outcome::exception) ++im.exceptions;
        if (r.wrote) ++im.writes;
        if (r.outcome == RequestResult::Outcome::malformed) {
          drop(i, "frame length does not match its function", true);
          break;
        }
        if (r.outcome == RequestResult::Outcome::send_failed) {
          drop(i, "reply could not be sent", false);
          break;
        }
        std::memmove(c.buf.data(), c.buf.data() + frame, c.len - frame);
        c.len -= frame;
        c.frame_start_ns = now;
      }
    }

    // Timeouts: an unfinished frame, or a silent client.
    for (std::size_t i = im.conns.size(); i-- > 0;) {
      const Connection& c = im.conns[i];
      if (c.len > 0 && now - c.frame_start_ns > seconds_to_ns(cfg_.frame_timeout_s)) {
        drop(i, "truncated frame (timeout)", true);
      } else if (now - c.last_activity_ns > seconds_to_ns(cfg_.idle_timeout_s)) {
        ++im.idle_closed;
        drop(i, "idle timeout, closed", false);
      }
    }

    if (fds[0].revents & POLLIN) {
      sockaddr_in peer{};
      socklen_t plen = sizeof peer;
      const int fd = ::accept4(im.listen_fd, reinterpret_cast<sockaddr*>(&peer), &plen, SOCK_CLOEXEC);
      if (fd >= 0) {
        if (static_cast<int>(im.conns.size()) >= cfg_.max_clients) {
          spdlog::warn("modbus TCP: refusing {}: {} clients already connected", peer_name(peer), cfg_.max_clients);
          ::close(fd);
          ++im.refused;
        } else {
          int one = 1;
          ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
          // A client that stops reading must not stall the server thread.
          timeval tv{0, 200000};
          ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
          Connection c;
          c.fd = fd;
          c.peer = peer_name(peer);
          c.last_activity_ns = now;
          im.conns.push_back(std::move(c));
          ++im.connections;
          im.active = im.conns.size();
          spdlog::info("modbus TCP: client {} connected ({} active)", im.conns.back().peer, im.conns.size());
        }
      }
    }
  }
  modbus_set_socket(im.ctx.get(), -1);
  for (auto& c : im.conns) ::close(c.fd);
  im.conns.clear();
  im.active = 0;
}

}  // namespace tdh::drivers::modbus
