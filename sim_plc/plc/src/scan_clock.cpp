#include "tdh/sim/plc/scan_clock.hpp"

#include "tdh/sim/world_state.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <ctime>

namespace tdh::sim::plc {

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

ScanClock::ScanClock(double period_s, double t0_s) : period_s_(period_s), deadline_s_(t0_s) {}

void ScanClock::begin_work() { cpu_start_s_ = thread_cpu_s(); }

bool ScanClock::end_and_wait() {
  const double cpu = thread_cpu_s() - cpu_start_s_;
  timing_.cpu_total_s += cpu;
  timing_.cpu_max_s = std::max(timing_.cpu_max_s, cpu);
  ++timing_.scans;
  const double now = monotonic_now_s();
  timing_.max_work_s = std::max(timing_.max_work_s, now - deadline_s_);
  double next = deadline_s_ + period_s_;
  bool overrun = false;
  if (now > next) {
    overrun = true;
    ++timing_.overruns;
    // Skip the missed deadlines; keep the grid t0 + k * period.
    next += std::ceil((now - next) / period_s_) * period_s_;
  }
  deadline_s_ = next;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(std::floor(next));
  ts.tv_nsec = static_cast<long>((next - std::floor(next)) * 1e9);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
  return overrun;
}

}  // namespace tdh::sim::plc
