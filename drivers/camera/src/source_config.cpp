#include "tdh/drivers/camera/source_config.hpp"

#include <cmath>

namespace tdh::drivers::camera {

namespace {
std::chrono::milliseconds seconds_key(const config::YamlReader& r, const std::string& key,
                                      std::chrono::milliseconds def) {
  if (!r.has(key)) return def;
  return std::chrono::milliseconds(std::lround(1000.0 * r.get<double>(key, {0.01, 3600.0})));
}
}  // namespace

CameraConfig parse_camera_config(const config::YamlReader& r) {
  r.reject_unknown_keys({"source", "reopen_interval_s", "shm", "replay", "video"});
  CameraConfig c;
  const std::string kind = r.get_enum("source", {"shm", "replay", "video"});
  c.kind = kind == "shm" ? CameraConfig::Kind::shm
           : kind == "replay" ? CameraConfig::Kind::replay
                              : CameraConfig::Kind::video;
  c.reopen_interval = seconds_key(r, "reopen_interval_s", c.reopen_interval);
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
  }
  return std::make_unique<ReopeningSource>(std::move(inner), c.reopen_interval);
}

std::unique_ptr<ReopeningSource> open_source_from_config(const config::YamlReader& section) {
  return make_source(parse_camera_config(section));
}

}  // namespace tdh::drivers::camera
