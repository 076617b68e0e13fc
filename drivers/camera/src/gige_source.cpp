#include "tdh/drivers/camera/gige_source.hpp"

#include <arv.h>
#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <functional>
#include <sstream>

namespace tdh::drivers::camera {

const char* to_string(Side s) { return s == Side::left ? "left" : "right"; }

namespace {

// GError to a message, clearing it.
std::string take(GError*& e) {
  std::string m = e != nullptr && e->message != nullptr ? e->message : "unknown error";
  g_clear_error(&e);
  return m;
}

struct GObjectUnref {
  void operator()(void* p) const {
    if (p != nullptr) g_object_unref(p);
  }
};

void sleep_until_ns(std::int64_t t_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

// The interface holding the local IPv4 address `local` and its MTU, for the
// packet-size check; false when no interface has it.
bool interface_of(const std::string& local, std::string& name, int& mtu) {
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return false;
  bool found = false;
  for (ifaddrs* a = list; a != nullptr && !found; a = a->ifa_next) {
    if (a->ifa_addr == nullptr || a->ifa_addr->sa_family != AF_INET) continue;
    char buf[INET_ADDRSTRLEN] = {};
    inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(a->ifa_addr)->sin_addr, buf, sizeof buf);
    if (local != buf) continue;
    name = a->ifa_name;
    found = true;
  }
  freeifaddrs(list);
  if (!found) return false;
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  ifreq req{};
  // The label of an alias ("lo:1") names its interface before the colon.
  const std::string base = name.substr(0, name.find(':'));
  std::strncpy(req.ifr_name, base.c_str(), IFNAMSIZ - 1);
  const bool ok = ioctl(fd, SIOCGIFMTU, &req) == 0;
  close(fd);
  if (ok) mtu = req.ifr_mtu;
  return ok;
}

// The box's address on the route towards `remote` (IPv4): a connected UDP
// socket picks it without sending anything.
std::string local_address_towards(const std::string& remote, std::string& error) {
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(3956);  // GVCP
  if (inet_pton(AF_INET, remote.c_str(), &to.sin_addr) != 1) {
    error = "'" + remote + "' is not an IPv4 address";
    return {};
  }
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    error = std::string("socket: ") + std::strerror(errno);
    return {};
  }
  std::string out;
  if (connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to) != 0) {
    error = "no route to " + remote + ": " + std::strerror(errno);
  } else {
    sockaddr_in me{};
    socklen_t len = sizeof me;
    getsockname(fd, reinterpret_cast<sockaddr*>(&me), &len);
    char buf[INET_ADDRSTRLEN] = {};
    inet_ntop(AF_INET, &me.sin_addr, buf, sizeof buf);
    out = buf;
  }
  close(fd);
  return out;
}

// Whether a GigE Vision device answers GVCP at `address` within timeout_ms:
// one READREG of the bootstrap Version register (GigE Vision 2.0, 0x0000) on
// a socket of our own. Aravis' open waits out its full control timeout
// (seconds) for an absent camera, and must not do so while it holds the
// creation lock the other camera's open needs.
bool gvcp_answers(const std::string& address, int timeout_ms, std::string& error) {
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(3956);
  if (inet_pton(AF_INET, address.c_str(), &to.sin_addr) != 1) {
    error = "'" + address + "' is not an IPv4 address";
    return false;
  }
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    error = std::string("socket: ") + std::strerror(errno);
    return false;
  }
  // GVCP command header: key 0x42, flags (ack wanted), command READREG
  // 0x0080, payload length 4, request id; then the register address.
  const std::uint8_t cmd[12] = {0x42, 0x01, 0x00, 0x80, 0x00, 0x04, 0x7d, 0x01, 0x00, 0x00, 0x00, 0x00};
  bool ok = false;
  if (sendto(fd, cmd, sizeof cmd, 0, reinterpret_cast<sockaddr*>(&to), sizeof to) != static_cast<ssize_t>(sizeof cmd)) {
    error = "GVCP to " + address + ": " + std::strerror(errno);
  } else {
    const std::int64_t end = monotonic_ns() + static_cast<std::int64_t>(timeout_ms) * 1'000'000;
    while (!ok) {
      const std::int64_t left_ns = end - monotonic_ns();
      if (left_ns <= 0) break;
      timeval tv{};
      tv.tv_sec = static_cast<time_t>(left_ns / 1'000'000'000);
      tv.tv_usec = static_cast<suseconds_t>((left_ns % 1'000'000'000) / 1000);
      setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
      std::uint8_t ack[64];
      sockaddr_in from{};
      socklen_t len = sizeof from;
      const ssize_t n = recvfrom(fd, ack, sizeof ack, 0, reinterpret_cast<sockaddr*>(&from), &len);
      if (n < 0) break;
      // READREG_ACK 0x0081 for our request id, from the camera's address.
      ok = n >= 8 && ack[2] == 0x00 && ack[3] == 0x81 && ack[6] == 0x7d && ack[7] == 0x01 &&
           from.sin_addr.s_addr == to.sin_addr.s_addr;
    }
    if (!ok) error = "no GigE Vision camera answers (no GVCP reply within " + std::to_string(timeout_ms) + " ms)";
  }
  close(fd);
  return ok;
}

std::string fmt_num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

struct GigeSource::Camera {
  GigeSource* owner = nullptr;
  Side side = Side::left;
  GigeCameraId id;

  std::mutex mu;  // everything below
  ArvCamera* cam = nullptr;
  ArvStream* stream = nullptr;
  gulong lost_handler = 0;
  bool up = false;
  bool ever_up = false;
  std::int64_t up_since_ns = 0;
  std::int64_t last_image_ns = 0;
  std::int64_t next_attempt_ns = 0;
  std::string close_why;  // set: the supervisor closes the camera
  std::deque<std::int64_t> offsets;  // receive minus stamp, camera clock mode
  std::int64_t drop_logged_ns = 0;   // the journal's last line about a dropped image
  std::uint64_t drops_unlogged = 0;
  GigeCameraStats st;
  // The settings read back from the camera, the instant they were, and the
  // ones before (an image taken before that instant had those).
  double exposure_us = 0.0, gain = 0.0, prev_exposure_us = 0.0, prev_gain = 0.0;
  std::int64_t exposure_since_ns = 0;
  std::uint64_t exposure_gen = 0;  // the owner's exposure_gen_ these are of
  // Held around each GenICam access after the open (trigger, exposure): one
  // device's feature nodes are not accessed from two threads at once.
  std::mutex io_mu;

  std::atomic<bool> control_lost{false};
  std::condition_variable cv;  // wakes the supervisor
  std::thread supervisor, trigger;

  std::string name() const {
    std::string s = std::string(to_string(side)) + " camera (";
    if (!id.address.empty()) s += id.address;
    if (!id.address.empty() && !id.serial.empty()) s += ", ";
    if (!id.serial.empty()) s += "serial " + id.serial;
    return s + ")";
  }
};

namespace {

void on_stream_event(void* user, ArvStreamCallbackType type, ArvBuffer*) {
  if (type != ARV_STREAM_CALLBACK_TYPE_BUFFER_DONE) return;
  static_cast<std::function<void()>*>(user)->operator()();
}

void on_control_lost(ArvGvDevice*, gpointer user) {
  auto* flag = static_cast<std::atomic<bool>*>(user);
  flag->store(true);
}

}  // namespace

GigeSource::GigeSource(GigeSourceConfig cfg) : cfg_(std::move(cfg)) {
  exposure_us_ = cfg_.exposure_us;
  gain_ = cfg_.gain;
  for (int i = 0; i < 2; ++i) {
    cams_[i] = std::make_unique<Camera>();
    cams_[i]->owner = this;
    cams_[i]->side = i == 0 ? Side::left : Side::right;
    cams_[i]->id = i == 0 ? cfg_.left : cfg_.right;
  }
}

GigeSource::~GigeSource() { stop(); }

std::string GigeSource::describe() const {
  return "GigE Vision " + cams_[0]->name() + " and " + cams_[1]->name();
}

void GigeSource::notify() {
  {
    std::lock_guard lock(wake_mu_);
    ++wake_seq_;
  }
  wake_.notify_all();
}

SourceStatus GigeSource::open_camera(Camera& c) {
  const std::string who = c.name();
  auto fail = [&](const std::string& why) { return SourceStatus::failure(who + ": " + why); };
  GError* err = nullptr;
  if (!c.id.address.empty()) {
    std::string probe_error;
    if (!gvcp_answers(c.id.address, 300, probe_error)) return fail(probe_error);
  }
  std::unique_ptr<ArvCamera, GObjectUnref> cam;
  // Aravis builds its GenICam node tables lazily and not thread-safely: two
  // devices created at once corrupt them. One creation at a time.
  static std::mutex creation_mu;
  std::unique_lock creation(creation_mu);
  if (!c.id.address.empty()) {
    std::string route_error;
    const std::string local = local_address_towards(c.id.address, route_error);
    if (local.empty()) return fail(route_error);
    GInetAddress* ia = g_inet_address_new_from_string(local.c_str());
    GInetAddress* da = g_inet_address_new_from_string(c.id.address.c_str());
    ArvDevice* dev = arv_gv_device_new(ia, da, &err);
    g_object_unref(ia);
    g_object_unref(da);
    if (dev == nullptr) return fail("no GigE Vision camera answers (" + take(err) + ")");
    cam.reset(arv_camera_new_with_device(dev, &err));
    g_object_unref(dev);  // the camera holds its own reference
  } else {
    // By serial: Aravis' discovery on the box's interfaces lists the
    // cameras. Aravis opens a name only as "vendor-model-serial",
    // "vendor-serial", the user-defined name or the MAC, never the bare
    // serial number printed on the camera, so the serial is looked up in
    // the list and the camera opened by the id the list gives it.
    arv_update_device_list();
    std::string device_id, others;
    for (unsigned i = 0, n = arv_get_n_devices(); i < n; ++i) {
      const char* sn = arv_get_device_serial_nbr(i);
      const char* id = arv_get_device_id(i);
      const char* address = arv_get_device_address(i);
      if (sn != nullptr && id != nullptr && c.id.serial == sn) {
        device_id = id;
        break;
      }
      if (sn != nullptr) others += std::string(others.empty() ? "" : ", ") + sn + " at " + (address ? address : "?");
    }
    if (device_id.empty()) {
      return fail("no camera with serial number " + c.id.serial + " answers the discovery on the box's interfaces (" +
                  (others.empty() ? std::string("none answers") : "found: " + others) + ")");
    }
    cam.reset(arv_camera_new(device_id.c_str(), &err));
  }
  creation.unlock();
  if (!cam) return fail("cannot open (" + take(err) + ")");
  if (!arv_camera_is_gv_device(cam.get())) return fail("is not a GigE Vision camera");
  ArvCamera* k = cam.get();
  ArvDevice* device = arv_camera_get_device(k);

  const char* serial = arv_camera_get_device_serial_number(k, &err);
  if (serial == nullptr) return fail("cannot read its serial number (" + take(err) + ")");
  if (!c.id.serial.empty() && c.id.serial != serial) {
    return fail(std::string("answers with serial number ") + serial + ", not the configured " + c.id.serial +
                ": another camera (swapped, or a second device on the address); not used");
  }
  std::string firmware;
  for (const char* f : {"DeviceFirmwareVersion", "DeviceVersion"}) {
    if (!arv_device_is_feature_available(device, f, nullptr)) continue;
    const char* v = arv_device_get_string_feature_value(device, f, &err);
    if (v != nullptr) {
      firmware = v;
      break;
    }
    g_clear_error(&err);
  }

  // Packets larger than the MTU of the interface towards the camera are
  // dropped on the way, so every image would be incomplete: refuse the setting.
  {
    GSocketAddress* sa = arv_gv_device_get_interface_address(ARV_GV_DEVICE(device));
    std::string local;
    if (sa != nullptr) {
      gchar* s = g_inet_address_to_string(g_inet_socket_address_get_address(G_INET_SOCKET_ADDRESS(sa)));
      local = s;
      g_free(s);
    }
    std::string ifname;
    int mtu = 0;
    if (!local.empty() && interface_of(local, ifname, mtu) && cfg_.packet_size > mtu) {
      return fail("packet_size " + std::to_string(cfg_.packet_size) + " exceeds the MTU " + std::to_string(mtu) +
                  " of " + ifname + ", the interface towards the camera: such packets never arrive (use at most " +
                  std::to_string(mtu) + ", or jumbo frames on the interface)");
    }
  }
  gint64 imin = 0, imax = 0;
  arv_camera_get_integer_bounds(k, "GevSCPSPacketSize", &imin, &imax, &err);
  if (err != nullptr) return fail("refuses GevSCPSPacketSize (" + take(err) + ")");
  if (cfg_.packet_size < imin || cfg_.packet_size > imax) {
    return fail("packet_size " + std::to_string(cfg_.packet_size) + " is outside the camera's range " +
                std::to_string(imin) + ".." + std::to_string(imax));
  }
  arv_camera_gv_set_packet_size(k, cfg_.packet_size, &err);
  if (err != nullptr) return fail("refuses packet_size " + std::to_string(cfg_.packet_size) + " (" + take(err) + ")");
  const guint ps = arv_camera_gv_get_packet_size(k, &err);
  g_clear_error(&err);
  if (static_cast<int>(ps) != cfg_.packet_size) {
    return fail("packet_size reads back " + std::to_string(ps) + " after writing " + std::to_string(cfg_.packet_size));
  }
  if (cfg_.packet_delay_ns > 0) {
    arv_camera_gv_set_packet_delay(k, cfg_.packet_delay_ns, &err);
    if (err != nullptr) return fail("refuses the inter-packet delay GevSCPD (" + take(err) + ")");
  }

  arv_camera_set_pixel_format(k, ARV_PIXEL_FORMAT_MONO_8, &err);
  if (err != nullptr) return fail("refuses PixelFormat Mono8 (" + take(err) + ")");
  gint wmin = 0, wmax = 0, hmin = 0, hmax = 0;
  arv_camera_get_width_bounds(k, &wmin, &wmax, &err);
  if (err == nullptr) arv_camera_get_height_bounds(k, &hmin, &hmax, &err);
  if (err != nullptr) return fail("cannot read its ROI limits (" + take(err) + ")");
  const std::string roi = std::to_string(cfg_.width) + "x" + std::to_string(cfg_.height) + "+" +
                          std::to_string(cfg_.offset_x) + "+" + std::to_string(cfg_.offset_y);
  if (cfg_.width < wmin || cfg_.height < hmin || cfg_.offset_x + cfg_.width > wmax ||
      cfg_.offset_y + cfg_.height > hmax) {
    return fail("the ROI " + roi + " does not fit the camera (width " + std::to_string(wmin) + ".." +
                std::to_string(wmax) + ", height " + std::to_string(hmin) + ".." + std::to_string(hmax) +
                ", offset plus size within them)");
  }
  // The offsets come first to 0 so that any width up to the sensor's is valid.
  arv_camera_set_region(k, 0, 0, cfg_.width, cfg_.height, &err);
  if (err == nullptr) arv_camera_set_region(k, cfg_.offset_x, cfg_.offset_y, cfg_.width, cfg_.height, &err);
  if (err != nullptr) {
    return fail("refuses the ROI " + std::to_string(cfg_.width) + "x" + std::to_string(cfg_.height) + "+" +
                std::to_string(cfg_.offset_x) + "+" + std::to_string(cfg_.offset_y) + " (width " +
                std::to_string(wmin) + ".." + std::to_string(wmax) + ", height " + std::to_string(hmin) + ".." +
                std::to_string(hmax) + "): " + take(err));
  }
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(k, &x, &y, &w, &h, &err);
  g_clear_error(&err);
  if (x != cfg_.offset_x || y != cfg_.offset_y || w != cfg_.width || h != cfg_.height) {
    return fail("ROI reads back " + std::to_string(w) + "x" + std::to_string(h) + "+" + std::to_string(x) + "+" +
                std::to_string(y) + " after writing " + std::to_string(cfg_.width) + "x" + std::to_string(cfg_.height) +
                "+" + std::to_string(cfg_.offset_x) + "+" + std::to_string(cfg_.offset_y));
  }

  // The settings wanted now: the configured ones, or the auto-exposure's
  // last, so a camera back from a power cycle matches the other one.
  double exposure_us = 0.0, gain = 0.0;
  std::uint64_t exposure_gen = 0;
  {
    std::lock_guard lock(exposure_mu_);
    exposure_us = exposure_us_;
    gain = gain_;
    exposure_gen = exposure_gen_;
  }
  double lo = 0.0, hi = 0.0;
  arv_camera_get_exposure_time_bounds(k, &lo, &hi, &err);
  if (err != nullptr) return fail("has no exposure time control (" + take(err) + ")");
  if (exposure_us < lo || exposure_us > hi) {
    return fail("exposure_us " + fmt_num(exposure_us) + " is outside the camera's range " + fmt_num(lo) + ".." +
                fmt_num(hi));
  }
  arv_camera_set_exposure_time(k, exposure_us, &err);
  if (err != nullptr) return fail("refuses exposure_us " + fmt_num(exposure_us) + " (" + take(err) + ")");
  arv_camera_get_gain_bounds(k, &lo, &hi, &err);
  if (err != nullptr) return fail("has no gain control (" + take(err) + ")");
  if (gain < lo || gain > hi) {
    return fail("gain " + fmt_num(gain) + " is outside the camera's range " + fmt_num(lo) + ".." + fmt_num(hi));
  }
  arv_camera_set_gain(k, gain, &err);
  if (err != nullptr) return fail("refuses gain " + fmt_num(gain) + " (" + take(err) + ")");
  const double exposure_read = arv_camera_get_exposure_time(k, &err);
  g_clear_error(&err);
  const double gain_read = arv_camera_get_gain(k, &err);
  g_clear_error(&err);

  arv_camera_set_acquisition_mode(k, ARV_ACQUISITION_MODE_CONTINUOUS, &err);
  if (err != nullptr) return fail("refuses AcquisitionMode Continuous (" + take(err) + ")");
  if (cfg_.trigger == GigeSourceConfig::Trigger::free_run) {
    arv_camera_clear_triggers(k, &err);
    if (err == nullptr && arv_camera_is_frame_rate_available(k, nullptr)) {
      arv_camera_set_frame_rate(k, cfg_.trigger_rate_hz, &err);
    }
    if (err != nullptr) return fail("refuses free-running at " + fmt_num(cfg_.trigger_rate_hz) + " Hz (" + take(err) + ")");
  } else {
    const std::string source = cfg_.trigger == GigeSourceConfig::Trigger::software ? "Software" : cfg_.trigger_line;
    guint n = 0;
    const char** sources = arv_camera_dup_available_trigger_sources(k, &n, &err);
    g_clear_error(&err);
    bool offered = false;
    std::string offers;
    for (guint i = 0; i < n; ++i) {
      offered = offered || source == sources[i];
      offers += std::string(i ? ", " : "") + sources[i];
    }
    g_free(sources);
    if (!offered) {
      return fail("refuses TriggerSource " + source + " (it offers: " + (offers.empty() ? "none" : offers) + ")");
    }
    arv_camera_set_trigger(k, source.c_str(), &err);
    if (err != nullptr) return fail("refuses the trigger on " + source + " (" + take(err) + ")");
  }

  std::unique_ptr<ArvStream, GObjectUnref> stream(
      arv_camera_create_stream(k, on_stream_event, &wake_fn_, &err));
  if (!stream) return fail("cannot open its stream channel (" + take(err) + ")");
  if (ARV_IS_GV_STREAM(stream.get())) {
    // Lost packets are not asked again: a late image is as useless to the
    // loop as a lost one, and the simulator's cameras do not resend.
    g_object_set(stream.get(), "packet-resend", ARV_GV_STREAM_PACKET_RESEND_NEVER, nullptr);
  }
  const gint payload = arv_camera_get_payload(k, &err);
  if (err != nullptr) return fail("cannot read its payload size (" + take(err) + ")");
  if (ARV_IS_GV_STREAM(stream.get())) {
    // The stream socket's receive buffer: aravis' default is one image's
    // payload, and the kernel also counts each packet's buffer overhead
    // against it, so a stream thread kept from its core for a moment (a
    // loaded box) loses the rest of the image. With 3 busy threads on 2
    // cores, 3 of 15 runs of 20 pairs lost more than one image in four; with
    // this buffer, 2 of 30.
    // Four images' worth, which the kernel caps at net.core.rmem_max
    // (docs/operations.md: raise it to 8 MiB).
    const gint64 want = std::min<gint64>(4 * static_cast<gint64>(payload), G_MAXINT);
    g_object_set(stream.get(), "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                 static_cast<gint>(want), nullptr);
  }
  for (int i = 0; i < cfg_.stream_buffers; ++i) arv_stream_push_buffer(stream.get(), arv_buffer_new_allocate(payload));
  arv_camera_start_acquisition(k, &err);
  if (err != nullptr) return fail("refuses AcquisitionStart (" + take(err) + ")");

  c.control_lost.store(false);
  const gulong handler = g_signal_connect(device, "control-lost",
                       reinterpret_cast<GCallback>(reinterpret_cast<void (*)()>(&on_control_lost)),
                       &c.control_lost);
  const std::int64_t now = monotonic_ns();
  std::lock_guard lock(c.mu);
  c.cam = cam.release();
  c.stream = stream.release();
  c.lost_handler = handler;
  c.up = true;
  if (c.ever_up) ++c.st.reconnects;
  c.ever_up = true;
  c.up_since_ns = now;
  c.last_image_ns = now;
  c.close_why.clear();
  c.offsets.clear();
  c.st.up = true;
  c.st.serial = serial;
  c.st.firmware = firmware;
  c.st.error.clear();
  c.exposure_us = c.prev_exposure_us = exposure_read;
  c.gain = c.prev_gain = gain_read;
  c.exposure_since_ns = now;
  c.exposure_gen = exposure_gen;
  return SourceStatus::success();
}

void GigeSource::close_camera(Camera& c, const std::string& why, bool lost) {
  ArvCamera* cam = nullptr;
  ArvStream* stream = nullptr;
  gulong handler = 0;
  {
    std::lock_guard lock(c.mu);
    cam = c.cam;
    stream = c.stream;
    handler = c.lost_handler;
    c.cam = nullptr;
    c.stream = nullptr;
    c.lost_handler = 0;
    if (c.up && lost) {
      ++c.st.losses;
      spdlog::warn("{}: lost: {}", c.name(), why);
    }
    c.up = false;
    c.st.up = false;
    if (lost) c.st.error = why;
    c.close_why.clear();
  }
  if (cam != nullptr) {
    ArvDevice* device = arv_camera_get_device(cam);
    if (handler != 0) g_signal_handler_disconnect(device, handler);
    // A camera that still answers is stopped; one that is gone would only
    // make each command wait out its timeout.
    if (!lost) arv_camera_stop_acquisition(cam, nullptr);
  }
  if (stream != nullptr) g_object_unref(stream);
  if (cam != nullptr) g_object_unref(cam);
  notify();
}

SourceStatus GigeSource::open() {
  SourceStatus st[2];
  // Both at once: a camera that does not answer costs Aravis' control
  // timeout, which should not delay the other.
  std::thread other([&] { st[1] = open_camera(*cams_[1]); });
  st[0] = open_camera(*cams_[0]);
  other.join();
  std::string why;
  for (int i = 0; i < 2; ++i) {
    if (st[i].ok) continue;
    std::lock_guard lock(cams_[i]->mu);
    cams_[i]->st.error = st[i].error;
    cams_[i]->next_attempt_ns = monotonic_ns() + std::chrono::nanoseconds(cfg_.reconnect_interval).count();
    why += (why.empty() ? "" : "; ") + st[i].error;
    spdlog::warn("{}", st[i].error);
  }
  for (int i = 0; i < 2; ++i)
    if (st[i].ok) spdlog::info("{} open: serial {}, firmware {}", cams_[i]->name(), cams_[i]->st.serial, cams_[i]->st.firmware);
  error_ = why;
  return why.empty() ? SourceStatus::success() : SourceStatus::failure(why);
}

SourceStatus GigeSource::start() {
  if (running_.exchange(true)) return SourceStatus::success();
  started_ns_ = monotonic_ns();
  for (auto& cp : cams_) {
    Camera* c = cp.get();
    {
      std::lock_guard lock(c->mu);
      c->last_image_ns = std::max(c->last_image_ns, started_ns_);
    }
    c->supervisor = std::thread([this, c] { supervise_camera(*c); });
    if (cfg_.trigger == GigeSourceConfig::Trigger::software) {
      c->trigger = std::thread([this, c] { trigger_camera(*c); });
    }
  }
  return SourceStatus::success();
}

void GigeSource::supervise_camera(Camera& c) {
  const std::int64_t interval_ns = std::chrono::nanoseconds(cfg_.reconnect_interval).count();
  while (running_.load()) {
    std::string why;
    bool attempt = false;
    {
      std::unique_lock lock(c.mu);
      c.cv.wait_for(lock, std::chrono::milliseconds(20));
      if (!running_.load()) break;
      const std::int64_t now = monotonic_ns();
      if (c.up) {
        if (c.control_lost.load()) why = "control channel lost (no heartbeat answer)";
        else if (!c.close_why.empty()) why = c.close_why;
      } else if (now >= c.next_attempt_ns) {
        attempt = true;
      }
    }
    if (why.empty() && !attempt) apply_exposure(c);
    if (!why.empty()) {
      close_camera(c, why, true);
      std::lock_guard lock(c.mu);
      c.next_attempt_ns = monotonic_ns() + interval_ns;
    } else if (attempt) {
      const SourceStatus s = open_camera(c);
      if (s.ok) {
        spdlog::info("{} back: serial {}, firmware {}", c.name(), c.st.serial, c.st.firmware);
        notify();
      } else {
        std::lock_guard lock(c.mu);
        if (c.st.error != s.error) spdlog::warn("{}", s.error);
        c.st.error = s.error;
        c.next_attempt_ns = monotonic_ns() + interval_ns;
      }
    }
  }
}

void GigeSource::trigger_camera(Camera& c) {
  // Both cameras' threads sleep to the same absolute instants of one grid,
  // so the two triggers leave together, and a camera whose trigger hangs in
  // its control timeout does not hold back the other.
  const auto period_ns = static_cast<std::int64_t>(std::llround(1e9 / cfg_.trigger_rate_hz));
  std::int64_t next = (monotonic_ns() / period_ns + 1) * period_ns;
  while (running_.load()) {
    sleep_until_ns(next);
    if (!running_.load()) break;
    ArvCamera* cam = nullptr;
    {
      std::lock_guard lock(c.mu);
      if (c.up && c.cam != nullptr) cam = static_cast<ArvCamera*>(g_object_ref(c.cam));
    }
    if (cam != nullptr) {
      GError* err = nullptr;
      {
        std::lock_guard io(c.io_mu);
        arv_camera_software_trigger(cam, &err);
      }
      g_object_unref(cam);
      std::lock_guard lock(c.mu);
      if (err != nullptr) {
        if (c.up && c.close_why.empty()) c.close_why = "software trigger not acknowledged (" + take(err) + ")";
        c.cv.notify_all();
      } else {
        ++c.st.triggers;
      }
    }
    next += period_ns;
    const std::int64_t now = monotonic_ns();
    if (now > next) next += ((now - next) / period_ns + 1) * period_ns;
  }
}

void GigeSource::drain(Camera& c, std::int64_t now_ns, std::deque<Image>& pending) {
  std::lock_guard lock(c.mu);
  if (!c.up || c.stream == nullptr) {
    pending.clear();
    return;
  }
  while (ArvBuffer* b = arv_stream_try_pop_buffer(c.stream)) {
    const ArvBufferStatus status = arv_buffer_get_status(b);
    if (status != ARV_BUFFER_STATUS_SUCCESS) {
      ++c.st.incomplete;
      c.st.error = "image " + std::to_string(arv_buffer_get_frame_id(b)) + " dropped: " +
                   (status == ARV_BUFFER_STATUS_MISSING_PACKETS ? "missing packets"
                    : status == ARV_BUFFER_STATUS_TIMEOUT       ? "timed out before its last packet"
                    : status == ARV_BUFFER_STATUS_SIZE_MISMATCH ? "larger than the configured ROI"
                                                                : "incomplete (status " + std::to_string(status) + ")");
      arv_stream_push_buffer(c.stream, b);
      // At most one line per 10 s and camera: a lossy link must not flood the journal.
      if (now_ns - c.drop_logged_ns > 10'000'000'000LL) {
        spdlog::warn("{}: {} ({} more dropped since the last line)", c.name(), c.st.error, c.drops_unlogged);
        c.drop_logged_ns = now_ns;
        c.drops_unlogged = 0;
      } else {
        ++c.drops_unlogged;
      }
      continue;
    }
    const int w = arv_buffer_get_image_width(b);
    const int h = arv_buffer_get_image_height(b);
    const ArvPixelFormat pf = arv_buffer_get_image_pixel_format(b);
    if (w != cfg_.width || h != cfg_.height || pf != ARV_PIXEL_FORMAT_MONO_8) {
      // A camera that reset to its defaults (power cycle) while the stream
      // stayed open: never paired; the supervisor sets it again.
      ++c.st.wrong_format;
      c.st.error = "image of " + std::to_string(w) + "x" + std::to_string(h) + " pixel format 0x" +
                   [&] { std::ostringstream s; s << std::hex << pf; return s.str(); }() + ", configured " +
                   std::to_string(cfg_.width) + "x" + std::to_string(cfg_.height) + " Mono8: camera settings lost";
      if (c.close_why.empty()) c.close_why = c.st.error;
      c.cv.notify_all();
      arv_stream_push_buffer(c.stream, b);
      continue;
    }
    size_t size = 0;
    const void* data = arv_buffer_get_image_data(b, &size);
    Image img;
    img.pixels.create(h, w, CV_8UC1);
    std::memcpy(img.pixels.data, data, std::min<size_t>(size, static_cast<size_t>(w) * h));
    img.stamp_ns = arv_buffer_get_timestamp(b);
    img.frame_id = arv_buffer_get_frame_id(b);
    arv_stream_push_buffer(c.stream, b);
    if (cfg_.clock == GigeSourceConfig::Clock::monotonic) {
      img.capture_ns = static_cast<std::int64_t>(img.stamp_ns);
    } else {
      c.offsets.push_back(now_ns - static_cast<std::int64_t>(img.stamp_ns));
      if (c.offsets.size() > 64) c.offsets.pop_front();
      img.capture_ns = static_cast<std::int64_t>(img.stamp_ns) + *std::min_element(c.offsets.begin(), c.offsets.end());
    }
    // Taken before the last write of the settings had its answer: the ones before.
    const bool before = img.capture_ns < c.exposure_since_ns;
    img.exposure_us = before ? c.prev_exposure_us : c.exposure_us;
    img.gain = before ? c.prev_gain : c.gain;
    ++c.st.images;
    c.last_image_ns = now_ns;
    pending.push_back(std::move(img));
    if (pending.size() > 8) pending.pop_front();
  }
  if (now_ns - c.last_image_ns > std::chrono::nanoseconds(cfg_.lost_after).count() && c.close_why.empty()) {
    c.close_why = "no complete image for " + fmt_num(std::chrono::duration<double>(cfg_.lost_after).count()) + " s";
    c.cv.notify_all();
  }
}

ReadStatus GigeSource::read(StereoFrame& out, std::chrono::milliseconds timeout) {
  const std::int64_t deadline = monotonic_ns() + std::chrono::nanoseconds(timeout).count();
  const std::int64_t max_skew = cfg_.max_skew.count();
  while (true) {
    std::uint64_t seen;
    {
      std::lock_guard lock(wake_mu_);
      seen = wake_seq_;
    }
    const std::int64_t now = monotonic_ns();
    drain(*cams_[0], now, pending_[0]);
    drain(*cams_[1], now, pending_[1]);
    bool up[2];
    for (int i = 0; i < 2; ++i) {
      std::lock_guard lock(cams_[i]->mu);
      up[i] = cams_[i]->up;
    }
    std::optional<std::pair<Image, Image>> pair;
    std::optional<Image> single;
    int single_side = 0;
    std::uint64_t skew_dropped = 0;
    if (up[0] && up[1]) {
      auto& L = pending_[0];
      auto& R = pending_[1];
      while (!L.empty() && !R.empty()) {
        const std::int64_t d = R.front().capture_ns - L.front().capture_ns;
        if (std::llabs(d) <= max_skew) {
          pair.emplace(std::move(L.front()), std::move(R.front()));
          L.pop_front();
          R.pop_front();
        } else if (d > 0) {
          // The left image is older and its partner would have come before
          // this right one: it has none.
          L.pop_front();
          ++skew_dropped;
        } else {
          R.pop_front();
          ++skew_dropped;
        }
      }
    } else {
      for (int i = 0; i < 2; ++i) {
        if (up[i] && !pending_[i].empty()) {
          single = std::move(pending_[i].back());
          single_side = i;
          pending_[i].clear();
        }
      }
    }
    if (skew_dropped > 0) {
      std::lock_guard lock(stats_mu_);
      stats_.skew_dropped += skew_dropped;
      if (now - skew_logged_ns_ > 10'000'000'000LL) {
        spdlog::warn("GigE Vision: {} image(s) dropped without a partner within max_skew_ms {} "
                     "({} in all since the start)",
                     skew_dropped, std::chrono::duration<double, std::milli>(cfg_.max_skew).count(),
                     stats_.skew_dropped);
        skew_logged_ns_ = now;
      }
    }
    if (pair || single) {
      auto record = [&](int side, const Image* img) {
        CameraRecord r;
        std::lock_guard lock(cams_[side]->mu);
        r.serial = cams_[side]->st.serial;
        r.firmware = cams_[side]->st.firmware;
        if (img != nullptr) {
          r.timestamp_ns = img->stamp_ns;
          r.frame_id = img->frame_id;
          r.exposure_us = img->exposure_us;
          r.gain = img->gain;
        }
        return r;
      };
      CameraPairRecord rec;
      if (pair) {
        out.left = std::move(pair->first.pixels);
        out.right = std::move(pair->second.pixels);
        out.capture_ns = pair->first.capture_ns + (pair->second.capture_ns - pair->first.capture_ns) / 2;
        out.left_ok = out.right_ok = true;
        rec.left = record(0, &pair->first);
        rec.right = record(1, &pair->second);
        std::lock_guard lock(stats_mu_);
        ++stats_.pairs;
        stats_.last_skew_ns = pair->second.capture_ns - pair->first.capture_ns;
      } else {
        cv::Mat black = cv::Mat::zeros(cfg_.height, cfg_.width, CV_8UC1);
        out.left = single_side == 0 ? std::move(single->pixels) : black;
        out.right = single_side == 1 ? std::move(single->pixels) : black;
        out.capture_ns = single->capture_ns;
        out.left_ok = single_side == 0;
        out.right_ok = single_side == 1;
        rec.left = record(0, single_side == 0 ? &*single : nullptr);
        rec.right = record(1, single_side == 1 ? &*single : nullptr);
        std::lock_guard lock(stats_mu_);
        ++stats_.single;
      }
      {
        std::lock_guard lock(stats_mu_);
        rec.images_unpaired = stats_.skew_dropped;
      }
      for (int i = 0; i < 2; ++i) {
        std::lock_guard lock(cams_[i]->mu);
        rec.images_incomplete += cams_[i]->st.incomplete;
      }
      out.cameras = std::move(rec);
      out.frame_id = next_id_++;
      out.joints.reset();
      return ReadStatus::ok;
    }
    if (monotonic_ns() >= deadline) {
      error_.clear();
      for (int i = 0; i < 2; ++i) {
        std::lock_guard lock(cams_[i]->mu);
        if (!cams_[i]->up) error_ += (error_.empty() ? "" : "; ") + cams_[i]->st.error;
      }
      return ReadStatus::timeout;
    }
    std::unique_lock lock(wake_mu_);
    wake_.wait_until(lock, std::chrono::steady_clock::now() + std::chrono::nanoseconds(std::max<std::int64_t>(
                                                                  0, std::min<std::int64_t>(deadline - monotonic_ns(), 20'000'000))),
                     [&] { return wake_seq_ != seen; });
  }
}

void GigeSource::stop() {
  running_.store(false);
  for (auto& c : cams_) {
    c->cv.notify_all();
    if (c->trigger.joinable()) c->trigger.join();
    if (c->supervisor.joinable()) c->supervisor.join();
  }
  for (auto& c : cams_) {
    bool up;
    {
      std::lock_guard lock(c->mu);
      up = c->cam != nullptr;
    }
    if (up) close_camera(*c, "", false);
  }
  pending_[0].clear();
  pending_[1].clear();
}

std::string GigeSource::last_error() const { return error_; }

SourceStatus GigeSource::set_exposure(double exposure_us, double gain) {
  if (!(exposure_us >= cfg_.exposure_min_us && exposure_us <= cfg_.exposure_max_us)) {
    return SourceStatus::failure("exposure_us " + fmt_num(exposure_us) + " is outside camera.gige's " +
                                 fmt_num(cfg_.exposure_min_us) + ".." + fmt_num(cfg_.exposure_max_us));
  }
  if (!(gain >= cfg_.gain_min && gain <= cfg_.gain_max)) {
    return SourceStatus::failure("gain " + fmt_num(gain) + " is outside camera.gige's " + fmt_num(cfg_.gain_min) +
                                 ".." + fmt_num(cfg_.gain_max));
  }
  {
    std::lock_guard lock(exposure_mu_);
    exposure_us_ = exposure_us;
    gain_ = gain;
    ++exposure_gen_;
  }
  for (auto& c : cams_) c->cv.notify_all();
  return SourceStatus::success();
}

void GigeSource::apply_exposure(Camera& c) {
  double exposure_us = 0.0, gain = 0.0;
  std::uint64_t gen = 0;
  {
    std::lock_guard lock(exposure_mu_);
    exposure_us = exposure_us_;
    gain = gain_;
    gen = exposure_gen_;
  }
  ArvCamera* cam = nullptr;
  double old_exposure = 0.0, old_gain = 0.0;
  {
    std::lock_guard lock(c.mu);
    if (!c.up || c.cam == nullptr || c.exposure_gen == gen) return;
    cam = static_cast<ArvCamera*>(g_object_ref(c.cam));
    old_exposure = c.exposure_us;
    old_gain = c.gain;
  }
  GError* err = nullptr;
  std::string why;
  double exposure_read = old_exposure, gain_read = old_gain;
  {
    std::lock_guard io(c.io_mu);
    if (exposure_us != old_exposure) arv_camera_set_exposure_time(cam, exposure_us, &err);
    if (err != nullptr) why = "refuses exposure_us " + fmt_num(exposure_us) + " (" + take(err) + ")";
    if (why.empty() && gain != old_gain) arv_camera_set_gain(cam, gain, &err);
    if (why.empty() && err != nullptr) why = "refuses gain " + fmt_num(gain) + " (" + take(err) + ")";
    exposure_read = arv_camera_get_exposure_time(cam, &err);
    g_clear_error(&err);
    gain_read = arv_camera_get_gain(cam, &err);
    g_clear_error(&err);
  }
  g_object_unref(cam);
  const std::int64_t now = monotonic_ns();
  std::lock_guard lock(c.mu);
  if (!why.empty()) {
    // Kept at what it reads back; tried again with the next change only.
    spdlog::warn("{}: {}", c.name(), why);
    c.st.error = why;
  }
  c.prev_exposure_us = c.exposure_us;
  c.prev_gain = c.gain;
  c.exposure_us = exposure_read;
  c.gain = gain_read;
  c.exposure_since_ns = now;
  c.exposure_gen = gen;
}

GigeStats GigeSource::stats() const {
  GigeStats s;
  {
    std::lock_guard lock(stats_mu_);
    s = stats_;
  }
  for (int i = 0; i < 2; ++i) {
    std::lock_guard lock(cams_[i]->mu);
    (i == 0 ? s.left : s.right) = cams_[i]->st;
  }
  s.triggers = std::min(s.left.triggers, s.right.triggers);
  return s;
}

}  // namespace tdh::drivers::camera
