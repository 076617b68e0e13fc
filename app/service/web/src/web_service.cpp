#include "tdh/web/web_service.hpp"

#include "tdh/config/atomic_file.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/vision/frames.hpp"
#include "tdh/vision/kinematics.hpp"
#include "tdh/vision/pipe_locator.hpp"
#include "tdh/vision/triangulation.hpp"
#include "tdh/web/jpeg.hpp"
#include "tdh/web/static_files.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <sstream>
#include <thread>

namespace tdh::web {

using json = nlohmann::json;
namespace names = plc::names;

WebConfig load_web_config(const config::YamlReader& s) {
  WebConfig c;
  c.server.port = 8080;
  c.server = drivers::http::load_http_server_config(
      s, {"token", "jpeg_quality", "frame_rate_hz", "watch_timeout_s", "pipe_diameter_m", "trend_period_s", "image_log"});
  if (auto il = s.optional_child("image_log")) c.image_log = load_image_log_config(*il);
  c.token = s.get_or<std::string>("token", c.token);
  c.jpeg_quality = s.get_or<int>("jpeg_quality", c.jpeg_quality, {.min = 10, .max = 100});
  c.frame_rate_hz = s.get_or<double>("frame_rate_hz", c.frame_rate_hz, {.min = 0.1, .max = 10.0});
  c.watch_timeout_s = s.get_or<double>("watch_timeout_s", c.watch_timeout_s, {.min = 0.5, .max = 60});
  c.pipe_diameter_m = s.get_or<double>("pipe_diameter_m", c.pipe_diameter_m, {.min = 0.01, .max = 0.5});
  c.trend_period_s = s.get_or<double>("trend_period_s", c.trend_period_s, {.min = 0.1, .max = 60});
  return c;
}

namespace {

double now_s() { return static_cast<double>(plc::RegisterImage::now_ns()) * 1e-9; }

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

// Histogram quantile as Prometheus' histogram_quantile does: linear within
// the bucket that holds it.
double quantile(const std::array<std::uint64_t, kLatencyBuckets.size() + 1>& counts, double q) {
  std::uint64_t total = 0;
  for (auto c : counts) total += c;
  if (total == 0) return NAN;
  const double rank = q * static_cast<double>(total);
  double seen = 0.0;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    const double next = seen + static_cast<double>(counts[i]);
    if (next >= rank && counts[i] > 0) {
      if (i == kLatencyBuckets.size()) return kLatencyBuckets.back();
      const double lo = i == 0 ? 0.0 : kLatencyBuckets[i - 1];
      return lo + (kLatencyBuckets[i] - lo) * (rank - seen) / static_cast<double>(counts[i]);
    }
    seen = next;
  }
  return kLatencyBuckets.back();
}

json decoded_entry(const plc::Entry& e, const plc::BlockSnapshot& snap) {
  const plc::Decoded d = snap.get(e.name);
  json j{{"name", e.name},
         {"address", e.address},
         {"reference", plc::modicon_reference(e.block, e.address)},
         {"type", std::string(plc::to_string(e.type))},
         {"unit", e.unit},
         {"code", d.code},
         {"valid", d.valid()},
         {"value", d.valid() ? number(d.value) : json(nullptr)}};
  if (e.type == plc::ValueType::bits) {
    json bits = json::array();
    for (const auto& b : e.bits) bits.push_back({{"name", b.name}, {"on", ((d.code >> b.bit) & 1u) != 0}});
    j["bits"] = bits;
  } else if (e.type == plc::ValueType::enumeration) {
    const plc::EnumValue* ev = e.enum_by_value(static_cast<std::uint16_t>(d.code));
    j["text"] = ev ? ev->name : std::string("invalid");
  }
  return j;
}

json figures_json(const CalibrationFigures& f) {
  if (!f.valid) return nullptr;
  return {{"holdout_points", f.holdout_points},
          {"mae_m", number(f.mae_m)},
          {"max_m", number(f.max_m)},
          {"rms_m", number(f.rms_m)}};
}

struct TrendPoint {
  double t_s = 0.0;
  double rate_hz = NAN, latency_p99_s = NAN, epipolar_px = NAN, confidence = NAN, detection_rate = NAN;
};

// A frame pair as the page gets it: the overlays in pixels, serialised
// once for every page that asks; the JPEGs encoded once, on the first
// request, by whichever web thread asks.
struct FrameEntry {
  std::shared_ptr<const WebFrame> frame;
  std::shared_ptr<const vision::StereoModel> model;
  std::once_flag encoded_left, encoded_right, encoded_pair;
  std::string jpeg_left, jpeg_right, jpeg_pair;
  std::string overlay;  // a JSON object, without the age the answer adds
};

// How long /api/live?after=ID waits for a frame newer than ID.
constexpr double kLiveWaitS = 1.0;

json polyline(const std::vector<vision::Vec2>& pts) {
  json a = json::array();
  for (const auto& p : pts) a.push_back({std::round(p.x() * 10) / 10, std::round(p.y() * 10) / 10});
  return a;
}

// A point pair's epipolar geometry for the page (thesis 4.2.2): the left
// point's epipolar line drawn in the right image (observed pixels: the ideal
// line bent by the right camera's distortion) and the right point's distance
// to it in ideal pixels, the epipolar residual.
json epipolar_pair(const vision::StereoModel& model, const Eigen::Matrix3d& F, const vision::Vec2& left_px,
                   const vision::Vec2& right_px) {
  const vision::Vec2 l = vision::undistort_observed(model, vision::CameraSide::left, left_px);
  const vision::Vec2 r = vision::undistort_observed(model, vision::CameraSide::right, right_px);
  const Eigen::Vector3d ln = F * l.homogeneous();
  const double residual = std::abs(ln.dot(r.homogeneous())) / ln.head<2>().norm();
  std::vector<vision::Vec2> line;
  if (std::abs(ln.y()) > 1e-12) {
    for (double x = -20.0; x <= model.image.width + 20.0; x += 20.0)
      line.push_back(vision::distort_ideal(model, vision::CameraSide::right, {x, -(ln.x() * x + ln.z()) / ln.y()}));
  }
  return {{"left", polyline({left_px})[0]}, {"right", polyline({right_px})[0]}, {"line_right", polyline(line)},
          {"residual_px", std::round(residual * 100) / 100}};
}

// What the detector measured, drawn as it measured it: the band edges of
// both images. Over it, through the active model (observed pixels,
// distortion included, so the lines bend as the band does): the fitted axis,
// the silhouette it predicts (+-radius across the line of sight), the grab
// point, and the epipolar lines of the point pairs the box finds in both
// images (the gripper marker; during calibration the LEDs).
json make_overlay(const WebFrame& f, const vision::StereoModel* model, double radius_m) {
  json o{{"frame", f.id},
         {"width", f.left.cols},
         {"height", f.left.rows},
         {"calibrating", f.calibrating},
         {"pipe_found", f.pipe_found},
         {"why", f.why},
         {"quality", number(f.quality)},
         {"epipolar_px", number(f.epipolar_px)}};
  json sides{{"left", json::object()}, {"right", json::object()}};
  for (auto [key, edges] : {std::pair{"left", &f.edges_left}, std::pair{"right", &f.edges_right}}) {
    if (!(*edges)[0].empty()) sides[key]["edges"] = {polyline((*edges)[0]), polyline((*edges)[1])};
  }
  json stands = json::array();
  for (const auto& p : f.stands_m) stands.push_back({std::round(p.x() * 1000) / 1000, std::round(p.y() * 1000) / 1000});
  o["stands_m"] = stands;
  json epi = json::array();
  if (model) {
    const Eigen::Matrix3d F = vision::fundamental_matrix(*model);
    if (f.calibrating) {
      for (std::size_t k = 0; k < f.leds_left_px.size() && k < f.leds_right_px.size(); ++k)
        epi.push_back(epipolar_pair(*model, F, f.leds_left_px[k], f.leds_right_px[k]));
    } else if (f.marker_ok) {
      epi.push_back(epipolar_pair(*model, F, f.marker_left_px, f.marker_right_px));
      epi.back()["what"] = "gripper marker";
    }
  }
  o["epipolar"] = epi;
  if (!std::isfinite(f.epipolar_px) && !epi.empty()) {
    double sum = 0.0;
    for (const auto& e : epi) sum += e["residual_px"].get<double>();
    o["epipolar_px"] = sum / static_cast<double>(epi.size());
  }
  if (f.calibrating) {
    json l = json::array(), r = json::array();
    for (const auto& p : f.leds_left_px) l.push_back({p.x(), p.y()});
    for (const auto& p : f.leds_right_px) r.push_back({p.x(), p.y()});
    sides["left"]["leds"] = l;
    sides["right"]["leds"] = r;
    o["leds_expected"] = f.leds_expected;
  }
  if (model && f.pipe_found && f.joints_ok) {
    const vision::Vec3 g1 = vision::base_to_torso(f.theta1_rad, f.grab_m);
    const vision::Vec3 d1 = (vision::base_to_torso(f.theta1_rad, f.grab_m + f.axis_dir) - g1).normalized();
    vision::Vec3 across = d1.cross(vision::Vec3::UnitZ());
    if (across.norm() < 1e-6) across = vision::Vec3::UnitX();
    across.normalize();
    std::vector<vision::Vec2> axis_l, axis_r, e1_l, e1_r, e2_l, e2_r;
    for (int k = -30; k <= 30; ++k) {
      const vision::Vec3 p = g1 + d1 * (0.05 * k);
      if (auto pr = vision::project_model(*model, p)) {
        axis_l.push_back(pr->first);
        axis_r.push_back(pr->second);
      }
      if (auto pr = vision::project_model(*model, p + across * radius_m)) {
        e1_l.push_back(pr->first);
        e1_r.push_back(pr->second);
      }
      if (auto pr = vision::project_model(*model, p - across * radius_m)) {
        e2_l.push_back(pr->first);
        e2_r.push_back(pr->second);
      }
    }
    sides["left"]["axis"] = polyline(axis_l);
    sides["right"]["axis"] = polyline(axis_r);
    sides["left"]["silhouette"] = {polyline(e1_l), polyline(e2_l)};
    sides["right"]["silhouette"] = {polyline(e1_r), polyline(e2_r)};
    if (auto g = vision::project_model(*model, g1)) {
      sides["left"]["grab"] = {g->first.x(), g->first.y()};
      sides["right"]["grab"] = {g->second.x(), g->second.y()};
    }
  }
  o["sides"] = sides;
  return o;
}

}  // namespace

struct WebService::Impl {
  Impl(WebConfig c, const plc::RegisterImage& img)
      : cfg(std::move(c)), image(img), server(cfg.server), start_s(now_s()) {
    // The event log: what the service logs at info and above, kept in memory.
    ring = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(400);
    ring->set_pattern("%Y-%m-%d %H:%M:%S.%e %l %v");
    ring->set_level(spdlog::level::info);
    spdlog::default_logger()->sinks().push_back(ring);
    trends.resize(static_cast<std::size_t>(std::ceil(3600.0 / cfg.trend_period_s)));
    routes();
  }
  ~Impl() {
    auto& sinks = spdlog::default_logger()->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), ring), sinks.end());
  }

  WebConfig cfg;
  const plc::RegisterImage& image;
  drivers::http::HttpServer server;
  double start_s;
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> ring;

  mutable std::mutex snap_mutex;
  std::shared_ptr<const WebSnapshot> snap;
  std::atomic<double> last_watch_s{-1e9};
  std::atomic<double> last_frame_s{-1e9};

  std::mutex frames_mutex;
  std::deque<std::shared_ptr<FrameEntry>> frames;  // newest last, a few kept for late image requests

  // Frames handed over by the loop, for the answers of /api/live waiting for one.
  std::mutex live_mutex;
  std::condition_variable live_cv;
  std::uint64_t frames_handed = 0;
  std::atomic<bool> stopping_live{false};

  std::mutex trend_mutex;
  std::vector<TrendPoint> trends;  // ring
  std::size_t trend_next = 0, trend_count = 0;
  std::thread sampler;
  std::mutex stop_mutex;
  std::condition_variable stop_cv;
  bool stopping = false;

  const ImageLog* image_log = nullptr;

  std::shared_ptr<const WebSnapshot> latest() const {
    std::lock_guard lock(snap_mutex);
    return snap;
  }

  bool authorised(const drivers::http::HttpRequest& r) const {
    if (cfg.token.empty()) return true;
    if (r.param("token") == cfg.token) return true;
    return r.header("Authorization") == "Bearer " + cfg.token;
  }

  std::shared_ptr<FrameEntry> entry_for_latest() {
    const auto s = latest();
    if (!s || !s->frame) return nullptr;
    std::lock_guard lock(frames_mutex);
    if (!frames.empty() && frames.back()->frame == s->frame) return frames.back();
    auto e = std::make_shared<FrameEntry>();
    e->frame = s->frame;
    e->model = s->model;
    e->overlay = make_overlay(*s->frame, s->model.get(), 0.5 * cfg.pipe_diameter_m).dump();
    frames.push_back(e);
    while (frames.size() > 4) frames.pop_front();
    return e;
  }

  std::shared_ptr<FrameEntry> entry_by_id(std::uint64_t id) {
    std::lock_guard lock(frames_mutex);
    for (auto& e : frames)
      if (e->frame->id == id) return e;
    return nullptr;
  }

  // Left above right in one JPEG: one request and one encode per frame for
  // the page, which draws each half on its own canvas.
  const std::string& pair_jpeg(FrameEntry& e) {
    std::call_once(e.encoded_pair, [&] {
      const WebFrame& f = *e.frame;
      if (!f.pair.empty()) {
        e.jpeg_pair = encode_gray_jpeg(f.pair, cfg.jpeg_quality);
        return;
      }
      if (f.left.empty() || f.right.empty() || f.left.type() != f.right.type()) return;
      cv::Mat both(f.left.rows + f.right.rows, std::max(f.left.cols, f.right.cols), f.left.type(), cv::Scalar(0));
      f.left.copyTo(both(cv::Rect(0, 0, f.left.cols, f.left.rows)));
      f.right.copyTo(both(cv::Rect(0, f.left.rows, f.right.cols, f.right.rows)));
      e.jpeg_pair = encode_gray_jpeg(both, cfg.jpeg_quality);
    });
    return e.jpeg_pair;
  }

  void routes() {
    using drivers::http::HttpRequest;
    using drivers::http::HttpResponse;
    for (const auto& f : static_files()) {
      const std::string path = f.path;
      server.get(path, [f](const HttpRequest&, HttpResponse& o) {
        o.content_type = f.content_type;
        o.body = f.body;
        o.headers["Cache-Control"] = "no-cache";
      });
      if (path == "/index.html")
        server.get("/", [f](const HttpRequest&, HttpResponse& o) {
          o.content_type = f.content_type;
          o.body = f.body;
          o.headers["Cache-Control"] = "no-cache";
        });
    }
    auto json_route = [this](const std::string& path, std::function<json(const HttpRequest&)> fn) {
      server.get(path, [fn](const HttpRequest& r, HttpResponse& o) {
        o.content_type = "application/json";
        o.headers["Cache-Control"] = "no-store";
        o.body = fn(r).dump();
      });
    };
    json_route("/api/status", [this](const HttpRequest&) { return status_json(); });
    json_route("/api/registers", [this](const HttpRequest&) { return registers_json(); });
    json_route("/api/calibration", [this](const HttpRequest& r) { return calibration_json(r); });
    json_route("/api/log", [this](const HttpRequest&) { return log_json(); });
    json_route("/api/trends", [this](const HttpRequest&) { return trends_json(); });
    // ?after=ID (the frame the page has drawn): the answer waits, at most
    // kLiveWaitS, until the loop hands over a newer frame, so a page asks
    // once per frame and gets it as soon as it is handed over.
    server.get("/api/live", [this](const HttpRequest& r, HttpResponse& o) {
      o.content_type = "application/json";
      o.headers["Cache-Control"] = "no-store";
      if (!authorised(r)) return unauthorised(o);
      const std::string image = r.param("image");
      if (!image.empty() && image != "pair") {
        o.status = 400;
        o.body = "image must be pair\n";
        return;
      }
      last_watch_s = now_s();
      std::uint64_t seen = 0;  // frames handed over before the newest one is looked up
      {
        std::lock_guard lock(live_mutex);
        seen = frames_handed;
      }
      auto e = entry_for_latest();
      const std::string after = r.param("after");
      std::uint64_t have = 0;
      if (!after.empty()) {
        try {
          have = std::stoull(after);
        } catch (const std::exception&) {
          o.status = 400;
          o.body = "after must be a frame number\n";
          return;
        }
        const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(kLiveWaitS);
        while ((!e || e->frame->id == have) && !stopping_live.load()) {
          // publish() counts a frame after the snapshot that holds it is in
          // place: one handed over since `seen` was read is in `e` or wakes this.
          std::unique_lock lock(live_mutex);
          if (!live_cv.wait_until(lock, until, [&] { return frames_handed != seen || stopping_live.load(); })) break;
          seen = frames_handed;
          lock.unlock();
          e = entry_for_latest();
        }
      }
      if (!e) {
        o.body = R"({"frame":null})";
        return;
      }
      // The cached object with its age at this answer appended.
      const std::string age = json(now_s() - e->frame->capture_time_s).dump();
      std::string ov;
      ov.reserve(e->overlay.size() + age.size() + 12);
      ov.append(e->overlay, 0, e->overlay.size() - 1).append(",\"age_s\":").append(age).append("}");
      // The image only with a frame newer than the one the page has drawn.
      const bool newer = after.empty() || e->frame->id != have;
      const std::string* jpeg = image.empty() || !newer ? nullptr : &pair_jpeg(*e);
      if (!jpeg || jpeg->empty()) {
        o.body = std::move(ov);
        return;
      }
      // ?image=pair: the overlays and the frame pair's JPEG in one answer,
      // multipart/form-data (a browser's Response.formData() reads it), so
      // the page makes one request per frame, not two.
      static constexpr std::string_view kBoundary = "tdh-live-7c1f0e9a3b5d";
      if (std::string_view(*jpeg).find(kBoundary) != std::string_view::npos) {  // then JSON only: the page asks /api/image
        o.body = std::move(ov);
        return;
      }
      const std::string b(kBoundary);
      static const auto kEnd = std::make_shared<const std::string>("\r\n--" + b + "--\r\n");
      o.content_type = "multipart/form-data; boundary=" + b;
      o.body.reserve(ov.size() + 300);
      o.body.append("--").append(b).append("\r\nContent-Disposition: form-data; name=\"overlay\"\r\n")
          .append("Content-Type: application/json\r\n\r\n").append(ov).append("\r\n--").append(b)
          .append("\r\nContent-Disposition: form-data; name=\"image\"; filename=\"pair.jpg\"\r\n")
          .append("Content-Type: image/jpeg\r\n\r\n");
      // The JPEG itself is sent from the frame's entry, which the answer
      // keeps alive: no copy of it per page.
      o.shared = {std::shared_ptr<const std::string>(e, jpeg), kEnd};
    });
    server.get("/api/image", [this](const HttpRequest& r, HttpResponse& o) {
      if (!authorised(r)) return unauthorised(o);
      last_watch_s = now_s();
      const std::string side = r.param("side");
      if (side != "left" && side != "right" && side != "pair") {
        o.status = 400;
        o.body = "side must be left, right or pair\n";
        return;
      }
      std::shared_ptr<FrameEntry> e;
      const std::string id = r.param("frame");
      if (id.empty()) {
        e = entry_for_latest();
      } else {
        try {
          e = entry_by_id(std::stoull(id));
        } catch (const std::exception&) {
          o.status = 400;
          o.body = "frame must be a number\n";
          return;
        }
      }
      if (!e) {
        o.status = 404;
        o.body = "no such frame (frames are kept for a moment only)\n";
        return;
      }
      const WebFrame& f = *e->frame;
      const std::string* jpeg = nullptr;
      if (side == "pair") {
        jpeg = &pair_jpeg(*e);
      } else {
        const bool left = side == "left";
        std::call_once(left ? e->encoded_left : e->encoded_right, [&] {
          (left ? e->jpeg_left : e->jpeg_right) = encode_gray_jpeg(left ? f.left : f.right, cfg.jpeg_quality);
        });
        jpeg = left ? &e->jpeg_left : &e->jpeg_right;
      }
      if (jpeg->empty()) {
        o.status = 404;
        o.body = "no image in this frame\n";
        return;
      }
      o.content_type = "image/jpeg";
      o.headers["Cache-Control"] = "no-store";
      o.headers["X-Capture-Age"] = std::to_string(now_s() - f.capture_time_s);
      o.shared = {std::shared_ptr<const std::string>(e, jpeg)};
    });
    json_route("/api/imagelog", [this](const HttpRequest&) {
      json j{{"enabled", image_log != nullptr}};
      if (!image_log) return j;
      j["bytes"] = image_log->bytes();
      j["quota_bytes"] = static_cast<std::uint64_t>(image_log->config().quota_mb * 1024.0 * 1024.0);
      j["written"] = image_log->written();
      j["dropped"] = image_log->dropped();
      j["deleted"] = image_log->deleted();
      json a = json::array();
      const auto entries = image_log->entries();
      for (auto it = entries.rbegin(); it != entries.rend(); ++it)
        a.push_back({{"name", it->name}, {"reason", it->reason}, {"bytes", it->bytes}});
      j["entries"] = a;
      return j;
    });
    server.get("/api/imagelog/file", [this](const HttpRequest& r, HttpResponse& o) {
      const std::string file = r.param("file");
      const bool png = file.size() > 4 && file.substr(file.size() - 4) == ".png";
      if (png && !authorised(r)) return unauthorised(o);
      const std::string path = image_log ? image_log->file_path(r.param("entry"), file) : std::string();
      std::string body;
      try {
        if (!path.empty()) body = config::read_file(path);
      } catch (const std::exception&) {
        body.clear();  // deleted by the quota meanwhile
      }
      if (body.empty()) {
        o.status = 404;
        o.body = "no such entry or file in the image log\n";
        return;
      }
      o.content_type = png ? "image/png" : file == "result.json" ? "application/json" : "text/yaml; charset=utf-8";
      o.headers["Content-Disposition"] = "attachment; filename=\"" + r.param("entry") + "-" + file + "\"";
      o.body = std::move(body);
    });
    server.get("/metrics", [this](const HttpRequest&, HttpResponse& o) {
      o.content_type = "text/plain; version=0.0.4; charset=utf-8";
      o.body = metrics_text();
    });
  }

  void unauthorised(drivers::http::HttpResponse& o) {
    server.counters().unauthorized.fetch_add(1, std::memory_order_relaxed);
    o.status = 401;
    o.content_type = "text/plain";
    o.headers["WWW-Authenticate"] = "Bearer";
    o.body = "401 the images need the access token (?token=...)\n";
  }

  json status_json() {
    const auto in = image.input();
    const auto hold = image.holding();
    const plc::RegisterMap& map = image.map();
    const auto s = latest();
    json j;
    j["time_s"] = now_s();
    j["uptime_s"] = now_s() - start_s;
    j["map_version"] = map.version();
    j["generation"] = in->generation();
    if (const plc::Entry* e = map.find(names::status)) {
      const plc::Decoded d = in->get(names::status);
      j["status_word"] = d.code;
      json bits = json::array();
      for (const auto& b : e->bits)
        bits.push_back({{"name", b.name}, {"on", ((d.code >> b.bit) & 1u) != 0}, {"description", b.description}});
      j["status_bits"] = bits;
    }
    if (const plc::Entry* e = map.find(names::fault_code)) {
      const plc::Decoded d = in->get(names::fault_code);
      const plc::EnumValue* ev = e->enum_by_value(static_cast<std::uint16_t>(d.code));
      j["fault"] = {{"code", d.code},
                    {"name", ev ? ev->name : std::string("invalid")},
                    {"description", ev ? ev->description : std::string()}};
    }
    auto val = [&](const plc::BlockSnapshot& b, std::string_view n) {
      const plc::Decoded d = b.get(n);
      return d.valid() ? number(d.value) : json(nullptr);
    };
    j["grab_m"] = {val(*in, names::grab_x), val(*in, names::grab_y), val(*in, names::grab_z)};
    j["setpoint"] = {val(*in, names::setpoint_theta1), val(*in, names::setpoint_d2), val(*in, names::setpoint_theta3)};
    j["joints"] = {val(*hold, names::encoder_theta1), val(*hold, names::encoder_d2), val(*hold, names::encoder_theta3)};
    j["gripper_height_m"] = val(*hold, names::gripper_height);
    j["detection_quality"] = val(*in, names::detection_quality);
    j["result_counter"] = in->get(names::result_counter).code;
    j["processing_latency_s"] = val(*in, names::processing_latency);
    // The top view to scale: the arm from forward kinematics of the encoders
    // and of the set-points, the workspace the locator accepts grab points in.
    const vision::TdhGeometry geom;
    auto arm = [&](const plc::BlockSnapshot& b, std::string_view t1, std::string_view d2, std::string_view t3) -> json {
      const plc::Decoded a = b.get(t1), c = b.get(d2), e = b.get(t3);
      if (!a.valid() || !c.valid() || !e.valid()) return nullptr;
      const vision::Joints q{a.value, c.value, e.value};
      vision::TdhGeometry wrist_only = geom;
      wrist_only.a3_m = 0.0;
      const vision::Vec3 w = vision::forward(wrist_only, q), g = vision::forward(geom, q);
      return {{"wrist", {w.x(), w.y()}}, {"gripper", {g.x(), g.y()}}};
    };
    j["arm"] = arm(*hold, names::encoder_theta1, names::encoder_d2, names::encoder_theta3);
    j["arm_setpoint"] = arm(*in, names::setpoint_theta1, names::setpoint_d2, names::setpoint_theta3);
    const vision::PipeLocatorConfig loc;
    j["workspace"] = {{"x0", {loc.workspace_x0_m[0], loc.workspace_x0_m[1]}},
                      {"y0", {loc.workspace_y0_m[0], loc.workspace_y0_m[1]}}};
    j["reach"] = {{"d2_min_m", geom.limits.d2_min_m}, {"d2_max_m", geom.limits.d2_max_m}, {"a3_m", geom.a3_m},
                  {"theta1_min_rad", geom.limits.theta1_min_rad}, {"theta1_max_rad", geom.limits.theta1_max_rad}};
    if (s) {
      const auto& c = s->counters;
      j["frames"] = c.frames;
      j["results"] = c.results;
      j["epipolar_median_px"] = number(s->epipolar_median_px);
      j["model_degraded"] = s->model_degraded;
      json st = json::array();
      if (s->stands)
        for (const auto& p : *s->stands)
          st.push_back({{"x_m", std::round(p.xy_m.x() * 1000) / 1000},
                        {"y_m", std::round(p.xy_m.y() * 1000) / 1000},
                        {"sightings", p.sightings},
                        {"age_s", std::round((s->time_s - p.last_s) * 10) / 10}});
      j["stands"] = st;
      j["latency"] = {{"ready_to_snapshot_p50_s", number(quantile(c.ready_to_snapshot.counts, 0.5))},
                      {"ready_to_snapshot_p99_s", number(quantile(c.ready_to_snapshot.counts, 0.99))},
                      {"capture_to_snapshot_p50_s", number(quantile(c.capture_to_snapshot.counts, 0.5))},
                      {"capture_to_snapshot_p99_s", number(quantile(c.capture_to_snapshot.counts, 0.99))}};
    }
    {
      std::lock_guard lock(trend_mutex);
      if (trend_count > 0) {
        const TrendPoint& p = trends[(trend_next + trends.size() - 1) % trends.size()];
        j["rate_hz"] = number(p.rate_hz);
      }
    }
    const auto& hc = server.counters();
    j["web"] = {{"requests", hc.requests.load()}, {"active", hc.active.load()}, {"token", !cfg.token.empty()}};
    return j;
  }

  json registers_json() {
    const auto in = image.input();
    const auto hold = image.holding();
    const plc::RegisterMap& map = image.map();
    json j{{"time_s", now_s()}, {"generation", in->generation()}, {"map_version", map.version()}};
    for (const auto& [block, snap, key] :
         {std::tuple{plc::Block::input, in.get(), "input"}, std::tuple{plc::Block::holding, hold.get(), "holding"}}) {
      json a = json::array();
      for (plc::EntryId id : map.block_entries(block)) a.push_back(decoded_entry(map.entry(id), *snap));
      j[key] = a;
    }
    return j;
  }

  json calibration_json(const drivers::http::HttpRequest& r) {
    const auto in = image.input();
    const auto s = latest();
    json j;
    if (const plc::Entry* e = image.map().find(names::calib_phase)) {
      const plc::EnumValue* ev = e->enum_by_value(static_cast<std::uint16_t>(in->get(names::calib_phase).code));
      j["phase"] = ev ? ev->name : std::string("invalid");
    }
    const plc::Decoded pr = in->get(names::calib_progress);
    j["progress_percent"] = pr.valid() ? number(pr.value) : json(nullptr);
    j["samples"] = in->get(names::calib_samples).code;
    if (s) {
      j["state"] = s->calibration_state;
      j["frames"] = s->calibration_frames;
      j["last"] = figures_json(s->last_calibration);
      j["active_model"] = figures_json(s->active_model);
      j["message"] = s->last_calibration_message;
      j["method"] = s->model ? std::string(vision::to_string(s->model->method)) : std::string();
      j["frames_rejected"] = s->counters.calibration_frames_rejected;
      j["frames_seen"] = s->counters.calibration_frames;
      if (s->active_model.valid) {
        // The active model's figures in the units of the model file's accuracy test.
        j["active_model"]["std_m"] = s->model ? number(s->model->figures.std_ed_m) : json(nullptr);
        j["active_model"]["rms_reproj_px"] = s->model ? number(s->model->figures.rms_reproj_px) : json(nullptr);
        j["active_model"]["samples"] = s->model ? s->model->figures.samples : 0;
      }
      j["error_map"] = error_map_json(s->error_map.get(), r.param("map"));
    }
    return j;
  }

  // The last calibration's accuracy test, point by point: each held-out
  // LED at its position in {0} with its 3-D error (mm, and whether the test
  // left it out). The points (tens of kB) only when the client does not
  // have this map yet: ?map=ID of the one it has.
  static json error_map_json(const CalibrationErrorMap* m, const std::string& have) {
    if (!m) return nullptr;
    json j{{"id", m->id}, {"method", m->method}, {"accepted_model", m->accepted_model}, {"n", m->points.size()}};
    double mx = 0.0, lx = 1e9, hx = -1e9, ly = 1e9, hy = -1e9;
    for (const auto& p : m->points) {
      if (!p.left_out) mx = std::max(mx, p.ed_m);
      lx = std::min(lx, p.p0.x()); hx = std::max(hx, p.p0.x());
      ly = std::min(ly, p.p0.y()); hy = std::max(hy, p.p0.y());
    }
    j["max_kept_m"] = mx;
    if (!m->points.empty()) j["extent_m"] = {{"x", {lx, hx}}, {"y", {ly, hy}}};
    if (have == std::to_string(m->id)) return j;
    // [x, y, z in mm, error in 0.1 mm, error x/y/z in 0.1 mm, left out 0/1]: compact, as the page draws them.
    json pts = json::array();
    for (const auto& p : m->points) {
      auto mm = [](double v) { return static_cast<long>(std::lround(v * 1000.0)); };
      auto dmm = [](double v) { return static_cast<long>(std::lround(v * 10000.0)); };
      pts.push_back({mm(p.p0.x()), mm(p.p0.y()), mm(p.p0.z()), dmm(p.ed_m), dmm(p.error_m.x()), dmm(p.error_m.y()),
                     dmm(p.error_m.z()), p.left_out ? 1 : 0});
    }
    j["columns"] = {"x_mm", "y_mm", "z_mm", "error_0.1mm", "ex_0.1mm", "ey_0.1mm", "ez_0.1mm", "left_out"};
    j["points"] = pts;
    return j;
  }

  json log_json() {
    json a = json::array();
    for (auto& line : ring->last_formatted(200)) {
      while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
      a.push_back(line);
    }
    return {{"lines", a}};
  }

  json trends_json() {
    std::lock_guard lock(trend_mutex);
    json t = json::array(), rate = json::array(), lat = json::array(), epi = json::array(), conf = json::array(),
         det = json::array();
    const double now = now_s();
    for (std::size_t k = 0; k < trend_count; ++k) {
      const TrendPoint& p = trends[(trend_next + trends.size() - trend_count + k) % trends.size()];
      t.push_back(std::round((p.t_s - now) * 10) / 10);
      rate.push_back(number(p.rate_hz));
      lat.push_back(number(p.latency_p99_s));
      epi.push_back(number(p.epipolar_px));
      conf.push_back(number(p.confidence));
      det.push_back(number(p.detection_rate));
    }
    return {{"period_s", cfg.trend_period_s}, {"t_s", t},         {"rate_hz", rate},      {"latency_p99_s", lat},
            {"epipolar_px", epi},             {"confidence", conf}, {"detection_rate", det}};
  }

  std::string metrics_text() {
    std::ostringstream m;
    m.precision(9);
    const auto s = latest();
    const auto in = image.input();
    auto gauge = [&](const char* name, const char* help, double v) {
      m << "# HELP " << name << " " << help << "\n# TYPE " << name << " gauge\n" << name << " ";
      if (std::isfinite(v)) m << v; else m << "NaN";
      m << "\n";
    };
    auto counter = [&](const char* name, const char* help, std::uint64_t v) {
      m << "# HELP " << name << " " << help << "\n# TYPE " << name << " counter\n" << name << " " << v << "\n";
    };
    gauge("tdh_up", "1 while the service publishes", s ? 1.0 : 0.0);
    gauge("tdh_uptime_seconds", "time since the service started", now_s() - start_s);
    gauge("tdh_status_word", "the status register as a number", in->get(names::status).code);
    gauge("tdh_fault_code", "the fault_code register (0: none)", in->get(names::fault_code).code);
    if (const plc::Entry* e = image.map().find(names::status)) {
      m << "# HELP tdh_status_bit one status bit\n# TYPE tdh_status_bit gauge\n";
      const auto code = in->get(names::status).code;
      for (const auto& b : e->bits) m << "tdh_status_bit{bit=\"" << b.name << "\"} " << ((code >> b.bit) & 1u) << "\n";
    }
    auto reg = [&](std::string_view n) {
      const plc::Decoded d = in->get(n);
      return d.valid() ? d.value : NAN;
    };
    gauge("tdh_detection_quality", "confidence of the last result, 0..1", reg(names::detection_quality));
    gauge("tdh_calibration_progress_percent", "in-situ calibration progress", reg(names::calib_progress));
    gauge("tdh_accuracy_mae_meters", "held-out mean error of the model on the registers", reg(names::accuracy_mae));
    gauge("tdh_accuracy_max_meters", "held-out max error", reg(names::accuracy_max));
    gauge("tdh_accuracy_rms_meters", "held-out rms error", reg(names::accuracy_rms));
    gauge("tdh_accuracy_points", "held-out points of the figures", reg(names::accuracy_points));
    if (s) {
      const auto& c = s->counters;
      counter("tdh_frames_total", "frame pairs processed", c.frames);
      counter("tdh_results_total", "valid grab points published", c.results);
      counter("tdh_no_pipe_total", "frames without a grab point in pipe mode", c.no_pipe);
      counter("tdh_low_confidence_total", "frames refused for low confidence", c.low_confidence);
      counter("tdh_calibration_frames_total", "calibration frames seen", c.calibration_frames);
      counter("tdh_calibration_frames_rejected_total", "calibration frames whose LEDs were not all found",
              c.calibration_frames_rejected);
      gauge("tdh_detection_rate", "results over frames since start",
            c.frames ? static_cast<double>(c.results) / static_cast<double>(c.frames) : NAN);
      m << "# HELP tdh_fault_entries_total times the fault code became this value\n"
           "# TYPE tdh_fault_entries_total counter\n";
      const plc::Entry* fe = image.map().find(names::fault_code);
      for (std::size_t i = 1; i < c.fault_entries.size(); ++i) {
        const plc::EnumValue* ev = fe ? fe->enum_by_value(static_cast<std::uint16_t>(i)) : nullptr;
        if (!ev && c.fault_entries[i] == 0) continue;
        m << "tdh_fault_entries_total{fault=\"" << (ev ? ev->name : std::to_string(i)) << "\"} " << c.fault_entries[i]
          << "\n";
      }
      auto histogram = [&](const char* name, const char* help, const Histogram& h) {
        m << "# HELP " << name << " " << help << "\n# TYPE " << name << " histogram\n";
        std::uint64_t cum = 0;
        for (std::size_t i = 0; i < kLatencyBuckets.size(); ++i) {
          cum += h.counts[i];
          m << name << "_bucket{le=\"" << kLatencyBuckets[i] << "\"} " << cum << "\n";
        }
        m << name << "_bucket{le=\"+Inf\"} " << h.count << "\n"
          << name << "_sum " << h.sum_s << "\n"
          << name << "_count " << h.count << "\n";
      };
      histogram("tdh_frame_ready_to_snapshot_seconds", "frame ready to snapshot published", c.ready_to_snapshot);
      histogram("tdh_capture_to_snapshot_seconds", "capture instant to snapshot published", c.capture_to_snapshot);
      gauge("tdh_epipolar_residual_median_pixels", "epipolar monitor's median residual", s->epipolar_median_px);
      gauge("tdh_model_degraded", "1 when the epipolar monitor says recalibrate", s->model_degraded ? 1.0 : 0.0);
    }
    const auto& hc = server.counters();
    counter("tdh_web_requests_total", "web requests answered", hc.requests.load());
    m << "# HELP tdh_web_refused_total web requests and connections refused, by reason\n"
         "# TYPE tdh_web_refused_total counter\n"
      << "tdh_web_refused_total{reason=\"not_found\"} " << hc.not_found.load() << "\n"
      << "tdh_web_refused_total{reason=\"bad_request\"} " << hc.bad_request.load() << "\n"
      << "tdh_web_refused_total{reason=\"unauthorized\"} " << hc.unauthorized.load() << "\n"
      << "tdh_web_refused_total{reason=\"method_not_allowed\"} " << hc.method_not_allowed.load() << "\n"
      << "tdh_web_refused_total{reason=\"header_timeout\"} " << hc.header_timeout.load() << "\n"
      << "tdh_web_refused_total{reason=\"header_too_large\"} " << hc.header_too_large.load() << "\n"
      << "tdh_web_refused_total{reason=\"busy\"} " << hc.busy.load() << "\n"
      << "tdh_web_refused_total{reason=\"slow_client\"} " << hc.slow_client.load() << "\n";
    gauge("tdh_web_connections", "web connections open", hc.active.load());
    if (image_log) {
      counter("tdh_image_log_written_total", "image log entries written", image_log->written());
      counter("tdh_image_log_dropped_total", "image log records dropped (writer behind)", image_log->dropped());
      counter("tdh_image_log_deleted_total", "image log entries deleted by the quota", image_log->deleted());
      gauge("tdh_image_log_bytes", "image log size on disk", static_cast<double>(image_log->bytes()));
    }
    return m.str();
  }

  // One trend point per period from the differences of the loop's totals.
  void sample_loop() {
    LoopCounters prev;
    double prev_t = now_s();
    bool have_prev = false;
    std::unique_lock lock(stop_mutex);
    while (!stop_cv.wait_for(lock, std::chrono::duration<double>(cfg.trend_period_s), [&] { return stopping; })) {
      const auto s = latest();
      if (!s) continue;
      const double t = now_s();
      const LoopCounters& c = s->counters;
      if (have_prev && t > prev_t) {
        TrendPoint p;
        p.t_s = t;
        const auto frames = c.frames - prev.frames;
        p.rate_hz = static_cast<double>(frames) / (t - prev_t);
        std::array<std::uint64_t, kLatencyBuckets.size() + 1> d{};
        for (std::size_t i = 0; i < d.size(); ++i) d[i] = c.capture_to_snapshot.counts[i] - prev.capture_to_snapshot.counts[i];
        p.latency_p99_s = quantile(d, 0.99);
        const auto en = c.epipolar_n - prev.epipolar_n;
        p.epipolar_px = en ? (c.epipolar_sum_px - prev.epipolar_sum_px) / static_cast<double>(en) : NAN;
        const auto cn = c.confidence_n - prev.confidence_n;
        p.confidence = cn ? (c.confidence_sum - prev.confidence_sum) / static_cast<double>(cn) : NAN;
        p.detection_rate = frames ? static_cast<double>(c.results - prev.results) / static_cast<double>(frames) : NAN;
        std::lock_guard tl(trend_mutex);
        trends[trend_next] = p;
        trend_next = (trend_next + 1) % trends.size();
        trend_count = std::min(trend_count + 1, trends.size());
      }
      prev = c;
      prev_t = t;
      have_prev = true;
    }
  }
};

WebService::WebService(WebConfig cfg, const plc::RegisterImage& image)
    : impl_(std::make_unique<Impl>(std::move(cfg), image)) {}

WebService::~WebService() { stop(); }

void WebService::start() {
  impl_->server.start();
  impl_->sampler = std::thread([this] { impl_->sample_loop(); });
}

void WebService::stop() {
  {
    std::lock_guard lock(impl_->live_mutex);
    impl_->stopping_live = true;
  }
  impl_->live_cv.notify_all();
  {
    std::lock_guard lock(impl_->stop_mutex);
    impl_->stopping = true;
  }
  impl_->stop_cv.notify_all();
  if (impl_->sampler.joinable()) impl_->sampler.join();
  impl_->server.stop();
}

void WebService::set_image_log(const ImageLog* log) { impl_->image_log = log; }

int WebService::port() const { return impl_->server.port(); }

void WebService::publish(std::shared_ptr<const WebSnapshot> snap) {
  std::shared_ptr<const WebSnapshot> old;
  const bool new_frame = snap && snap->frame && (!impl_->snap || impl_->snap->frame != snap->frame);
  {
    std::lock_guard lock(impl_->snap_mutex);
    old = std::exchange(impl_->snap, std::move(snap));
  }
  if (new_frame) {
    // At most frame_rate_hz: wakes the pages' waiting /api/live answers (a
    // futex wake when one waits, nothing when none does).
    {
      std::lock_guard lock(impl_->live_mutex);
      ++impl_->frames_handed;
    }
    impl_->live_cv.notify_all();
  }
  // `old` (and maybe its frame) is freed here, outside the lock.
}

bool WebService::wants_frame(double now) const {
  return now - impl_->last_watch_s.load(std::memory_order_relaxed) < impl_->cfg.watch_timeout_s &&
         now - impl_->last_frame_s.load(std::memory_order_relaxed) >= 1.0 / impl_->cfg.frame_rate_hz;
}

void WebService::frame_taken(double now) { impl_->last_frame_s.store(now, std::memory_order_relaxed); }

const drivers::http::HttpCounters& WebService::http_counters() const { return impl_->server.counters(); }

}  // namespace tdh::web
