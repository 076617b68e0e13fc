#pragma once
// Shared by the CAN contract tests: the product register map and CAN map.
#include "tdh/plc/can_map.hpp"
#include "tdh/plc/register_map.hpp"

#include <memory>
#include <string>

namespace tdh::plc::test {

inline std::string product_map_file() { return std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml"; }

inline std::shared_ptr<const RegisterMap> product_registers() {
  static const auto regs = load_register_map(product_map_file());
  return regs;
}

inline std::shared_ptr<const CanMap> product_can_map() {
  static const auto can = load_can_map(product_map_file(), product_registers());
  return can;
}

inline const CanSignal& signal(const CanFrameDef& f, const std::string& name) {
  for (const CanSignal& s : f.signals) {
    if (s.name == name) return s;
  }
  throw std::runtime_error("no signal " + name + " in " + f.name);
}

}  // namespace tdh::plc::test
