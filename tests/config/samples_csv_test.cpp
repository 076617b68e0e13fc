#include "tdh/config/samples_csv.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <unistd.h>

namespace tdh::config {
namespace {

namespace fs = std::filesystem;

class SamplesCsv : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("tdh_csv_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }
  // The message of the ConfigError that reading `text` throws.
  std::string error_of(const std::string& text) {
    const std::string path = write("bad.csv", text);
    try {
      read_samples(path);
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.file(), path);
      return e.what();
    }
    ADD_FAILURE() << "no error for:\n" << text;
    return {};
  }
  fs::path dir_;
};

TEST_F(SamplesCsv, RoundTripsEveryDoubleBitExactly) {
  std::vector<SampleRow> rows(3);
  rows[0] = {{0.1, 1.7000000000000002, 0.085}, -0.48520000000000002, {12.345678901234567, 470.5}, {1e-300, -0.0}};
  rows[1] = {{-0.45, 2.0, 0.385}, 0.09774, {639.5, 0.0}, {3.0 / 7.0, 2.0 / 3.0}};
  rows[2] = {{1.0 / 3.0, 1e10, -1e-10}, 0.0, {1.0, 2.0}, {3.0, 4.0}};
  std::string text = samples_csv_header({"truth_x0"});
  for (const auto& r : rows) append_sample_row(text, r, {42.0});
  const auto back = read_samples(write("rt.csv", text));
  ASSERT_EQ(back.size(), rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(back[i].p0, rows[i].p0);
    EXPECT_EQ(back[i].theta1_rad, rows[i].theta1_rad);
    EXPECT_EQ(back[i].left_px, rows[i].left_px);
    EXPECT_EQ(back[i].right_px, rows[i].right_px);
  }
}

TEST_F(SamplesCsv, TheOptionalD2ColumnRoundTripsAndMayBeEmpty) {
  std::string text = samples_csv_header();
  EXPECT_EQ(text, "x0,y0,z0,theta1,xl,yl,xr,yr,d2\n");
  SampleRow known{{0.1, 1.7, 0.085}, 0.0, {1, 2}, {3, 4}, 0.87654321012345678};
  SampleRow unknown{{0.2, 1.8, 0.085}, 0.0, {1, 2}, {3, 4}};
  append_sample_row(text, known);
  append_sample_row(text, unknown);
  const auto back = read_samples(write("d2.csv", text));
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].d2_m, known.d2_m);
  EXPECT_TRUE(std::isnan(back[1].d2_m));
  EXPECT_TRUE(std::isnan(back[0].theta3_rad));  // no theta3 column
  // Files without the column (older tools, other people's) still read.
  const auto old = read_samples(write("old.csv", "x0,y0,z0,theta1,xl,yl,xr,yr\n0,1.5,0,0,1,2,3,4\n"));
  ASSERT_EQ(old.size(), 1u);
  EXPECT_TRUE(std::isnan(old[0].d2_m));
  EXPECT_NE(error_of("x0,y0,z0,theta1,xl,yl,xr,yr,d2\n0,1.5,0,0,1,2,3,4,far\n")
                .find("line 2: column 'd2': expected a number, got 'far'"),
            std::string::npos);
  EXPECT_NE(error_of("x0,y0,z0,theta1,xl,yl,xr,yr,d2\n0,1.5,0,0,1,2,3,4,nan\n").find("column 'd2'"),
            std::string::npos);
}

// theta3 (the surveyed reference points need it) is read when a writer adds
// it as an extra column, as the service's calibration CSVs do.
TEST_F(SamplesCsv, TheThetaThreeColumnIsReadWhenPresent) {
  std::string text = samples_csv_header({"theta3"});
  append_sample_row(text, {{0.1, 1.7, 0.085}, 0.0, {1, 2}, {3, 4}, 0.9}, {-1.2345678901234567});
  const auto back = read_samples(write("t3.csv", text));
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].theta3_rad, -1.2345678901234567);
  EXPECT_NE(error_of("x0,y0,z0,theta1,xl,yl,xr,yr,d2,theta3\n0,1.5,0,0,1,2,3,4,0.5,-pi/2\n")
                .find("line 2: column 'theta3': expected a number, got '-pi/2'"),
            std::string::npos);
}

TEST_F(SamplesCsv, FindsColumnsByNameAndIgnoresExtraColumns) {
  const std::string text =
      "frame,yr,xr,yl,xl,theta1,z0,y0,x0,comment\r\n"
      "7, 8.5,7.5,6.5,5.5,0.25,0.085,1.75,-0.2,hello\r\n"
      "\n"
      "8,1,2,3,4,0,0,1.5,0.3,x\n";
  SamplesCsvReader reader(write("order.csv", text));
  auto r = reader.next();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->p0, vision::Vec3(-0.2, 1.75, 0.085));
  EXPECT_EQ(r->theta1_rad, 0.25);
  EXPECT_EQ(r->left_px, vision::Vec2(5.5, 6.5));
  EXPECT_EQ(r->right_px, vision::Vec2(7.5, 8.5));
  EXPECT_EQ(reader.line(), 2);
  r = reader.next();
  ASSERT_TRUE(r);
  EXPECT_EQ(reader.line(), 4);  // the blank line is skipped but counted
  EXPECT_EQ(r->right_px, vision::Vec2(2.0, 1.0));
  EXPECT_FALSE(reader.next());
  EXPECT_EQ(reader.rows(), 2);
}

TEST_F(SamplesCsv, StreamsRowsOneAtATime) {
  std::string text = samples_csv_header();
  for (int i = 0; i < 1000; ++i) append_sample_row(text, {{i * 1e-3, 1.5, 0.1}, 0.0, {1, 2}, {3, 4}});
  double sum = 0.0;
  const long n = for_each_sample(write("many.csv", text), [&](const SampleRow& r) { sum += r.p0.x(); });
  EXPECT_EQ(n, 1000);
  EXPECT_NEAR(sum, 499.5, 1e-9);
}

TEST_F(SamplesCsv, EmptyFileIsAnError) {
  EXPECT_NE(error_of("").find("empty file"), std::string::npos);
  EXPECT_NE(error_of("\n\n").find("empty file"), std::string::npos);
}

TEST_F(SamplesCsv, HeaderWithoutRowsIsAnError) {
  EXPECT_NE(error_of("x0,y0,z0,theta1,xl,yl,xr,yr\n").find("no data rows"), std::string::npos);
}

TEST_F(SamplesCsv, MissingColumnIsNamed) {
  const std::string msg = error_of("x0,y0,z0,theta1,xl,yl,xr\n1,2,3,4,5,6,7\n");
  EXPECT_NE(msg.find("line 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing column 'yr'"), std::string::npos) << msg;
}

TEST_F(SamplesCsv, DuplicateColumnIsAnError) {
  EXPECT_NE(error_of("x0,y0,z0,theta1,xl,yl,xr,yr,x0\n").find("'x0' appears twice"), std::string::npos);
}

TEST_F(SamplesCsv, NanInANumberColumnNamesLineAndColumn) {
  const std::string msg = error_of("x0,y0,z0,theta1,xl,yl,xr,yr\n1,2,3,4,5,6,7,8\n1,2,3,4,nan,6,7,8\n");
  EXPECT_NE(msg.find("line 3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'xl'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("finite"), std::string::npos) << msg;
}

TEST_F(SamplesCsv, TextInANumberColumnIsAnError) {
  const std::string msg = error_of("x0,y0,z0,theta1,xl,yl,xr,yr\n1,2,3,4,5,6,7,8\n1,2,abc,4,5,6,7,8\n");
  EXPECT_NE(msg.find("line 3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("column 'z0': expected a number, got 'abc'"), std::string::npos) << msg;
  EXPECT_NE(error_of("x0,y0,z0,theta1,xl,yl,xr,yr\n1,2,3,4,5,6,7,8px\n").find("got '8px'"), std::string::npos);
  EXPECT_NE(error_of("x0,y0,z0,theta1,xl,yl,xr,yr\n1,2,3,4,5,,7,8\n").find("empty field in column 'yl'"),
            std::string::npos);
  EXPECT_NE(error_of("x0,y0,z0,theta1,xl,yl,xr,yr\n1,2,3,4,5,inf,7,8\n").find("finite"), std::string::npos);
}

TEST_F(SamplesCsv, WrongFieldCountIsAnError) {
  const std::string msg = error_of("x0,y0,z0,theta1,xl,yl,xr,yr\n1,2,3,4,5,6,7,8,9\n");
  EXPECT_NE(msg.find("line 2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("expected 8 fields like the header, got 9"), std::string::npos) << msg;
}

TEST_F(SamplesCsv, TruncatedLastLineIsAnError) {
  const std::string msg = error_of("x0,y0,z0,theta1,xl,yl,xr,yr\n1,2,3,4,5,6,7,8\n1,2,3,4,5");
  EXPECT_NE(msg.find("line 3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
}

TEST_F(SamplesCsv, MissingFileIsAnError) {
  EXPECT_THROW(read_samples((dir_ / "nope.csv").string()), ConfigError);
}

}  // namespace
}  // namespace tdh::config
