#pragma once
// When the PLC's encoder samples were taken, from when their writes arrived.
//
// The box stamps an encoder write on arrival, but the values are older than
// that: the encoder's own latency, plus the time from the PLC's scan to the
// write reaching the box, which jitters with the network and the load (a few
// ms here). In a sweep at 1 m/s every millisecond is a millimetre of
// calibration error, so the arrival stamps are not good enough.
//
// Two ways to the sample time, best first:
//  - The PLC writes its own clock of the sample (encoder_time, optional in
//    the contract). The arrivals lie above that clock, shifted onto the
//    box's, by the transport delay; its smallest value over a window is the
//    clock offset plus the smallest delay, so a sample's time is its PLC time
//    plus that minimum. Each sample carries its own time: a scan the PLC
//    skips or stretches costs nothing.
//  - The PLC only counts its samples (encoder_counter). It samples once per
//    scan at a fixed period, so sample k was taken at t0 + T k; the arrivals
//    lie on or above that line by the transport delay, and the line is found
//    as the lower envelope of (counter, arrival) over a window (T from the
//    two lowest points of the window's halves, t0 from the lowest point under
//    that slope). A PLC that skips scans (an overrun) moves its grid: when
//    several samples in a row arrive later than the line by more than half a
//    period, by about the same amount and spaced like scans, the line is laid
//    again through them (a queue of delayed writes draining is not: its
//    samples come bunched, each less late than the one before).
// Either way the configured latency is then taken off: from the encoder's
// measurement to the earliest arrival of its write (the encoders' own, plus
// the PLC's output delay: a scan whose outputs go out at the next scan adds a
// period). Until enough samples are seen, the arrival minus the latency is used.
#include <cstddef>
#include <cstdint>
#include <deque>
#include <limits>

namespace tdh::vision {

struct EncoderClockConfig {
  double latency_s = 0.0;        // encoder measurement to the earliest arrival of its write
  std::size_t window = 256;      // samples in the fits (2.5 s at a 10 ms scan)
  std::size_t min_samples = 20;  // fewer: arrival minus latency (counter fit)
  unsigned counter_bits = 16;    // the counter register wraps at 2^bits
  double max_gap_s = 0.5;        // arrivals farther apart (a PLC restart, a lost link): start again
  std::size_t regrid_samples = 8;  // this many late samples in a row: the PLC's scan grid moved
  double plc_time_wrap_s = 4294967.296;  // the PLC clock register wraps here (u32 ms)
};

class EncoderClock {
 public:
  explicit EncoderClock(EncoderClockConfig cfg = {});
  // The sample time of a write that arrived at arrival_s with this counter
  // and, when the PLC writes it, its clock of the sample (NaN: not written).
  // A repeated counter returns the previous sample's time.
  double stamp(double arrival_s, std::uint32_t counter,
               double plc_time_s = std::numeric_limits<double>::quiet_NaN());
  // The fitted scan period of the counter line, 0 while there is none.
  double period_s() const { return period_s_; }
  std::size_t samples() const { return window_.size(); }
  // Whether the last stamp came from the PLC's clock.
  bool using_plc_time() const { return used_plc_time_; }

 private:
  struct Point {
    double n;  // unwrapped counter
    double arrival_s;
  };
  void refit();
  bool stamp_plc(double arrival_s, double plc_time_s, double& t);

  EncoderClockConfig cfg_;
  std::deque<Point> window_;
  std::uint32_t last_counter_ = 0;
  double n_ = 0.0;
  double last_stamp_s_ = 0.0;
  double period_s_ = 0.0;
  double offset_s_ = 0.0;  // t0 + smallest transport delay
  std::size_t late_run_ = 0;  // consecutive samples later than the line by > T/2, by about the same
  double late_min_ = 0.0, late_max_ = 0.0;  // lateness range of that run
  bool after_regrid_ = false;  // the window was cut by a regrid and is still short
  // PLC clock: (unwrapped PLC time, arrival - PLC time) of recent samples.
  std::deque<std::pair<double, double>> plc_window_;
  double plc_last_raw_s_ = std::numeric_limits<double>::quiet_NaN();
  double plc_unwrapped_s_ = 0.0;
  bool used_plc_time_ = false;
};

}  // namespace tdh::vision
