#include "plot.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace tdh::calib {

namespace {

const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrey(150, 150, 150);
const cv::Scalar kLight(225, 225, 225);
const cv::Scalar kWhite(255, 255, 255);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.45, int thickness = 1,
          cv::Scalar colour = kBlack) {
  cv::putText(img, s, at, kFont, scale, colour, thickness, cv::LINE_AA);
}

cv::Size text_size(const std::string& s, double scale = 0.45, int thickness = 1) {
  int base = 0;
  return cv::getTextSize(s, kFont, scale, thickness, &base);
}

// Centred horizontally on x.
void text_centred(cv::Mat& img, const std::string& s, int x, int y, double scale = 0.45, int thickness = 1) {
  text(img, s, {x - text_size(s, scale, thickness).width / 2, y}, scale, thickness);
}

// Rotated by 90 degrees (reads bottom to top), centred vertically on y.
void text_vertical(cv::Mat& img, const std::string& s, int x, int y, double scale = 0.45) {
  const cv::Size sz = text_size(s, scale);
  cv::Mat tile(sz.height + 8, sz.width + 4, CV_8UC3, kWhite);
  text(tile, s, {2, sz.height + 2}, scale);
  cv::Mat rotated;
  cv::rotate(tile, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
  const cv::Rect roi(x, y - rotated.rows / 2, rotated.cols, rotated.rows);
  if ((roi & cv::Rect(0, 0, img.cols, img.rows)) == roi) rotated.copyTo(img(roi));
}

std::string fmt(double v, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

// A 1-2-5 step giving about `target` intervals over the range.
double nice_step(double range, int target) {
  const double raw = range / std::max(target, 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    if (raw <= m * mag) return m * mag;
  }
  return 10.0 * mag;
}

int decimals_for(double step) { return std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9))); }

// Viridis, perceptually uniform and readable in grey print, in 32 steps:
// the eye cannot rank finer steps of a scatter, and the PNG stays small.
cv::Scalar colour_of(double t) {
  t = std::floor(std::clamp(t, 0.0, 1.0) * 31.999) / 31.0;
  static const cv::Mat lut = [] {
    cv::Mat ramp(1, 256, CV_8UC1);
    for (int i = 0; i < 256; ++i) ramp.at<unsigned char>(0, i) = static_cast<unsigned char>(i);
    cv::Mat out;
    cv::applyColorMap(ramp, out, cv::COLORMAP_VIRIDIS);
    return out;
  }();
  const int i = std::clamp(static_cast<int>(std::lround(t * 255.0)), 0, 255);
  const cv::Vec3b c = lut.at<cv::Vec3b>(0, i);
  return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

// Linear axis mapping value -> pixel.
struct Axis {
  double lo, hi;
  int p_lo, p_hi;
  int at(double v) const { return static_cast<int>(std::lround(p_lo + (v - lo) / (hi - lo) * (p_hi - p_lo))); }
};

void draw_frame(cv::Mat& img, const Axis& ax, const Axis& ay, const std::string& xlabel, const std::string& ylabel,
                bool grid) {
  const cv::Rect box(cv::Point(ax.p_lo, ay.p_hi), cv::Point(ax.p_hi, ay.p_lo));
  const double sx = nice_step(ax.hi - ax.lo, 5), sy = nice_step(ay.hi - ay.lo, 5);
  for (double v = std::ceil(ax.lo / sx - 1e-9) * sx; v <= ax.hi + 1e-9 * sx; v += sx) {
    const int x = ax.at(v);
    if (grid) cv::line(img, {x, box.y}, {x, box.y + box.height}, kLight, 1);
    cv::line(img, {x, box.y + box.height}, {x, box.y + box.height + 5}, kBlack, 1);
    text_centred(img, fmt(std::abs(v) < 1e-12 ? 0.0 : v, decimals_for(sx)), x, box.y + box.height + 20, 0.4);
  }
  for (double v = std::ceil(ay.lo / sy - 1e-9) * sy; v <= ay.hi + 1e-9 * sy; v += sy) {
    const int y = ay.at(v);
    if (grid) cv::line(img, {box.x, y}, {box.x + box.width, y}, kLight, 1);
    cv::line(img, {box.x - 5, y}, {box.x, y}, kBlack, 1);
    const std::string s = fmt(std::abs(v) < 1e-12 ? 0.0 : v, decimals_for(sy));
    text(img, s, {box.x - 9 - text_size(s, 0.4).width, y + 5}, 0.4);
  }
  cv::rectangle(img, box, kBlack, 1);
  text_centred(img, xlabel, box.x + box.width / 2, box.y + box.height + 42);
  text_vertical(img, ylabel, box.x - 62, box.y + box.height / 2);
}

}  // namespace

cv::Mat draw_error_maps(const std::vector<MapPanel>& panels, const std::string& title, double x_lo_m, double x_hi_m,
                        double y_lo_m, double y_hi_m, double vmax_m) {
  // Keep the metric aspect ratio: 1 m is the same length on both axes.
  const int plot_w = 400;
  const int plot_h = static_cast<int>(std::lround(plot_w * (y_hi_m - y_lo_m) / (x_hi_m - x_lo_m)));
  const int left = 80, top = 70, gap_x = 110, gap_y = 95, bar_w = 120;
  const int cols = panels.size() > 1 ? 2 : 1;
  const int rows = static_cast<int>((panels.size() + 1) / 2);
  const int width = left + cols * plot_w + (cols - 1) * gap_x + bar_w + 20;
  const int height = top + rows * plot_h + (rows - 1) * gap_y + 70;
  cv::Mat img(height, width, CV_8UC3, kWhite);
  text_centred(img, title, (width - bar_w) / 2, 30, 0.6, 2);
  const double pad = 0.02;  // m around the area so edge points are not cut
  for (std::size_t k = 0; k < panels.size(); ++k) {
    const auto& p = panels[k];
    const int c = static_cast<int>(k % 2), r = static_cast<int>(k / 2);
    const int x0 = left + c * (plot_w + gap_x), y0 = top + r * (plot_h + gap_y);
    const Axis ax{x_lo_m - pad, x_hi_m + pad, x0, x0 + plot_w};
    const Axis ay{y_lo_m - pad, y_hi_m + pad, y0 + plot_h, y0};  // y0 up
    draw_frame(img, ax, ay, "x0 (m)", "y0 (m)", false);
    // Largest errors last, so they are not hidden under small ones.
    std::vector<std::size_t> order(p.error_m.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return p.error_m[a] < p.error_m[b]; });
    for (std::size_t i : order) {
      // Not anti-aliased: thousands of soft edges would make the PNG ten times larger.
      cv::circle(img, {ax.at(p.x_m[i]), ay.at(p.y_m[i])}, 3, colour_of(p.error_m[i] / vmax_m), cv::FILLED,
                 cv::LINE_8);
    }
    double mean = 0.0;
    for (double e : p.error_m) mean += e;
    if (!p.error_m.empty()) mean /= static_cast<double>(p.error_m.size());
    text_centred(img, p.title + "   (mean " + fmt(mean * 100.0, 2) + " cm)", x0 + plot_w / 2, y0 - 10, 0.5, 1);
  }
  // Colour bar over the full height of the panels.
  const int bx = width - bar_w + 10, by0 = top, by1 = top + rows * plot_h + (rows - 1) * gap_y;
  for (int y = by0; y <= by1; ++y) {
    const double t = 1.0 - static_cast<double>(y - by0) / (by1 - by0);
    cv::line(img, {bx, y}, {bx + 24, y}, colour_of(t), 1);
  }
  cv::rectangle(img, cv::Point(bx, by0), cv::Point(bx + 24, by1), kBlack, 1);
  const double vmax_cm = vmax_m * 100.0;
  const double step = nice_step(vmax_cm, 6);
  for (double v = 0.0; v <= vmax_cm + 1e-9; v += step) {
    const int y = by1 - static_cast<int>(std::lround(v / vmax_cm * (by1 - by0)));
    cv::line(img, {bx + 24, y}, {bx + 29, y}, kBlack, 1);
    text(img, fmt(v, decimals_for(step)), {bx + 33, y + 5}, 0.4);
  }
  text_vertical(img, "Euclidean error (cm)", bx + 70, (by0 + by1) / 2);
  return img;
}

cv::Mat draw_error_histograms(const std::vector<HistSeries>& series, const std::string& title) {
  static const char* names[4] = {"|error x0| (cm)", "|error y0| (cm)", "|error z0| (cm)", "Euclidean error (cm)"};
  const int plot_w = 420, plot_h = 240, left = 80, top = 90, gap_x = 110, gap_y = 95;
  const int width = left + 2 * plot_w + gap_x + 30;
  const int height = top + 2 * plot_h + gap_y + 70;
  cv::Mat img(height, width, CV_8UC3, kWhite);
  text_centred(img, title, width / 2, 30, 0.6, 2);
  // Legend.
  int lx = left;
  for (const auto& s : series) {
    cv::line(img, {lx, 55}, {lx + 26, 55}, s.colour, 3, cv::LINE_AA);
    text(img, s.name, {lx + 32, 60});
    lx += 50 + text_size(s.name).width;
  }
  for (int q = 0; q < 4; ++q) {
    // Common bins: up to the 99.5th percentile over every series, so one far
    // outlier does not squash the distribution into a single bin.
    std::vector<double> all;
    for (const auto& s : series) all.insert(all.end(), s.values[q].begin(), s.values[q].end());
    if (all.empty()) continue;
    std::sort(all.begin(), all.end());
    const double hi_cm = std::max(all[static_cast<std::size_t>(0.995 * static_cast<double>(all.size() - 1))] * 100.0, 1e-3);
    const int bins = 40;
    const double bw = hi_cm / bins;
    std::vector<std::vector<int>> counts;
    int peak = 1;
    for (const auto& s : series) {
      std::vector<int> c(bins, 0);
      for (double v : s.values[q]) c[std::min(bins - 1, static_cast<int>(v * 100.0 / bw))]++;
      peak = std::max(peak, *std::max_element(c.begin(), c.end()));
      counts.push_back(std::move(c));
    }
    const int x0 = left + (q % 2) * (plot_w + gap_x), y0 = top + (q / 2) * (plot_h + gap_y);
    const Axis ax{0.0, hi_cm, x0, x0 + plot_w};
    const Axis ay{0.0, peak * 1.08, y0 + plot_h, y0};
    draw_frame(img, ax, ay, names[q], "count", true);
    for (std::size_t k = 0; k < series.size(); ++k) {
      std::vector<cv::Point> pts;
      pts.emplace_back(ax.at(0.0), ay.at(0.0));
      for (int b = 0; b < bins; ++b) {
        pts.emplace_back(ax.at(b * bw), ay.at(counts[k][b]));
        pts.emplace_back(ax.at((b + 1) * bw), ay.at(counts[k][b]));
      }
      pts.emplace_back(ax.at(hi_cm), ay.at(0.0));
      cv::polylines(img, pts, false, series[k].colour, 2, cv::LINE_AA);
    }
    text(img, "last bin holds everything beyond " + fmt(hi_cm, 2) + " cm", {x0 + 8, y0 + 16}, 0.38, 1, kGrey);
  }
  return img;
}

void write_png(const std::string& path, const cv::Mat& image) {
  if (!cv::imwrite(path, image, {cv::IMWRITE_PNG_COMPRESSION, 9})) throw std::runtime_error(path + ": cannot write PNG");
}

}  // namespace tdh::calib
