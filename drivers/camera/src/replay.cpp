#include "tdh/drivers/camera/replay.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

namespace tdh::drivers::camera {

namespace {

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

// Recordings are PNG pairs. Anything else is not handed to OpenCV, which
// picks a decoder by the content and some of whose decoders abort the
// process on a bad file (GDCM's assertion on a short DICOM header).
bool starts_as_png(const std::string& path) {
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  unsigned char h[8];
  std::ifstream f(path, std::ios::binary);
  return f.read(reinterpret_cast<char*>(h), sizeof h) && std::equal(h, h + 8, sig);
}

cv::Mat load_mono(const std::string& path) {
  if (!starts_as_png(path)) return {};
  cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (m.empty()) return m;
  if (m.type() == CV_8UC3) cv::cvtColor(m, m, cv::COLOR_BGR2GRAY);
  else if (m.type() == CV_8UC4) cv::cvtColor(m, m, cv::COLOR_BGRA2GRAY);
  else if (m.type() == CV_16UC1) m.convertTo(m, CV_8U, 1.0 / 257.0);
  return m.type() == CV_8UC1 ? m : cv::Mat();
}

}  // namespace

ReplaySource::ReplaySource(ReplayConfig cfg) : cfg_(std::move(cfg)) {}

SourceStatus ReplaySource::open() {
  rows_.clear();
  const std::string csv = cfg_.dir + "/frames.csv";
  std::ifstream in(csv);
  if (!in) return SourceStatus::failure(error_ = "cannot read " + csv);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1 || line.empty()) continue;  // header
    const auto c = split_csv(line);
    auto bad = [&](const std::string& what) {
      return SourceStatus::failure(error_ = csv + ":" + std::to_string(line_no) + ": " + what);
    };
    if (c.size() != 7) return bad("expected 7 columns (frame_id,capture_ns,left,right,theta1_rad,d2_m,theta3_rad)");
    Row r;
    try {
      r.frame_id = std::stoull(c[0]);
      r.capture_ns = std::stoll(c[1]);
      if (!c[4].empty()) r.joints = JointSample{std::stod(c[4]), std::stod(c[5]), std::stod(c[6])};
    } catch (const std::exception&) {
      return bad("not a number");
    }
    r.left = cfg_.dir + "/" + c[2];
    r.right = cfg_.dir + "/" + c[3];
    rows_.push_back(std::move(r));
  }
  if (rows_.empty()) return SourceStatus::failure(error_ = csv + ": no frames");
  return SourceStatus::success();
}

SourceStatus ReplaySource::start() {
  next_ = 0;
  if (rows_.empty()) return SourceStatus::failure(error_ = "replay " + cfg_.dir + " not open");
  t0_recorded_ = rows_.front().capture_ns;
  t0_now_ = monotonic_ns();
  return SourceStatus::success();
}

ReadStatus ReplaySource::read(StereoFrame& out, std::chrono::milliseconds timeout) {
  if (next_ >= rows_.size()) {
    if (!cfg_.loop || rows_.empty()) return ReadStatus::end;
    next_ = 0;
    t0_now_ = monotonic_ns();
  }
  const Row& r = rows_[next_];
  std::int64_t capture = r.capture_ns;
  if (cfg_.realtime) {
    capture = t0_now_ + (r.capture_ns - t0_recorded_);
    const std::int64_t wait = capture - monotonic_ns();
    if (wait > 0) {
      if (wait > std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count()) {
        std::this_thread::sleep_for(timeout);
        return ReadStatus::timeout;
      }
      std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
    }
  }
  ++next_;
  StereoFrame f;
  f.left = load_mono(r.left);
  f.right = load_mono(r.right);
  if (f.left.empty() || f.right.empty()) {
    error_ = "unreadable or truncated image: " + (f.left.empty() ? r.left : r.right);
    return ReadStatus::lost;
  }
  if (f.left.size() != f.right.size()) {
    error_ = "left and right differ in size: " + r.left;
    return ReadStatus::lost;
  }
  f.frame_id = r.frame_id;
  f.capture_ns = capture;
  f.joints = r.joints;
  out = std::move(f);
  return ReadStatus::ok;
}

Recorder::Recorder(std::string dir) : dir_(std::move(dir)) {
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec) {
    error_ = "cannot create " + dir_ + ": " + ec.message();
    return;
  }
  const std::string csv = dir_ + "/frames.csv";
  csv_ = std::fopen(csv.c_str(), "w");
  if (!csv_) {
    error_ = "cannot write " + csv;
    return;
  }
  std::fputs("frame_id,capture_ns,left,right,theta1_rad,d2_m,theta3_rad\n", csv_);
}

Recorder::~Recorder() {
  if (csv_) std::fclose(csv_);
}

bool Recorder::write(const StereoFrame& f) {
  if (!csv_) return false;
  char name[64];
  std::snprintf(name, sizeof name, "%08llu", static_cast<unsigned long long>(f.frame_id));
  const std::string l = std::string(name) + "_l.png";
  const std::string r = std::string(name) + "_r.png";
  if (!cv::imwrite(dir_ + "/" + l, f.left) || !cv::imwrite(dir_ + "/" + r, f.right)) {
    error_ = "cannot write " + dir_ + "/" + l;
    return false;
  }
  if (f.joints) {
    std::fprintf(csv_, "%llu,%lld,%s,%s,%.17g,%.17g,%.17g\n", static_cast<unsigned long long>(f.frame_id),
                 static_cast<long long>(f.capture_ns), l.c_str(), r.c_str(), f.joints->theta1_rad, f.joints->d2_m,
                 f.joints->theta3_rad);
  } else {
    std::fprintf(csv_, "%llu,%lld,%s,%s,,,\n", static_cast<unsigned long long>(f.frame_id),
                 static_cast<long long>(f.capture_ns), l.c_str(), r.c_str());
  }
  std::fflush(csv_);
  ++frames_;
  return true;
}

long record(FrameSource& source, Recorder& recorder, long max_frames, std::chrono::milliseconds timeout) {
  long n = 0;
  int misses = 0;
  StereoFrame f;
  while (n < max_frames) {
    const ReadStatus s = source.read(f, timeout);
    if (s == ReadStatus::end) break;
    if (s != ReadStatus::ok) {
      if (++misses > 50) break;  // a source that stays silent ends the recording
      continue;
    }
    misses = 0;
    if (!recorder.write(f)) break;
    ++n;
  }
  return n;
}

}  // namespace tdh::drivers::camera
