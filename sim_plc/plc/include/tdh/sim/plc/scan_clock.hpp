#pragma once
// The deterministic scan cycle's timing: absolute deadlines on
// CLOCK_MONOTONIC (t0 + k * period, no drift), a sleep until the next one,
// and overrun detection: a scan that ends after its successor's deadline is
// an overrun; the cycle then skips to the next deadline in the future, so the
// scan period never silently stretches.
#include <cstdint>

namespace tdh::sim::plc {

struct ScanTiming {
  std::uint64_t scans = 0;
  std::uint64_t overruns = 0;
  double max_work_s = 0.0;      // wall time from the deadline to the end of the work
  double cpu_total_s = 0.0;     // thread CPU time of the work, summed
  double cpu_max_s = 0.0;
};

class ScanClock {
 public:
  ScanClock(double period_s, double t0_s);
  double period_s() const { return period_s_; }
  // Deadline of the current scan.
  double deadline_s() const { return deadline_s_; }
  // Marks the start of the scan's work (for the CPU figure).
  void begin_work();
  // Ends the work, sleeps until the next deadline. Returns true if this scan overran.
  bool end_and_wait();
  const ScanTiming& timing() const { return timing_; }

 private:
  double period_s_;
  double deadline_s_;
  double cpu_start_s_ = 0.0;
  ScanTiming timing_;
};

// Thread CPU time in seconds (CLOCK_THREAD_CPUTIME_ID).
double thread_cpu_s();

}  // namespace tdh::sim::plc
