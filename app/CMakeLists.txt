# Executables. tdh-vision is one binary whose subcommands live in
# app/tdh-vision/cmd_*.cpp and register themselves (see subcommand.hpp).
tdh_add_existing_subdirs(service tdh-vision tdh-regs tdh-calib)
