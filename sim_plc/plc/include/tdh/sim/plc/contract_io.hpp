#pragma once
// The register boundary of the soft PLC: the raw input block (one FC04 read)
// decoded into VisionInput, and PlcOutputs encoded into the holding block (one
// FC16 write), both by the names and codecs of config/register_map.yaml
// (tdh_plc_interface). Pure functions: no I/O, testable with bytes.
//
// A malformed value (the invalid code, a code outside the contract range, an
// undefined enum, NaN in a float) decodes as invalid and is never obeyed: the
// set-point is valid only when all three joints decode valid AND lie inside
// the robot's joint limits.
#include "tdh/plc/handshake.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/sim/plc/vision_io.hpp"

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace tdh::sim::plc {

// The contract's command code of a PLC command.
tdh::plc::Command to_contract(VisionCommand c);

class ContractCodec {
 public:
  // Throws config::ConfigError if the map lacks a name the PLC needs.
  ContractCodec(std::shared_ptr<const tdh::plc::RegisterMap> map, vision::JointLimits limits);

  std::uint16_t input_size() const { return map_->input_size(); }
  // Registers [0, holding_write_size()) are the PLC's writable block.
  std::uint16_t holding_write_size() const { return holding_write_size_; }
  const tdh::plc::RegisterMap& map() const { return *map_; }

  // link_ok is set to true when the block has the right size; the fields are
  // filled by the decoding rules above.
  VisionInput decode_input(std::span<const std::uint16_t> block) const;
  // The writable holding block [0, holding_write_size()), ready for one FC16.
  std::vector<std::uint16_t> encode_holding(const PlcOutputs& out) const;
  // The reference_pose register apart from the block (it lies past the
  // read-only holding_map_version): its address and words, nullopt when the
  // map has no writable reference_pose.
  std::optional<std::pair<std::uint16_t, std::vector<std::uint16_t>>> encode_reference_pose(const PlcOutputs& out) const;
  // The job's pipe size, a register of its own after the block (holding
  // pipe_diameter), written when the job changes: its address and words,
  // none when the map has no such writable register. A value outside the
  // contract's range is sent as its invalid code, which the box refuses
  // with exception 03 like any value outside the range.
  std::optional<std::pair<std::uint16_t, std::vector<std::uint16_t>>> encode_pipe_diameter(double m) const;

 private:
  const tdh::plc::Entry& need(std::string_view name) const;
  std::shared_ptr<const tdh::plc::RegisterMap> map_;
  vision::JointLimits limits_;
  std::uint16_t holding_write_size_ = 0;
};

}  // namespace tdh::sim::plc
