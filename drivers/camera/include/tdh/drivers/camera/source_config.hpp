#pragma once
// The service's `camera:` section (config/vision.yaml), parsed and validated
// in one place; every error names the file and the dotted key.
//
//   camera:
//     source: shm | replay | video | gige
//     reopen_interval_s: 1.0
//     shm:    {name: /tdh_cameras, lost_after_s: 1.0}
//     replay: {dir: recordings/run1, loop: false, realtime: true}
//     video:  {layout: two_devices | side_by_side, api: any | v4l2 | gstreamer | ffmpeg,
//              left: /dev/video0, right: /dev/video1, width: 640, height: 480, fps: 30, loop: false}
//     gige:   {left: {address: 192.168.10.11, serial: "21430001"}, right: {serial: "21430002"},
//              width: 640, height: 480, offset_x: 0, offset_y: 0,
//              packet_size: 1500, packet_delay_ns: 0,
//              exposure_us: 10000, exposure_limits_us: [20, 30000], gain: 0, gain_limits: [0, 10],
//              trigger: software | line | free_run, trigger_line: Line1, trigger_rate_hz: 30,
//              max_skew_ms: 2, lost_after_s: 1.0, clock: monotonic | camera, stream_buffers: 8,
//              auto_exposure: {enabled: false, target_level_dn: 110, tolerance_dn: 15, max_saturated: 0.02,
//                              exposure_range_us: [100, 20000], max_gain_db: 0, max_step: 2, interval_s: 0.2}}
#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/camera/frame_source.hpp"
#include "tdh/drivers/camera/gige_source.hpp"
#include "tdh/drivers/camera/replay.hpp"
#include "tdh/drivers/camera/shm_ring.hpp"
#include "tdh/drivers/camera/video_source.hpp"

#include <memory>

namespace tdh::drivers::camera {

struct CameraConfig {
  enum class Kind { shm, replay, video, gige };
  Kind kind = Kind::shm;
  std::chrono::milliseconds reopen_interval{1000};
  ShmSourceConfig shm;
  ReplayConfig replay;
  VideoSourceConfig video;
  GigeSourceConfig gige;
};

// The `gige` map of the camera section.
GigeSourceConfig parse_gige_config(const config::YamlReader& section);
// `section` is the camera map itself (e.g. root.child("camera")).
CameraConfig parse_camera_config(const config::YamlReader& section);
// The configured source wrapped in a ReopeningSource (not yet opened).
std::unique_ptr<ReopeningSource> make_source(const CameraConfig& cfg);
std::unique_ptr<ReopeningSource> open_source_from_config(const config::YamlReader& section);

}  // namespace tdh::drivers::camera
