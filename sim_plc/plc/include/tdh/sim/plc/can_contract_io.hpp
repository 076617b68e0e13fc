#pragma once
// The CAN side of the soft PLC's register boundary (the `can:` section of
// config/register_map.yaml), pure and testable with bytes, like
// contract_io.hpp is for Modbus:
//
//  - CanVisionFrames keeps the latest frame the box sent of each of its tx
//    frames, with its receive time, and decodes them into the same
//    VisionInput the Modbus read gives: every signal is put into an input
//    block image by the register codec and the block goes through
//    ContractCodec::decode_input, so the invalid code, out-of-range and
//    undefined-enum values are refused exactly as on Modbus.
//  - CanPlcFrames says which of the PLC's frames (the map's rx frames) are due
//    in a scan and encodes them from PlcOutputs.
//
// Data staleness: a CAN PLC has no request that can fail, so a frame counts
// only while it is younger than kStalePeriods of its period (like a CANopen
// heartbeat consumer time). A stale frame's entries decode as invalid, and
// the link is up only while vision_heartbeat and vision_status are fresh.
// Result frames are paired by their result counter: the set-point frame
// carries the snapshot's counter, and a grab or axis frame with another
// counter belongs to another result and is left out of the snapshot
// (DESIGN.md section 6: one consistent snapshot).
#include "tdh/plc/can_codec.hpp"
#include "tdh/plc/can_map.hpp"
#include "tdh/sim/plc/contract_io.hpp"
#include "tdh/sim/plc/vision_io.hpp"

#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

namespace tdh::sim::plc {

// A tx frame of the box is stale after this many of its periods.
inline constexpr double kStalePeriods = 2.5;
// PLC frames sent on change (period 0 in the map: command, set-up) are also
// repeated this often, so a box that starts after the change still gets them.
inline constexpr double kOnChangeRefreshS = 0.5;

class CanVisionFrames {
 public:
  // Throws config::ConfigError when the CAN map lacks a frame the PLC needs
  // (vision_heartbeat, vision_status, the set-point frame).
  CanVisionFrames(std::shared_ptr<const tdh::plc::CanMap> can, std::shared_ptr<const ContractCodec> codec);

  // Takes a received frame at rx_time_s. False (and nothing kept) when the
  // ID is not one of the box's frames or the payload is shorter than its DLC.
  bool receive(std::uint32_t id, bool extended, const tdh::plc::CanPayload& payload, double rx_time_s);
  // The snapshot at t_s from the frames fresh at t_s.
  VisionInput decode(double t_s) const;
  // Age of the latest frame of this name at t_s; nullopt when none arrived.
  std::optional<double> age_s(std::string_view frame_name, double t_s) const;
  bool fresh(std::string_view frame_name, double t_s) const;

  const tdh::plc::CanMap& map() const { return *can_; }
  // The frame carrying vision_heartbeat (the link is judged by it and the status frame).
  const tdh::plc::CanFrameDef& heartbeat_frame() const { return *slots_[heartbeat_].def; }

 private:
  struct Slot {
    const tdh::plc::CanFrameDef* def = nullptr;
    double stale_after_s = 0.0;
    bool have = false;
    double rx_time_s = 0.0;
    tdh::plc::CanPayload payload;
    // Index of its result_counter signal in def->signals, if it has one.
    std::optional<std::size_t> counter_signal;
  };
  const Slot* slot(std::string_view frame_name) const;
  bool slot_fresh(const Slot& s, double t_s) const;

  std::shared_ptr<const tdh::plc::CanMap> can_;
  std::shared_ptr<const ContractCodec> codec_;
  std::vector<Slot> slots_;
  std::size_t heartbeat_ = 0, status_ = 0, setpoint_ = 0;  // indices into slots_
  std::vector<std::uint16_t> invalid_block_;  // every input entry at its invalid code
};

struct PlcFrame {
  const tdh::plc::CanFrameDef* def = nullptr;
  tdh::plc::CanPayload payload;
};

class CanPlcFrames {
 public:
  // The map's rx frames; a signal the PLC does not know is sent at its
  // entry's initial value (or the invalid code).
  explicit CanPlcFrames(std::shared_ptr<const tdh::plc::CanMap> can);

  // The frame's payload from the PLC's outputs: heartbeat, encoder feedback
  // with its sample counter, command word + sequence, gripper plane height,
  // the job's pipe size and the reference step's pose.
  // A value the contract cannot carry (NaN, out of range) gets the invalid
  // code, which the box refuses, as a Modbus write out of range gets exception 03.
  // *complete (if given) is false when a signal has no value the PLC knows
  // (sent as its invalid code, which the box refuses).
  static tdh::plc::CanPayload encode(const tdh::plc::CanFrameDef& f, const PlcOutputs& out, bool* complete = nullptr);

  // The frames due at t_s, encoded (appended to *frames): frames with a
  // period in the map at that period, the others when their payload changed
  // and every kOnChangeRefreshS.
  void due(double t_s, const PlcOutputs& out, std::vector<PlcFrame>* frames);

 private:
  struct Slot {
    const tdh::plc::CanFrameDef* def = nullptr;
    bool started = false;
    double next_due_s = 0.0;
    tdh::plc::CanPayload last;
  };
  std::shared_ptr<const tdh::plc::CanMap> can_;
  std::vector<Slot> slots_;
  bool have_last_t_ = false;
  double last_t_s_ = 0.0;
};

}  // namespace tdh::sim::plc
