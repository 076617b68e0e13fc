// tdh-calib: offline stereo calibration and the accuracy report.
#include "subcommand_main.hpp"

int main(int argc, char** argv) {
  return tdh::app::run_subcommands("tdh-calib",
                                   "TDH Vision offline calibration: solve and evaluate stereo models, generate "
                                   "reference data, write the accuracy report",
                                   argc, argv);
}
