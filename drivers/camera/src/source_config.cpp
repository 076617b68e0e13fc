#include "tdh/drivers/camera/source_config.hpp"

#include <cmath>
#include <cstdio>

namespace tdh::drivers::camera {

namespace {
std::chrono::milliseconds seconds_key(const config::YamlReader& r, const std::string& key,
                                      std::chrono::milliseconds def) {
  if (!r.has(key)) return def;
  return std::chrono::milliseconds(std::lround(1000.0 * r.get<double>(key, {0.01, 3600.0})));
}

// [min, max] of a two-number sequence, naming the key when it is not one.
std::pair<double, double> limits(const config::YamlReader& r, const std::string& key, std::pair<double, double> def,
                                 config::Range range) {
  if (!r.has(key)) return def;
  const std::vector<double> v = r.get_doubles(key, 2);
  if (!(v[0] <= v[1]) || v[0] < range.min || v[1] > range.max) {
    r.fail(key, "expected [min, max] with min <= max within " + std::to_string(range.min) + ".." +
                    std::to_string(range.max));
  }
  return {v[0], v[1]};
}

GigeCameraId camera_id(const config::YamlReader& r, const std::string& key) {
  const config::YamlReader s = r.child(key);
  s.reject_unknown_keys({"address", "serial"});
  GigeCameraId id;
  id.address = s.get_or<std::string>("address", "");
  id.serial = s.get_or<std::string>("serial", "");
  if (id.address.empty() && id.serial.empty()) {
    r.fail(key, "expected the camera's address, its serial number, or both (the serial is then checked)");
  }
  if (!id.address.empty()) {
    unsigned a = 0, b = 0, c = 0, d = 0;
    char tail = 0;
    if (std::sscanf(id.address.c_str(), "%u.%u.%u.%u%c", &a, &b, &c, &d, &tail) != 4 || a > 255 || b > 255 ||
        c > 255 || d > 255) {
      s.fail("address", "expected an IPv4 address like 192.168.10.11, got '" + id.address + "'");
    }
  }
  return id;
}

}  // namespace

GigeSourceConfig parse_gige_config(const config::YamlReader& s) {
  s.reject_unknown_keys({"left", "right", "width", "height", "offset_x", "offset_y", "packet_size", "packet_delay_ns",
                         "exposure_us", "exposure_limits_us", "gain", "gain_limits", "trigger", "trigger_line",
                         "trigger_rate_hz", "max_skew_ms", "lost_after_s", "clock", "stream_buffers",
                         "auto_exposure"});
  GigeSourceConfig g;
  g.left = camera_id(s, "left");
  g.right = camera_id(s, "right");
  if (!g.left.address.empty() && g.left.address == g.right.address) {
    s.fail("right.address", "is the left camera's address too");
  }
  if (!g.left.serial.empty() && g.left.serial == g.right.serial) {
    s.fail("right.serial", "is the left camera's serial number too");
  }
  g.width = s.get_or<int>("width", g.width, {16, 16384});
  g.height = s.get_or<int>("height", g.height, {16, 16384});
  g.offset_x = s.get_or<int>("offset_x", g.offset_x, {0, 16384});
  g.offset_y = s.get_or<int>("offset_y", g.offset_y, {0, 16384});
  // 576 is the smallest datagram every IPv4 link carries; 16404 is the
  // largest GVSP packet a GigE Vision camera may be asked for.
  g.packet_size = s.get_or<int>("packet_size", g.packet_size, {576, 16404});
  g.packet_delay_ns = s.get_or<std::int64_t>("packet_delay_ns", g.packet_delay_ns, {0, 1e9});
  const auto [emin, emax] = limits(s, "exposure_limits_us", {g.exposure_min_us, g.exposure_max_us}, {1.0, 10e6});
  g.exposure_min_us = emin;
  g.exposure_max_us = emax;
  g.exposure_us = s.get_or<double>("exposure_us", g.exposure_us, {emin, emax});
  const auto [gmin, gmax] = limits(s, "gain_limits", {g.gain_min, g.gain_max}, {-100.0, 100.0});
  g.gain_min = gmin;
  g.gain_max = gmax;
  g.gain = s.get_or<double>("gain", g.gain, {gmin, gmax});
  if (s.has("trigger")) {
    const std::string t = s.get_enum("trigger", {"software", "line", "free_run"});
    g.trigger = t == "software" ? GigeSourceConfig::Trigger::software
                : t == "line"   ? GigeSourceConfig::Trigger::line
                                : GigeSourceConfig::Trigger::free_run;
  }
  g.trigger_line = s.get_or<std::string>("trigger_line", g.trigger_line);
  if (g.trigger_line.empty()) s.fail("trigger_line", "expected the camera's trigger input, like Line1");
  g.trigger_rate_hz = s.get_or<double>("trigger_rate_hz", g.trigger_rate_hz, {0.1, 1000.0});
  g.max_skew = std::chrono::nanoseconds(std::llround(1e6 * s.get_or<double>("max_skew_ms", 2.0, {0.0, 1000.0})));
  g.lost_after = seconds_key(s, "lost_after_s", g.lost_after);
  if (s.has("clock")) {
    g.clock = s.get_enum("clock", {"monotonic", "camera"}) == "monotonic" ? GigeSourceConfig::Clock::monotonic
                                                                           : GigeSourceConfig::Clock::camera;
  }
  g.stream_buffers = s.get_or<int>("stream_buffers", g.stream_buffers, {2, 64});
  if (auto a = s.optional_child("auto_exposure")) {
    a->reject_unknown_keys({"enabled", "target_level_dn", "tolerance_dn", "max_saturated", "exposure_range_us",
                            "max_gain_db", "max_step", "interval_s", "min_pipe_contrast_dn", "max_level_dn"});
    AutoExposureConfig& ae = g.auto_exposure;
    ae.enabled = a->get_or<bool>("enabled", ae.enabled);
    ae.target_level_dn = a->get_or<double>("target_level_dn", ae.target_level_dn, {20.0, 230.0});
    ae.tolerance_dn = a->get_or<double>("tolerance_dn", ae.tolerance_dn, {1.0, 60.0});
    if (ae.target_level_dn - ae.tolerance_dn < 5.0 || ae.target_level_dn + ae.tolerance_dn > 250.0) {
      a->fail("tolerance_dn", "target_level_dn +- tolerance_dn must stay within 5..250 DN");
    }
    ae.max_saturated = a->get_or<double>("max_saturated", ae.max_saturated, {0.0, 0.5});
    // Within the camera's limits, which set_exposure() enforces anyway.
    const auto [lo, hi] = limits(*a, "exposure_range_us", {std::max(ae.min_exposure_us, g.exposure_min_us),
                                                           std::min(ae.max_exposure_us, g.exposure_max_us)},
                                 {g.exposure_min_us, g.exposure_max_us});
    ae.min_exposure_us = lo;
    ae.max_exposure_us = hi;
    if (!(lo < hi)) a->fail("exposure_range_us", "expected a range of exposure times, min below max");
    if (g.gain_min > 0.0) a->fail("max_gain_db", "gige.gain_limits must include 0 dB for the auto-exposure");
    ae.max_gain_db = a->get_or<double>("max_gain_db", ae.max_gain_db, {0.0, g.gain_max});
    ae.max_step = a->get_or<double>("max_step", ae.max_step, {1.05, 10.0});
    ae.interval_s = a->get_or<double>("interval_s", ae.interval_s, {0.01, 60.0});
    ae.min_pipe_contrast_dn = a->get_or<double>("min_pipe_contrast_dn", ae.min_pipe_contrast_dn, {0.0, 100.0});
    ae.max_level_dn = a->get_or<double>("max_level_dn", ae.max_level_dn, {20.0, 250.0});
    if (ae.max_level_dn < ae.target_level_dn + ae.tolerance_dn) {
      a->fail("max_level_dn", "expected at least target_level_dn + tolerance_dn (the deck's ceiling for a faint pipe)");
    }
  }
  return g;
}

CameraConfig parse_camera_config(const config::YamlReader& r) {
  r.reject_unknown_keys({"source", "reopen_interval_s", "shm", "replay", "video", "gige"});
  CameraConfig c;
  const std::string kind = r.get_enum("source", {"shm", "replay", "video", "gige"});
  c.kind = kind == "shm"      ? CameraConfig::Kind::shm
           : kind == "replay" ? CameraConfig::Kind::replay
           : kind == "gige"   ? CameraConfig::Kind::gige
                              : CameraConfig::Kind::video;
  c.reopen_interval = seconds_key(r, "reopen_interval_s", c.reopen_interval);
  if (auto s = r.optional_child("gige")) {
    c.gige = parse_gige_config(*s);
  } else if (c.kind == CameraConfig::Kind::gige) {
    r.fail("gige", "source is gige but the gige section (left and right cameras) is missing");
  }
  c.gige.reconnect_interval = c.reopen_interval;
  if (auto s = r.optional_child("shm")) {
    s->reject_unknown_keys({"name", "lost_after_s"});
    c.shm.name = s->get_or<std::string>("name", c.shm.name);
    if (c.shm.name.size() < 2 || c.shm.name[0] != '/' || c.shm.name.find('/', 1) != std::string::npos) {
      s->fail("name", "expected a POSIX shared-memory name like /tdh_cameras");
    }
    c.shm.lost_after = seconds_key(*s, "lost_after_s", c.shm.lost_after);
  }
  if (auto s = r.optional_child("replay")) {
    s->reject_unknown_keys({"dir", "loop", "realtime"});
    c.replay.dir = s->get<std::string>("dir");
    c.replay.loop = s->get_or<bool>("loop", c.replay.loop);
    c.replay.realtime = s->get_or<bool>("realtime", c.replay.realtime);
  } else if (c.kind == CameraConfig::Kind::replay) {
    r.fail("replay", "source is replay but the replay section (with dir) is missing");
  }
  if (auto s = r.optional_child("video")) {
    s->reject_unknown_keys({"layout", "api", "left", "right", "width", "height", "fps", "loop"});
    VideoSourceConfig& v = c.video;
    if (s->has("layout")) {
      v.layout = s->get_enum("layout", {"two_devices", "side_by_side"}) == "two_devices"
                     ? VideoSourceConfig::Layout::two_devices
                     : VideoSourceConfig::Layout::side_by_side;
    }
    if (s->has("api")) {
      const std::string a = s->get_enum("api", {"any", "v4l2", "gstreamer", "ffmpeg"});
      v.api = a == "any"         ? VideoSourceConfig::Api::any
              : a == "v4l2"      ? VideoSourceConfig::Api::v4l2
              : a == "gstreamer" ? VideoSourceConfig::Api::gstreamer
                                 : VideoSourceConfig::Api::ffmpeg;
    }
    v.left = s->get_or<std::string>("left", v.left);
    v.right = s->get_or<std::string>("right", v.right);
    v.width = s->get_or<int>("width", v.width, {0, 8192});
    v.height = s->get_or<int>("height", v.height, {0, 8192});
    v.fps = s->get_or<double>("fps", v.fps, {0.0, 1000.0});
    v.loop = s->get_or<bool>("loop", v.loop);
  }
  return c;
}

std::unique_ptr<ReopeningSource> make_source(const CameraConfig& c) {
  std::unique_ptr<FrameSource> inner;
  switch (c.kind) {
    case CameraConfig::Kind::shm: inner = std::make_unique<ShmSource>(c.shm); break;
    case CameraConfig::Kind::replay: inner = std::make_unique<ReplaySource>(c.replay); break;
    case CameraConfig::Kind::video: inner = std::make_unique<VideoCaptureSource>(c.video); break;
    case CameraConfig::Kind::gige: inner = std::make_unique<GigeSource>(c.gige); break;
  }
  return std::make_unique<ReopeningSource>(std::move(inner), c.reopen_interval);
}

std::unique_ptr<ReopeningSource> open_source_from_config(const config::YamlReader& section) {
  return make_source(parse_camera_config(section));
}

}  // namespace tdh::drivers::camera
