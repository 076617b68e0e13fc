#pragma once
// The calibration / validation sample file: the fixed CSV schema that every
// tool of the project (and other people's tools) reads and writes.
//
//   header row, columns found by name (any order, extra columns ignored):
//     x0,y0,z0   LED position in the base frame {0}, m
//     theta1     torso angle at capture, rad
//     xl,yl      observed (distorted) pixel in the left image, px
//     xr,yr      observed (distorted) pixel in the right image, px
//   optional:
//     d2         radial joint at capture, m (empty when unknown); the refined
//                model estimates the arm sag from it (thesis 6.1.5)
//     theta3     gripper-arm joint at capture, rad (empty when unknown); with
//                d2 it places a sample in the surveyed arm-error polynomial
//                (thesis 6.2.2) and is required in a reference-point file
//
// The reader streams: one row at a time, so a 40,000-row sweep is fed to the
// iterative least squares (thesis 3.3.3) in O(1) memory. Every error is a
// ConfigError naming the file and the line.
#include "tdh/config/config_error.hpp"
#include "tdh/vision/arm_reference.hpp"
#include "tdh/vision/frames.hpp"

#include <array>
#include <cstddef>
#include <fstream>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace tdh::config {

struct SampleRow {
  vision::Vec3 p0 = vision::Vec3::Zero();  // {0}, m
  double theta1_rad = 0.0;
  vision::Vec2 left_px = vision::Vec2::Zero();
  vision::Vec2 right_px = vision::Vec2::Zero();
  double d2_m = std::numeric_limits<double>::quiet_NaN();  // NaN: unknown
  double theta3_rad = std::numeric_limits<double>::quiet_NaN();  // NaN: unknown
};

// The required columns, in the order the writer puts them.
inline constexpr std::array<const char*, 8> kSampleColumns{"x0", "y0", "z0", "theta1", "xl", "yl", "xr", "yr"};
// The optional column the writer always puts after them.
inline constexpr const char* kD2Column = "d2";
// Optional, read when present; writers that know it add it as an extra column.
inline constexpr const char* kTheta3Column = "theta3";

class SamplesCsvReader {
 public:
  // Opens the file and reads the header. Throws ConfigError for a missing or
  // empty file, a header without one of the required columns, or a column
  // named twice.
  explicit SamplesCsvReader(std::string file);

  // The next data row, or nullopt at the end of the file. Throws ConfigError
  // ("line N: ...") for a wrong field count, a truncated last line, text, NaN
  // or infinity in a number column. Blank lines are skipped.
  std::optional<SampleRow> next();

  const std::string& file() const { return file_; }
  long line() const { return line_; }        // line number of the last row returned (1 = header)
  long rows() const { return rows_; }        // data rows returned so far

 private:
  std::string file_;
  std::ifstream in_;
  std::size_t field_count_ = 0;
  std::array<std::size_t, kSampleColumns.size()> index_{};
  std::optional<std::size_t> d2_index_;
  std::optional<std::size_t> theta3_index_;
  long line_ = 0;
  long rows_ = 0;
};

// Streams every row of `file` into `fn`; returns the number of rows. A file
// with a header but no data rows is an error (nothing to calibrate with).
long for_each_sample(const std::string& file, const std::function<void(const SampleRow&)>& fn);
// Reads the whole file (for tools that need the points twice, e.g. refinement).
std::vector<SampleRow> read_samples(const std::string& file);

// Writing: the required columns first, then d2 (empty when NaN), then `extra` named columns (empty when NaN) (ignored by
// the reader; synth uses them to carry the truth for reports). Doubles are
// written with 17 significant digits so a file round-trips bit-exactly.
std::string samples_csv_header(const std::vector<std::string>& extra = {});
void append_sample_row(std::string& out, const SampleRow& row, const std::vector<double>& extra = {});

// The surveyed reference points of a CSV (the samples schema plus d2 and
// theta3; x0,y0,z0 as surveyed; thesis 6.2.2). Each point's LED is the
// tool's LED nearest to its surveyed height; a row farther than 5 cm from
// every LED height, or without d2 or theta3, is refused naming the line.
std::vector<vision::ReferencePoint> read_reference_points(const std::string& file,
                                                          const std::vector<double>& led_heights_m);

}  // namespace tdh::config
