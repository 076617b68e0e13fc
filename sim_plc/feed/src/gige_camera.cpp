#include "tdh/sim/feed/gige_camera.hpp"

#include <arv.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>

namespace tdh::sim::feed {

namespace {

std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void fill_trampoline(ArvBuffer* buffer, void* self, guint32 exposure_us, guint32 gain, ArvPixelFormat format) {
  if (buffer == nullptr || format != ARV_PIXEL_FORMAT_MONO_8) return;
  static_cast<GigeFakeCamera*>(self)->fill(buffer, exposure_us, gain);
}

ArvFakeCamera* fake_of(void* gv) { return arv_gv_fake_camera_get_fake_camera(static_cast<ArvGvFakeCamera*>(gv)); }

}  // namespace

GigeFakeCamera::GigeFakeCamera(const std::string& address, const std::string& serial, int sensor_width,
                               int sensor_height, FillImage fill, double trigger_poll_hz)
    : address_(address), serial_(serial), fill_(std::move(fill)) {
  ArvGvFakeCamera* gv = arv_gv_fake_camera_new(address.c_str(), serial.c_str());
  if (gv == nullptr) return;
  gv_ = gv;
  ArvFakeCamera* fake = fake_of(gv_);
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH, static_cast<guint32>(sensor_width));
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT, static_cast<guint32>(sensor_height));
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_WIDTH, static_cast<guint32>(sensor_width));
  arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_HEIGHT, static_cast<guint32>(sensor_height));
  arv_fake_camera_set_trigger_frequency(fake, trigger_poll_hz);
  arv_fake_camera_set_fill_pattern(fake, fill_trampoline, this);
}

GigeFakeCamera::~GigeFakeCamera() {
  // Unref joins the camera's thread, so no callback runs after this.
  if (gv_ != nullptr) g_object_unref(gv_);
}

bool GigeFakeCamera::running() const {
  return gv_ != nullptr && arv_gv_fake_camera_is_running(static_cast<ArvGvFakeCamera*>(gv_));
}

void GigeFakeCamera::set_lost_packet_ratio(double ratio) {
  if (gv_ != nullptr) g_object_set(gv_, "gvsp-lost-ratio", ratio, nullptr);
}

std::uint32_t GigeFakeCamera::register_value(std::uint32_t address) const {
  guint32 v = 0;
  if (gv_ != nullptr) arv_fake_camera_read_register(fake_of(gv_), address, &v);
  return v;
}

void GigeFakeCamera::fill(void* arv_buffer, std::uint32_t exposure_us, std::uint32_t gain) {
  auto* buffer = static_cast<ArvBuffer*>(arv_buffer);
  FakeImageRequest req;
  req.width = arv_buffer_get_image_width(buffer);
  req.height = arv_buffer_get_image_height(buffer);
  req.offset_x = static_cast<int>(register_value(ARV_FAKE_CAMERA_REGISTER_X_OFFSET));
  req.offset_y = static_cast<int>(register_value(ARV_FAKE_CAMERA_REGISTER_Y_OFFSET));
  req.exposure_us = exposure_us;
  req.gain = gain;
  // The fake camera stamps with the wall clock; the box's cameras are on
  // CLOCK_MONOTONIC (the simulator's world time), so the stamp is ours.
  req.now_ns = now_ns();
  // The buffer holds the payload of the ROI the stream started with; the
  // fake camera refuses (size mismatch) before calling us when it is smaller.
  size_t size = 0;
  auto* pixels = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
  if (pixels == nullptr || req.width <= 0 || req.height <= 0) return;
  const std::int64_t stamp = fill_ ? fill_(req, pixels) : req.now_ns;
  arv_buffer_set_timestamp(buffer, static_cast<guint64>(stamp));
  images_.fetch_add(1);
}

GigeStereoFeed::GigeStereoFeed(const World& world, RenderOptions options, unsigned seed, GigeStereoFeedConfig cfg)
    : renderer_(world, options, seed), cfg_(std::move(cfg)) {}

GigeStereoFeed::~GigeStereoFeed() { stop(); }

std::unique_ptr<GigeFakeCamera> GigeStereoFeed::make(int side) {
  const auto& img = renderer_.world().rig.image;
  return std::make_unique<GigeFakeCamera>(
      side == 0 ? cfg_.left_address : cfg_.right_address, side == 0 ? cfg_.left_serial : cfg_.right_serial,
      img.width, img.height,
      [this, side](const FakeImageRequest& req, std::uint8_t* px) { return fill(side, req, px); },
      cfg_.trigger_poll_hz);
}

bool GigeStereoFeed::start(StateAt state_at, std::string* error) {
  stop();
  state_at_ = std::move(state_at);
  for (int side = 0; side < 2; ++side) {
    cams_[side] = make(side);
    if (!cams_[side]->running()) {
      if (error) {
        *error = "GigE Vision camera " + cams_[side]->serial() + " cannot start on " + cams_[side]->address() +
                 " (no interface holds that address)";
      }
      stop();
      return false;
    }
  }
  return true;
}

void GigeStereoFeed::stop() {
  cams_[0].reset();
  cams_[1].reset();
}

void GigeStereoFeed::power(int side, bool on) {
  if (!on) {
    cams_[side].reset();
  } else if (!cams_[side]) {
    cams_[side] = make(side);
  }
}

GigeStereoFeedStats GigeStereoFeed::stats() const {
  std::lock_guard lock(mu_);
  return stats_;
}

std::int64_t GigeStereoFeed::fill(int side, const FakeImageRequest& req, std::uint8_t* pixels) {
  std::lock_guard lock(mu_);
  // The other camera took this instant of the world a moment ago: the same
  // render, the same stamp. Otherwise this camera opens a new capture.
  const bool same = have_capture_ && !taken_[side] && req.now_ns - capture_ns_ <= cfg_.same_capture_ns;
  if (!same) {
    capture_ns_ = req.now_ns;
    have_capture_ = false;
    taken_[0] = taken_[1] = false;
    ++stats_.captures;
    std::optional<WorldState> state;
    if (state_at_) state = state_at_(static_cast<double>(capture_ns_) * 1e-9);
    if (state) {
      const std::int64_t t0 = now_ns();
      renderer_.render(*state, next_id_++, pair_);
      stats_.max_render_s = std::max(stats_.max_render_s, static_cast<double>(now_ns() - t0) * 1e-9);
      have_capture_ = true;
    } else {
      ++stats_.no_state;
    }
  }
  taken_[side] = true;
  ++stats_.images[side];
  std::memset(pixels, 0, static_cast<size_t>(req.width) * static_cast<size_t>(req.height));
  if (!have_capture_) {
    // No world yet: a black image at the instant, as a capped lens would give.
    return capture_ns_;
  }
  const cv::Mat& src = side == 0 ? pair_.left : pair_.right;
  cv::Mat dst(req.height, req.width, CV_8UC1, pixels);
  const cv::Rect roi = cv::Rect(req.offset_x, req.offset_y, req.width, req.height) & cv::Rect(0, 0, src.cols, src.rows);
  if (roi.area() > 0) {
    const double scale = (req.exposure_us / cfg_.nominal_exposure_us) * std::pow(10.0, req.gain / 20.0);
    const cv::Rect at(roi.x - req.offset_x, roi.y - req.offset_y, roi.width, roi.height);
    if (std::abs(scale - 1.0) < 1e-9) {
      src(roi).copyTo(dst(at));
    } else {
      src(roi).convertTo(dst(at), CV_8UC1, scale);
    }
  }
  return capture_ns_;
}

}  // namespace tdh::sim::feed
