#include "tdh/config/samples_csv.hpp"

#include <charconv>
#include <limits>
#include <sstream>
#include <cmath>
#include <cstdio>
#include <string_view>

namespace tdh::config {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      out.push_back(trim(line.substr(start)));
      return out;
    }
    out.push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

std::string line_ref(long line) { return "line " + std::to_string(line); }

std::string required_list() {
  std::string s;
  for (const char* c : kSampleColumns) s += (s.empty() ? "" : ",") + std::string(c);
  return s;
}

// Reads one line; `ended` tells whether it was terminated by '\n' (a last
// line without one may be a file cut short by a crash or a full disk).
bool read_line(std::ifstream& in, std::string& line, bool& ended) {
  if (!std::getline(in, line)) return false;
  ended = !in.eof();
  return true;
}

}  // namespace

SamplesCsvReader::SamplesCsvReader(std::string file) : file_(std::move(file)), in_(file_, std::ios::binary) {
  if (!in_) throw ConfigError(file_, "", "cannot open file");
  std::string header;
  bool ended = false;
  // Skip leading blank lines; the first non-blank one is the header.
  for (;;) {
    if (!read_line(in_, header, ended)) {
      throw ConfigError(file_, "", "empty file: expected a header row with the columns " + required_list());
    }
    ++line_;
    if (!trim(header).empty()) break;
  }
  if (line_ == 1 && header.size() >= 3 && header.compare(0, 3, "\xEF\xBB\xBF") == 0) header.erase(0, 3);  // UTF-8 BOM
  const auto names = split(header);
  field_count_ = names.size();
  for (std::size_t c = 0; c < kSampleColumns.size(); ++c) {
    std::optional<std::size_t> found;
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i] != kSampleColumns[c]) continue;
      if (found) {
        throw ConfigError(file_, line_ref(line_), "column '" + std::string(kSampleColumns[c]) + "' appears twice");
      }
      found = i;
    }
    if (!found) {
      throw ConfigError(file_, line_ref(line_),
                        "missing column '" + std::string(kSampleColumns[c]) + "' (the header needs " +
                            required_list() + ")");
    }
    index_[c] = *found;
  }
  for (auto [name, index] : {std::pair{kD2Column, &d2_index_}, std::pair{kTheta3Column, &theta3_index_}}) {
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i] != name) continue;
      if (*index) throw ConfigError(file_, line_ref(line_), "column '" + std::string(name) + "' appears twice");
      *index = i;
    }
  }
}

std::optional<SampleRow> SamplesCsvReader::next() {
  std::string text;
  bool ended = false;
  for (;;) {
    if (!read_line(in_, text, ended)) return std::nullopt;
    ++line_;
    if (!trim(text).empty()) break;
  }
  const auto fields = split(text);
  if (fields.size() != field_count_) {
    if (!ended) {
      throw ConfigError(file_, line_ref(line_),
                        "truncated row: the file ends in the middle of a line (" + std::to_string(fields.size()) +
                            " of " + std::to_string(field_count_) + " fields)");
    }
    throw ConfigError(file_, line_ref(line_),
                      "expected " + std::to_string(field_count_) + " fields like the header, got " +
                          std::to_string(fields.size()));
  }
  auto number = [&](std::string_view f, const char* column) {
    if (f.empty()) throw ConfigError(file_, line_ref(line_), "empty field in column '" + std::string(column) + "'");
    double x = 0.0;
    const auto [ptr, ec] = std::from_chars(f.data(), f.data() + f.size(), x);
    if (ec != std::errc() || ptr != f.data() + f.size()) {
      throw ConfigError(file_, line_ref(line_),
                        "column '" + std::string(column) + "': expected a number, got '" + std::string(f) + "'");
    }
    if (!std::isfinite(x)) {
      throw ConfigError(file_, line_ref(line_),
                        "column '" + std::string(column) + "': expected a finite number, got '" + std::string(f) +
                            "'");
    }
    return x;
  };
  std::array<double, kSampleColumns.size()> v{};
  for (std::size_t c = 0; c < kSampleColumns.size(); ++c) v[c] = number(fields[index_[c]], kSampleColumns[c]);
  SampleRow row;
  // d2 may be empty: a row whose radial joint is unknown (a validation target).
  if (d2_index_ && !fields[*d2_index_].empty()) row.d2_m = number(fields[*d2_index_], kD2Column);
  if (theta3_index_ && !fields[*theta3_index_].empty()) row.theta3_rad = number(fields[*theta3_index_], kTheta3Column);
  ++rows_;
  row.p0 = {v[0], v[1], v[2]};
  row.theta1_rad = v[3];
  row.left_px = {v[4], v[5]};
  row.right_px = {v[6], v[7]};
  return row;
}

long for_each_sample(const std::string& file, const std::function<void(const SampleRow&)>& fn) {
  SamplesCsvReader reader(file);
  while (auto row = reader.next()) fn(*row);
  if (reader.rows() == 0) throw ConfigError(file, "", "no data rows after the header");
  return reader.rows();
}

std::vector<SampleRow> read_samples(const std::string& file) {
  std::vector<SampleRow> out;
  for_each_sample(file, [&](const SampleRow& r) { out.push_back(r); });
  return out;
}

std::string samples_csv_header(const std::vector<std::string>& extra) {
  std::string out = required_list() + "," + kD2Column;
  for (const auto& e : extra) out += "," + e;
  return out + "\n";
}

namespace {
void append_double(std::string& out, double v) {
  char buf[32];
  const int n = std::snprintf(buf, sizeof buf, "%.17g", v);
  out.append(buf, static_cast<std::size_t>(n));
}
}  // namespace

void append_sample_row(std::string& out, const SampleRow& row, const std::vector<double>& extra) {
  const std::array<double, 8> v{row.p0.x(),      row.p0.y(),      row.p0.z(),       row.theta1_rad,
                                row.left_px.x(), row.left_px.y(), row.right_px.x(), row.right_px.y()};
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i) out += ',';
    append_double(out, v[i]);
  }
  out += ',';
  if (std::isfinite(row.d2_m)) append_double(out, row.d2_m);
  for (double e : extra) {
    out += ',';
    if (!std::isnan(e)) append_double(out, e);  // unknown: an empty field, like d2
  }
  out += '\n';
}

std::vector<vision::ReferencePoint> read_reference_points(const std::string& file,
                                                          const std::vector<double>& led_heights_m) {
  std::vector<vision::ReferencePoint> out;
  SamplesCsvReader reader(file);
  while (auto row = reader.next()) {
    const std::string where = "line " + std::to_string(reader.line());
    if (!std::isfinite(row->d2_m) || !std::isfinite(row->theta3_rad)) {
      throw ConfigError(file, where, "a reference point needs the joints: d2 and theta3 columns with values");
    }
    double best = std::numeric_limits<double>::infinity(), h = 0.0;
    for (double x : led_heights_m) {
      if (std::abs(row->p0.z() - x) < best) {
        best = std::abs(row->p0.z() - x);
        h = x;
      }
    }
    if (!(best < 0.05)) {
      std::ostringstream os;
      os << "surveyed z0 = " << row->p0.z() << " m is not within 5 cm of any LED height of the tool";
      throw ConfigError(file, where, os.str());
    }
    vision::ReferencePoint p;
    p.surveyed_p0 = row->p0;
    p.joints = {row->theta1_rad, row->d2_m, row->theta3_rad};
    p.led_height_m = h;
    p.left_px = row->left_px;
    p.right_px = row->right_px;
    p.line = reader.line();
    out.push_back(p);
  }
  if (out.empty()) throw ConfigError(file, "", "no data rows after the header");
  return out;
}

}  // namespace tdh::config
