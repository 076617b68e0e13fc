#pragma once
// The box's operator view: the page (served from the box itself, no CDN),
// its JSON API, the Prometheus metrics and the live JPEG images, all on the
// web server's own threads (drivers/http). The runner calls publish() once
// per loop pass and asks wants_frame() before it copies a frame pair; both
// are a pointer swap or a clock comparison. Read-only: no route writes the
// register image, the model or the calibration.
//
//   GET /                 the page (index.html, app.js, style.css)
//   GET /api/status       status word and fault in words, result, joints, rates
//   GET /api/registers    every register of both blocks, decoded by the map
//   GET /api/calibration  phase, progress, last and active accuracy figures
//   GET /api/log          the event log (info and above)
//   GET /api/trends       the last hour: update rate, latency p99, epipolar residual, confidence
//   GET /api/live         the newest frame's id and its overlays in pixels;
//                         ?after=ID waits (1 s at most) for a frame newer than ID;
//                         &image=pair: multipart/form-data, the overlays ("overlay")
//                         and that frame pair's JPEG ("image") in one answer
//   GET /api/image?side=left|right|pair&frame=ID   JPEG (token when one is set);
//                         pair: both in one image, left above right
//   GET /api/imagelog     the image log's entries, newest first
//   GET /api/imagelog/file?entry=NAME&file=left.png|right.png|result.json|model.yaml   (PNGs: token)
//   GET /metrics          Prometheus text format
#include "tdh/drivers/http/server.hpp"
#include "tdh/web/image_log.hpp"
#include "tdh/web/snapshot.hpp"

#include <memory>
#include <mutex>
#include <string>

namespace tdh::config {
class YamlReader;
}
namespace tdh::plc {
class RegisterImage;
}

namespace tdh::web {

struct WebConfig {
  drivers::http::HttpServerConfig server;
  // Protects the images (they show the rig floor): ?token= or
  // "Authorization: Bearer". Empty: no token. The figures stay open.
  std::string token;
  int jpeg_quality = 80;
  double frame_rate_hz = 10.0;  // frames handed to the page at most this often
  double watch_timeout_s = 3.0; // no image request for this long: the runner stops copying frames
  double pipe_diameter_m = 0.073;  // draws the band edges from the fitted axis
  double trend_period_s = 5.0;  // one trend point per period, an hour kept
  ImageLogConfig image_log;     // web.image_log
};
// The `web:` section. Throws config::ConfigError naming the file and key.
WebConfig load_web_config(const config::YamlReader& section);

class WebService {
 public:
  WebService(WebConfig cfg, const plc::RegisterImage& image);
  ~WebService();
  WebService(const WebService&) = delete;
  WebService& operator=(const WebService&) = delete;

  // The image log to list and serve (owned by the runner, outlives this); before start().
  void set_image_log(const ImageLog* log);
  // Binds and starts the threads; throws std::runtime_error when it cannot bind.
  void start();
  void stop();
  int port() const;

  // Runner side (loop thread): cheap, never blocks on a web thread for long.
  void publish(std::shared_ptr<const WebSnapshot> snap);
  // True when a page watched recently and the last frame was handed over at
  // least 1/frame_rate_hz ago (steady seconds).
  bool wants_frame(double now_s) const;
  void frame_taken(double now_s);

  const drivers::http::HttpCounters& http_counters() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tdh::web
