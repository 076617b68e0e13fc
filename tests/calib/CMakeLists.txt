# Accuracy of the calibration methods on data generated from the simulated
# world (issue 2, "What it must show"): DLT, SDLT and the refined model against
# the oracle, the true rig triangulating the same noisy pixels.
tdh_gtest_dir(calib DEPS tdh_calib_io tdh_sim_world tdh_vision)
