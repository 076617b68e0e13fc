#pragma once
// When the PLC's encoder samples were taken, from when their writes arrived.
//
// The box stamps an encoder write on arrival, but the values are older than
// that: the encoder's own latency, plus the time from the PLC's scan to the
// write reaching the box, which jitters with the network and the load (a few
// ms here). In a sweep at 1 m/s every millisecond is a millimetre of
// calibration error, so the arrival stamps are not good enough.
//
// The PLC samples once per scan at a fixed period and counts its samples
// (encoder_counter), so sample k was taken at t0 + T k. The arrivals lie on or
// above that line by the transport delay; the line is found as the lower
// envelope of (counter, arrival) over a window (T from the two lowest points
// of the window's halves, t0 from the lowest point under that slope), which
// removes the jitter and keeps only the smallest delay. The configured
// latency is then taken off: the encoders' own (datasheet) plus the PLC's
// output delay (a scan whose outputs go out at the next scan adds a period). Until enough samples are seen, the arrival minus the latency is used.
#include <cstddef>
#include <cstdint>
#include <deque>

namespace tdh::vision {

struct EncoderClockConfig {
  double latency_s = 0.0;        // encoder measurement to the PLC's write of it leaving (incl. output delay)
  std::size_t window = 256;      // samples in the envelope fit (2.5 s at a 10 ms scan)
  std::size_t min_samples = 20;  // fewer: arrival minus latency
  unsigned counter_bits = 16;    // the counter register wraps at 2^bits
  double max_gap_s = 0.5;        // arrivals farther apart (a PLC restart, a lost link): start again
};

class EncoderClock {
 public:
  explicit EncoderClock(EncoderClockConfig cfg = {});
  // The sample time of a write that arrived at arrival_s with this counter.
  // A repeated counter returns the previous sample's time.
  double stamp(double arrival_s, std::uint32_t counter);
  // The fitted scan period, 0 while there is no fit.
  double period_s() const { return period_s_; }
  std::size_t samples() const { return window_.size(); }

 private:
  struct Point {
    double n;  // unwrapped counter
    double arrival_s;
  };
  void refit();

  EncoderClockConfig cfg_;
  std::deque<Point> window_;
  std::uint32_t last_counter_ = 0;
  double n_ = 0.0;
  double last_stamp_s_ = 0.0;
  double period_s_ = 0.0;
  double offset_s_ = 0.0;  // t0 + smallest transport delay
};

}  // namespace tdh::vision
