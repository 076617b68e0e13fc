#include "tdh/config/atomic_file.hpp"
#include "tdh/config/yaml_reader.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <utility>

namespace tdh::config {
namespace {

namespace fs = std::filesystem;

TEST(AtomicFile, ReplacesContentAndLeavesNoTemporaryFile) {
  fs::path dir = fs::temp_directory_path() / "tdh_atomic_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string path = (dir / "model.yaml").string();
  write_file_atomic(path, "format: 1\n");
  write_file_atomic(path, "format: 2\n");
  EXPECT_EQ(read_file(path), "format: 2\n");
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1);
  fs::remove_all(dir);
}

TEST(AtomicFile, FailureNamesThePathAndLeavesTargetAlone) {
  EXPECT_THROW(
      {
        try {
          write_file_atomic("/nonexistent-dir/x.yaml", "a");
        } catch (const std::runtime_error& e) {
          EXPECT_NE(std::string(e.what()).find("/nonexistent-dir"), std::string::npos);
          throw;
        }
      },
      std::runtime_error);
}

TEST(YamlReader, ErrorsNameFileAndKeyPath) {
  auto r = YamlReader::load_string("robot:\n  a3_m: abc\n  d2: 7\n", "robot.yaml");
  try {
    r.child("robot").get<double>("a3_m");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "robot.yaml: robot.a3_m: expected a number, got 'abc'");
  }
  try {
    r.child("robot").get<double>("d2", {.min = 0, .max = 2});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.where(), "robot.d2");
  }
  EXPECT_THROW(r.child("robot").get<double>("missing"), ConfigError);
  EXPECT_THROW(r.child("robot").reject_unknown_keys({"a3_m"}), ConfigError);
}

// Found by the model_file fuzz target: a mapping as a key ("? samples: 4500"
// under figures:) escaped reject_unknown_keys as yaml-cpp's conversion
// error, past every catch of ConfigError.
TEST(YamlReader, AKeyThatIsAMappingOrASequenceIsAConfigErrorWithItsLine) {
  const std::pair<const char*, const char*> cases[] = {
      {"figures:\n  inliers: 4\n  ? samples: 4500\n  : 1\n", "model.yaml: figures: line 3: a key must be a name, not a mapping"},
      {"figures:\n  inliers: 4\n  ? [a, b]\n  : 1\n", "model.yaml: figures: line 3: a key must be a name, not a sequence"}};
  for (const auto& [text, message] : cases) {
    auto r = YamlReader::load_string(text, "model.yaml");
    try {
      r.child("figures").reject_unknown_keys({"inliers", "samples"});
      FAIL() << text;
    } catch (const ConfigError& e) {
      EXPECT_STREQ(e.what(), message);
    }
  }
}

TEST(YamlReader, SyntaxErrorNamesTheLine) {
  try {
    YamlReader::load_string("a: 1\nb: [1, 2\n", "x.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("x.yaml: line"), std::string::npos) << e.what();
  }
}

TEST(YamlReader, AListOfNumbersNamesTheElementThatIsWrong) {
  auto r = YamlReader::load_string("rig:\n  origin_m: [0.5, -1, 2e-3]\n  axis: [1, x, 0]\n  up: [0, .inf, 1]\n  few: [1, 2]\n",
                                   "world.yaml");
  EXPECT_EQ(r.child("rig").get_doubles("origin_m", 3), (std::vector<double>{0.5, -1.0, 2e-3}));
  const std::pair<const char*, const char*> cases[] = {
      {"axis", "world.yaml: rig.axis[1]: expected a number, got 'x'"},
      {"up", "world.yaml: rig.up[1]: expected a finite number"},
      {"few", "world.yaml: rig.few: expected a list of 3 numbers"}};
  for (const auto& [key, message] : cases) {
    try {
      r.child("rig").get_doubles(key, 3);
      FAIL() << key;
    } catch (const ConfigError& e) {
      EXPECT_STREQ(e.what(), message);
    }
  }
}

}  // namespace
}  // namespace tdh::config
