#pragma once
// The service behind `tdh-vision run`: one loop that, per frame pair,
// detects, triangulates, takes theta1 at the capture time from the encoder
// history, intersects the pipe axis with the gripper plane, filters and
// predicts the grab point, solves the inverse kinematics and publishes one
// snapshot to every fieldbus; and that runs the in-situ calibration when the
// PLC commands it (thesis 3.6.2). Fieldbus servers run on their own threads
// and serve the register image; the calibration solve runs on a worker.
#include "tdh/service/frame_source.hpp"
#include "tdh/service/service_config.hpp"

#include <atomic>
#include <memory>
#include <string>

namespace tdh::service {

struct RunOptions {
  std::string config_file;
  // Override of model.path (its backup is then model_path + ".bak"); empty keeps the config's.
  std::string model_path;
};

// Loads everything, runs until `stop` becomes true, returns an exit status
// (0 ok, 1 a fieldbus could not start, 2 bad config).
int run_service(const RunOptions& options, const std::atomic<bool>& stop);

}  // namespace tdh::service
