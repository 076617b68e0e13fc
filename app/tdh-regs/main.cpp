// tdh-regs: reads, watches and writes the vision box's registers by the
// register map, for commissioning. Exit 0 ok, 1 communication error,
// 2 usage or validation error.
#include "subcommand_main.hpp"

int main(int argc, char** argv) {
  return tdh::app::run_subcommands("tdh-regs", "TDH Vision register inspector (decodes by config/register_map.yaml)",
                                   argc, argv);
}
