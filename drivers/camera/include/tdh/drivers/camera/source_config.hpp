#pragma once
// The service's `camera:` section (config/vision.yaml), parsed and validated
// in one place; every error names the file and the dotted key.
//
//   camera:
//     source: shm | replay | video
//     reopen_interval_s: 1.0
//     shm:    {name: /tdh_cameras, lost_after_s: 1.0}
//     replay: {dir: recordings/run1, loop: false, realtime: true}
//     video:  {layout: two_devices | side_by_side, api: any | v4l2 | gstreamer | ffmpeg,
//              left: /dev/video0, right: /dev/video1, width: 640, height: 480, fps: 30, loop: false}
#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/camera/frame_source.hpp"
#include "tdh/drivers/camera/replay.hpp"
#include "tdh/drivers/camera/shm_ring.hpp"
#include "tdh/drivers/camera/video_source.hpp"

#include <memory>

namespace tdh::drivers::camera {

struct CameraConfig {
  enum class Kind { shm, replay, video };
  Kind kind = Kind::shm;
  std::chrono::milliseconds reopen_interval{1000};
  ShmSourceConfig shm;
  ReplayConfig replay;
  VideoSourceConfig video;
};

// `section` is the camera map itself (e.g. root.child("camera")).
CameraConfig parse_camera_config(const config::YamlReader& section);
// The configured source wrapped in a ReopeningSource (not yet opened).
std::unique_ptr<ReopeningSource> make_source(const CameraConfig& cfg);
std::unique_ptr<ReopeningSource> open_source_from_config(const config::YamlReader& section);

}  // namespace tdh::drivers::camera
