#pragma once
// The accuracy report's figures, drawn with OpenCV (thesis Figures 5-9 to
// 5-18): error colour maps over a validation area and error histograms.
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace tdh::calib {

// One method's errors over an area: positions (x0, y0) in m, errors in m.
struct MapPanel {
  std::string title;
  std::vector<double> x_m, y_m, error_m;
};

// Panels side by side in a grid, one shared colour scale from 0 to vmax_m
// (with a colour bar labelled in cm), axes x0 / y0 in m over the rectangle.
cv::Mat draw_error_maps(const std::vector<MapPanel>& panels, const std::string& title, double x_lo_m, double x_hi_m,
                        double y_lo_m, double y_hi_m, double vmax_m);

struct HistSeries {
  std::string name;
  cv::Scalar colour;                 // BGR
  std::vector<double> values[4];     // |e_x|, |e_y|, |e_z|, ED in m
};

// Four panels (|e_x0|, |e_y0|, |e_z0|, Euclidean distance), each overlaying
// the step histograms of every series, in cm.
cv::Mat draw_error_histograms(const std::vector<HistSeries>& series, const std::string& title);

// Writes a PNG; throws std::runtime_error naming the path on failure.
void write_png(const std::string& path, const cv::Mat& image);

}  // namespace tdh::calib
