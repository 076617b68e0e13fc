// `tdh-vision version`: what is installed, for commissioning reports.
#include "subcommand.hpp"

#include <iostream>

namespace {
const tdh::app::Subcommand reg{"version", "Print the version of TDH Vision", [](CLI::App&) {
                                 return [] {
                                   std::cout << "tdh-vision 0.1.0\n";
                                   return tdh::app::kExitOk;
                                 };
                               }};
}  // namespace
