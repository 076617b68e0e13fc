#include "tdh/service/model_store.hpp"

#include "tdh/config/atomic_file.hpp"
#include "tdh/config/model_file.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

namespace tdh::service {
namespace {

namespace fs = std::filesystem;

struct ModelStoreTest : ::testing::Test {
  fs::path dir = fs::temp_directory_path() / ("tdh-model-store-" + std::to_string(::getpid()));
  void SetUp() override {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  void TearDown() override { fs::remove_all(dir); }
  ModelStore store() const { return ModelStore((dir / "sub" / "model.yaml").string(), (dir / "sub" / "model.yaml.bak").string()); }
  static vision::StereoModel model(double fx) {
    vision::StereoModel m;
    m.method = vision::ModelMethod::refined;
    m.left.fx = fx;
    m.right.fx = fx + 1.0;
    m.right.t = vision::Vec3(-0.53, 0, 0);
    m.figures.mae_ed_m = 0.004;
    return m;
  }
};

TEST_F(ModelStoreTest, NoFileMeansNotCalibratedWithoutAnError) {
  const LoadedModel l = store().load();
  EXPECT_EQ(l.source, ModelSource::none);
  EXPECT_FALSE(l.model);
  EXPECT_TRUE(l.error.empty());
}

TEST_F(ModelStoreTest, InstallKeepsThePreviousModelAsBackup) {
  const ModelStore s = store();
  ASSERT_EQ(s.install(model(800.0)), "");
  EXPECT_FALSE(fs::exists(s.backup_path()));  // nothing to back up the first time
  ASSERT_EQ(s.install(model(900.0)), "");
  EXPECT_DOUBLE_EQ(s.load().model->left.fx, 900.0);
  EXPECT_DOUBLE_EQ(config::load_model(s.backup_path()).left.fx, 800.0);
}

TEST_F(ModelStoreTest, FallsBackToTheBackupWhenTheActiveFileIsDamaged) {
  const ModelStore s = store();
  ASSERT_EQ(s.install(model(800.0)), "");
  ASSERT_EQ(s.install(model(900.0)), "");
  config::write_file_atomic(s.path(), "format: 1\nmethod: refined\nrefined: {left: {fx: oops}}\n");
  const LoadedModel l = s.load();
  EXPECT_EQ(l.source, ModelSource::backup);
  ASSERT_TRUE(l.model);
  EXPECT_DOUBLE_EQ(l.model->left.fx, 800.0);
  EXPECT_NE(l.error.find("model.yaml"), std::string::npos);
  // A damaged active model is not worth backing up over the good backup.
  ASSERT_EQ(s.install(model(950.0)), "");
  EXPECT_DOUBLE_EQ(config::load_model(s.backup_path()).left.fx, 800.0);
}

TEST_F(ModelStoreTest, AFailedInstallLeavesTheActiveModel) {
  const ModelStore s = store();
  ASSERT_EQ(s.install(model(800.0)), "");
  fs::permissions(dir / "sub", fs::perms::owner_read | fs::perms::owner_exec);
  const std::string err = s.install(model(900.0));
  fs::permissions(dir / "sub", fs::perms::owner_all);
  if (::geteuid() == 0) GTEST_SKIP() << "root ignores directory permissions";
  EXPECT_FALSE(err.empty());
  EXPECT_DOUBLE_EQ(s.load().model->left.fx, 800.0);
}

}  // namespace
}  // namespace tdh::service
