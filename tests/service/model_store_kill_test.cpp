// kill -9 of the service during a model install leaves a loadable model
// (issue 7). A forked child installs models back to back through the real
// ModelStore (backup rotation, then the new model) on the real file system;
// the parent SIGKILLs it after a random delay, from a microsecond to a few
// install durations, so the kills land inside the writes, fsyncs and
// renames of either step. After every kill the parent checks the files the
// way the next start of the service would find them.
#include "tdh/service/model_store.hpp"

#include "tdh/config/model_file.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <random>
#include <thread>

namespace tdh::service {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Models told apart by one number: left.fx = 1000 + serial.
vision::StereoModel model(int serial) {
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.left.fx = 1000.0 + serial;
  m.right.fx = 1000.5 + serial;
  m.right.t = vision::Vec3(-0.53, 0, 0);
  m.figures.mae_ed_m = 0.004;
  return m;
}

// Throws (failing the test with the file's own message) unless the file is a
// complete model of this series.
int serial_of(const std::string& path) {
  const vision::StereoModel m = config::load_model(path);
  const double s = m.left.fx - 1000.0;
  EXPECT_EQ(m.right.fx - m.left.fx, 0.5) << path << " mixes two models";
  EXPECT_EQ(s, std::round(s)) << path;
  return static_cast<int>(std::lround(s));
}

int temporaries(const fs::path& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.path().filename().string().find(".tmp") != std::string::npos;
  return n;
}

// The child: says it is running (-1), then installs first_serial,
// first_serial + 1, ... until killed, reporting each completed install's
// serial on the pipe.
[[noreturn]] void install_forever(const ModelStore& store, int first_serial, int report_fd) {
  const int ready = -1;
  if (::write(report_fd, &ready, sizeof ready) != static_cast<ssize_t>(sizeof ready)) ::_exit(4);
  const auto give_up = Clock::now() + std::chrono::seconds(10);  // the parent died: do not linger
  for (int serial = first_serial; Clock::now() < give_up; ++serial) {
    if (!store.install(model(serial)).empty()) ::_exit(3);
    if (::write(report_fd, &serial, sizeof serial) != static_cast<ssize_t>(sizeof serial)) ::_exit(4);
  }
  ::_exit(5);
}

void wait_for(std::chrono::nanoseconds d) {
  // Sleeping has a granularity of tens of microseconds; spin below that.
  if (d < std::chrono::microseconds(200)) {
    const auto until = Clock::now() + d;
    while (Clock::now() < until) {
    }
  } else {
    std::this_thread::sleep_for(d);
  }
}

TEST(ModelStoreKillTest, SigkillAtRandomMomentsOfInstallsLeavesTheOldOrTheNewModel) {
  const fs::path dir = fs::temp_directory_path() / ("tdh-model-store-kill-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const ModelStore store((dir / "model.yaml").string(), (dir / "model.yaml.bak").string());
  ASSERT_EQ(store.install(model(0)), "");
  ASSERT_EQ(store.install(model(1)), "");
  int active = 1;
  int backup = 0;

  // One install's duration in a forked child sets the range of delays: a
  // child pays copy-on-write faults the parent does not (many more under
  // AddressSanitizer, whose shadow memory is copied too).
  Clock::duration install_time{};
  {
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::close(fds[0]);
      install_forever(store, 2, fds[1]);
    }
    ::close(fds[1]);
    int msg = 0;
    ASSERT_EQ(::read(fds[0], &msg, sizeof msg), static_cast<ssize_t>(sizeof msg));
    const auto t0 = Clock::now();
    ASSERT_EQ(::read(fds[0], &msg, sizeof msg), static_cast<ssize_t>(sizeof msg));
    install_time = Clock::now() - t0;
    ASSERT_EQ(msg, 2);
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
    ::close(fds[0]);
    const LoadedModel l = store.load();
    ASSERT_TRUE(l.model);
    active = serial_of(store.path());
    backup = serial_of(store.backup_path());
  }
  const double max_delay_s = std::max(2.0 * std::chrono::duration<double>(install_time).count(), 1e-4);

  // Half the delays log-uniform (as many in the first microseconds of an
  // install as in its last milliseconds), half uniform (in proportion to how
  // long each step takes: mostly the fsyncs).
  std::mt19937 rng(20261214);
  std::uniform_real_distribution<double> log_delay(std::log(1e-6), std::log(max_delay_s));
  std::uniform_real_distribution<double> uniform_delay(0.0, max_delay_s);
#ifdef __SANITIZE_ADDRESS__
  constexpr int kKills = 100;  // each fork copies the shadow memory: keep the sanitizer build's run short
#else
  constexpr int kKills = 200;
#endif
  // On a fast file system (tmpfs: fsync costs nothing) the temporary file
  // lives for a small part of an install, so a fixed count of kills can land
  // in it too rarely to show anything: keep killing, up to a bound, until
  // both windows have been hit often enough.
  constexpr int kMinHits = 5;
  constexpr int kMaxKills = 5 * kKills;
  int kills_with_temporary = 0, kills_between_steps = 0, kills_after_unreported_rename = 0, installs = 0;
  int kills = 0;
  for (int i = 0; i < kMaxKills && (i < kKills || kills_with_temporary < kMinHits || kills_between_steps < kMinHits);
       ++i, ++kills) {
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    const int first = active + 1;
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::close(fds[0]);
      install_forever(store, first, fds[1]);
    }
    ::close(fds[1]);
    int ready = 0;
    ASSERT_EQ(::read(fds[0], &ready, sizeof ready), static_cast<ssize_t>(sizeof ready));
    ASSERT_EQ(ready, -1);
    const double delay_s = i % 2 ? uniform_delay(rng) : std::exp(log_delay(rng));
    wait_for(std::chrono::nanoseconds(static_cast<std::int64_t>(delay_s * 1e9)));
    ASSERT_EQ(::kill(pid, SIGKILL), 0);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "the child stopped by itself, status " << status;
    int completed = first - 1;  // last serial the child reported as installed
    for (int s = 0; ::read(fds[0], &s, sizeof s) == static_cast<ssize_t>(sizeof s);) completed = s;
    ::close(fds[0]);
    installs += completed - (first - 1);

    // What the kill left, before anything cleans up.
    SCOPED_TRACE("kill " + std::to_string(i) + ", " + std::to_string(completed - first + 1) + " installs completed");
    ASSERT_TRUE(fs::exists(store.path())) << "the active model is missing";
    const int now_active = serial_of(store.path());
    ASSERT_TRUE(now_active == completed || now_active == completed + 1)
        << "active model " << now_active << ", last completed install " << completed;
    ASSERT_TRUE(fs::exists(store.backup_path())) << "the backup is missing";
    const int now_backup = serial_of(store.backup_path());
    const int before_completed = completed == first - 1 ? backup : completed - 1;
    if (now_active == completed + 1) {
      EXPECT_EQ(now_backup, completed) << "the new model is active but the backup is not the one it replaced";
      ++kills_after_unreported_rename;
    } else {
      EXPECT_TRUE(now_backup == before_completed || now_backup == completed)
          << "backup " << now_backup << " with active " << now_active;
      // (Indistinguishable from a kill before the backup step when the
      // previous kill already left the two equal.)
      kills_between_steps += now_backup == now_active && !(completed == first - 1 && backup == active);
    }
    kills_with_temporary += temporaries(dir) > 0;

    // The next start: the active model loads and the temporaries are gone.
    const LoadedModel l = store.load();
    ASSERT_EQ(l.source, ModelSource::active) << l.error;
    EXPECT_EQ(l.model->left.fx, 1000.0 + now_active);
    EXPECT_EQ(temporaries(dir), 0);
    active = now_active;
    backup = now_backup;
  }
  std::cout << "[ kill -9 ] " << kills << " kills, one install "
            << std::chrono::duration<double, std::milli>(install_time).count() << " ms, delays 1 us.."
            << max_delay_s * 1e3 << " ms: " << installs << " installs completed, " << kills_with_temporary
            << " kills left a temporary file, " << kills_between_steps << " between backup and new model, "
            << kills_after_unreported_rename << " just after the new model's rename\n";
  // The kills must have landed inside installs, or the test showed nothing.
  EXPECT_GE(kills_with_temporary, kMinHits);
  EXPECT_GE(kills_between_steps, kMinHits);
  EXPECT_GT(installs, 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace tdh::service
