#include "tdh/service/model_store.hpp"

#include "tdh/config/atomic_file.hpp"
#include "tdh/config/model_file.hpp"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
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

TEST_F(ModelStoreTest, TheCameraPairIsRecordedAndAConfirmKeepsTheOtherNotes) {
  const ModelStore s = store();
  ASSERT_EQ(s.install(model(800.0), {"CAM-L", "CAM-R"}), "");
  LoadedModel l = s.load();
  EXPECT_EQ(l.cameras.left, "CAM-L");
  EXPECT_EQ(l.cameras.right, "CAM-R");
  // A file with notes from tdh-calib (the proposed candidate and why).
  config::ModelNotes notes;
  notes.choice = "refined";
  notes.choice_reason = "held-out evidence";
  notes.cameras = {"CAM-L", "CAM-R"};
  config::save_model(s.path(), model(850.0), notes);
  // CONFIRM_CAMERAS: the same model for the new pair, the notes kept.
  ASSERT_EQ(s.install(model(850.0), {"CAM-L", "NEW-R"}, true), "");
  l = s.load();
  EXPECT_EQ(l.cameras.right, "NEW-R");
  EXPECT_DOUBLE_EQ(l.model->left.fx, 850.0);
  const config::ModelNotes kept = config::load_model_notes(s.path());
  EXPECT_EQ(kept.choice, "refined");
  EXPECT_EQ(kept.choice_reason, "held-out evidence");
  // The backup is the file before, with the old pair.
  EXPECT_EQ(config::load_model_notes(s.backup_path()).cameras.right, "CAM-R");
  // A new calibration records only its own pair.
  ASSERT_EQ(s.install(model(900.0), {"A", "B"}), "");
  EXPECT_EQ(config::load_model_notes(s.path()).choice, "");
  EXPECT_EQ(s.load().cameras.left, "A");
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

// An affine model (tdh-calib's weak-perspective comparison, thesis 6.1.6)
// has no camera centres for the pipe locator: refused at the model path as a
// damaged file is, with the backup taken instead and the reason given.
TEST_F(ModelStoreTest, AnAffineModelIsRefusedAndTheBackupServes) {
  const ModelStore s = store();
  ASSERT_EQ(s.install(model(800.0)), "");
  vision::StereoModel affine;
  affine.method = vision::ModelMethod::affine;
  affine.H_left << 400, 0, 10, 320, 0, 400, 5, 240, 0, 0, 0, 1;
  affine.H_right << 400, 0, -10, 300, 0, 400, 5, 240, 0, 0, 0, 1;
  config::save_model(s.path() + ".affine", affine);
  fs::rename(s.path(), s.backup_path());
  fs::rename(s.path() + ".affine", s.path());
  const LoadedModel l = s.load();
  EXPECT_EQ(l.source, ModelSource::backup);
  ASSERT_TRUE(l.model);
  EXPECT_DOUBLE_EQ(l.model->left.fx, 800.0);
  EXPECT_NE(l.error.find("model.yaml: method: an affine (weak-perspective) model is for comparison"), std::string::npos)
      << l.error;
  // Nor is it kept as the backup of the next install.
  ASSERT_EQ(s.install(model(950.0)), "");
  EXPECT_DOUBLE_EQ(config::load_model(s.backup_path()).left.fx, 800.0);
}

int temporaries(const fs::path& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.path().filename().string().find(".tmp") != std::string::npos;
  return n;
}

// Root ignores directory permissions, so the failures are made another way:
// the backup's name taken by a directory (rename refuses it), and the disk
// "full" half-way through the new model (RLIMIT_FSIZE binds root too).
TEST_F(ModelStoreTest, AFailedBackupLeavesTheActiveModel) {
  const ModelStore s = store();
  ASSERT_EQ(s.install(model(800.0)), "");
  fs::create_directories(fs::path(s.backup_path()) / "occupied");
  const std::string err = s.install(model(900.0));
  EXPECT_NE(err.find("model.yaml.bak"), std::string::npos) << err;
  EXPECT_DOUBLE_EQ(config::load_model(s.path()).left.fx, 800.0);
  EXPECT_EQ(temporaries(dir / "sub"), 0);
}

TEST_F(ModelStoreTest, AWriteFailureHalfWayLeavesTheActiveModelAndItsBackup) {
  const ModelStore s = store();
  const vision::StereoModel old_model = model(800.0);
  vision::StereoModel new_model = model(900.123456789);
  new_model.right.fx = 901.987654321;
  const std::size_t old_size = config::format_model(old_model).size();
  const std::size_t new_size = config::format_model(new_model).size();
  ASSERT_GT(new_size, old_size + 8);
  ASSERT_EQ(s.install(old_model), "");
  // Files may grow to just over the old model's size: the backup copy fits,
  // the new model's write fails with EFBIG part-way through.
  ::rlimit saved{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  const auto previous_handler = std::signal(SIGXFSZ, SIG_IGN);
  ::rlimit limited = saved;
  limited.rlim_cur = static_cast<rlim_t>(old_size + 4);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &limited), 0);
  const std::string err = s.install(new_model);
  ::setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, previous_handler);
  EXPECT_NE(err.find("write failed"), std::string::npos) << err;
  EXPECT_DOUBLE_EQ(config::load_model(s.path()).left.fx, 800.0);
  EXPECT_DOUBLE_EQ(config::load_model(s.backup_path()).left.fx, 800.0);
  EXPECT_EQ(temporaries(dir / "sub"), 0);
}

TEST_F(ModelStoreTest, StaleTemporariesOfAKilledInstallAreRemovedAtLoad) {
  const ModelStore s = store();
  ASSERT_EQ(s.install(model(800.0)), "");
  const fs::path sub = dir / "sub";
  for (const char* name : {".model.yaml.tmpAb12Cd", ".model.yaml.bak.tmpXy34Zw"}) config::write_file_atomic((sub / name).string(), "half a mod");
  // Not ours: another file's temporary, a name of the wrong length, a directory.
  for (const char* name : {".other.yaml.tmpAb12Cd", ".model.yaml.tmpAb12Cd7", "notes.txt"}) config::write_file_atomic((sub / name).string(), "x");
  fs::create_directories(sub / ".model.yaml.tmpDir123");
  const LoadedModel l = s.load();
  ASSERT_TRUE(l.model);
  EXPECT_DOUBLE_EQ(l.model->left.fx, 800.0);
  EXPECT_FALSE(fs::exists(sub / ".model.yaml.tmpAb12Cd"));
  EXPECT_FALSE(fs::exists(sub / ".model.yaml.bak.tmpXy34Zw"));
  for (const char* name : {".other.yaml.tmpAb12Cd", ".model.yaml.tmpAb12Cd7", "notes.txt", ".model.yaml.tmpDir123"}) {
    EXPECT_TRUE(fs::exists(sub / name)) << name;
  }
  EXPECT_EQ(s.remove_stale_temporaries(), 0);
}

}  // namespace
}  // namespace tdh::service
