// tdh-vision: the vision box's service and its offline subcommands.
#include "subcommand_main.hpp"

int main(int argc, char** argv) {
  return tdh::app::run_subcommands("tdh-vision", "TDH Vision: stereo pipe localisation for the top deck handler",
                                   argc, argv);
}
