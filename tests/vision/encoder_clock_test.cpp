#include "tdh/vision/encoder_clock.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

namespace tdh::vision {
namespace {

// A PLC scanning every 10 ms whose writes arrive 0.3 ms after the scan plus a
// jitter of exponential distribution (mean 2 ms, tails of 10 ms and more, as
// on a loaded machine); the encoder itself lags 4 ms.
struct Plc {
  double period_s = 0.010, t0_s = 100.0, transport_s = 0.0003, jitter_mean_s = 0.002, latency_s = 0.004;
  std::mt19937 gen{3};
  std::exponential_distribution<double> jitter{1.0 / 0.002};
  double sample_time(long k) const { return t0_s + period_s * static_cast<double>(k) - latency_s; }
  // Writes on one connection arrive in order: a late write delays the next.
  double arrival(long k) {
    last_s = std::max(last_s, t0_s + period_s * static_cast<double>(k) + transport_s + jitter(gen));
    return last_s;
  }
  double last_s = 0.0;
};

TEST(EncoderClock, RemovesTheArrivalJitterAndTheConfiguredLatency) {
  Plc plc;
  EncoderClockConfig cfg;
  cfg.latency_s = plc.latency_s;
  EncoderClock clock(cfg);
  double worst = 0.0, worst_arrival = 0.0, sum = 0.0;
  long n = 0;
  // 70,000 scans: the 16-bit counter wraps once on the way.
  for (long k = 0; k < 70000; ++k) {
    const double a = plc.arrival(k);
    const double t = clock.stamp(a, static_cast<std::uint32_t>((k + 60000) % 65536));
    if (k < 300) continue;  // the fit settles within one window
    worst = std::max(worst, std::abs(t - plc.sample_time(k)));
    sum += std::abs(t - plc.sample_time(k));
    ++n;
    worst_arrival = std::max(worst_arrival, std::abs(a - plc.latency_s - plc.sample_time(k)));
  }
  // Arrival stamps are off by up to ~20 ms in the tail; the fit by about the
  // smallest transport delay (0.3 ms) on average and 1.1 ms at worst.
  std::printf("stamp error: mean %.3f ms, max %.3f ms (arrival: max %.3f ms)\n", 1e3 * sum / static_cast<double>(n),
              1e3 * worst, 1e3 * worst_arrival);
  EXPECT_GT(worst_arrival, 0.015);
  EXPECT_LT(sum / static_cast<double>(n), 0.0005);
  EXPECT_LT(worst, 0.0015);
  EXPECT_NEAR(clock.period_s(), 0.010, 1e-5);
}

TEST(EncoderClock, BeforeTheFitUsesArrivalMinusLatencyAndRepeatsKeepTheirStamp) {
  EncoderClockConfig cfg;
  cfg.latency_s = 0.004;
  EncoderClock clock(cfg);
  EXPECT_DOUBLE_EQ(clock.stamp(10.0, 7), 10.0 - 0.004);
  EXPECT_DOUBLE_EQ(clock.stamp(10.003, 7), 10.0 - 0.004);  // the same sample polled again
  EXPECT_DOUBLE_EQ(clock.stamp(10.011, 8), 10.011 - 0.004);
  EXPECT_EQ(clock.period_s(), 0.0);
}

TEST(EncoderClock, APlcRestartOrALongSilenceStartsTheFitAgain) {
  Plc plc;
  EncoderClock clock;
  for (long k = 0; k < 500; ++k) clock.stamp(plc.arrival(k), static_cast<std::uint32_t>(k));
  EXPECT_GT(clock.period_s(), 0.0);
  // The counter restarts at 0: the old line would put the sample 5 s back.
  EXPECT_NEAR(clock.stamp(200.0, 0), 200.0, 1e-12);
  EXPECT_EQ(clock.samples(), 1u);
  for (long k = 1; k < 30; ++k) clock.stamp(200.0 + 0.01 * static_cast<double>(k), static_cast<std::uint32_t>(k));
  // One second without a write: the scan line is not trusted across it.
  EXPECT_NEAR(clock.stamp(201.5, 130), 201.5, 1e-12);
  EXPECT_EQ(clock.samples(), 1u);
}

// The soft PLC's scan clock after an overrun: the missed deadlines are
// skipped, so the counter goes on by one while the time jumps by several scans.
struct StallingPlc : Plc {
  long stall_at = 1000, skipped = 10;  // a 100 ms stall
  double scan_time(long k) const { return t0_s + period_s * static_cast<double>(k >= stall_at ? k + skipped : k); }
  double sample_time_k(long k) const { return scan_time(k) - latency_s; }
  double arrival_k(long k) {
    last_s = std::max(last_s, scan_time(k) + transport_s + jitter(gen));
    return last_s;
  }
};

TEST(EncoderClock, SkippedScansMoveTheCounterLineWithinAFewSamples) {
  StallingPlc plc;
  EncoderClockConfig cfg;
  cfg.latency_s = plc.latency_s;
  EncoderClock clock(cfg);
  double worst_after = 0.0, worst_during = 0.0;
  for (long k = 0; k < 2000; ++k) {
    const double e = std::abs(clock.stamp(plc.arrival_k(k), static_cast<std::uint32_t>(k)) - plc.sample_time_k(k));
    if (k < 300) continue;
    if (k >= plc.stall_at && k < plc.stall_at + 20) {
      worst_during = std::max(worst_during, e);
    } else {
      worst_after = std::max(worst_after, e);
    }
  }
  // The old line would put every sample of the next 2.5 s 100 ms early; it is
  // laid again after regrid_samples (8) late ones.
  std::printf("stall of 100 ms: worst %.1f ms in the 20 samples after it, %.2f ms elsewhere\n", 1e3 * worst_during,
              1e3 * worst_after);
  EXPECT_LT(worst_after, 0.003);
  // Only the samples before the regrid (8) are off by the stall.
  EXPECT_LT(worst_during, 0.105);
  EXPECT_NEAR(clock.period_s(), 0.010, 2e-4);
}

TEST(EncoderClock, AQueueOfDelayedWritesDrainingIsJitterNotAMovedGrid) {
  // One write held up 200 ms (a TCP retransmit): the 20 writes queued behind
  // it arrive together, each less late than the one before. The PLC's grid
  // did not move; the line must stay.
  Plc plc;
  EncoderClockConfig cfg;
  cfg.latency_s = plc.latency_s;
  EncoderClock clock(cfg);
  double worst = 0.0;
  for (long k = 0; k < 1600; ++k) {
    double a = plc.arrival(k);
    if (k == 1000) plc.last_s = a = std::max(a, plc.t0_s + plc.period_s * static_cast<double>(k) + 0.2);
    const double e = std::abs(clock.stamp(a, static_cast<std::uint32_t>(k)) - plc.sample_time(k));
    if (k >= 300) worst = std::max(worst, e);
  }
  std::printf("200 ms write delay: worst stamp error %.2f ms\n", 1e3 * worst);
  EXPECT_LT(worst, 0.003);
  EXPECT_NEAR(clock.period_s(), 0.010, 1e-4);
}

TEST(EncoderClock, ThePlcsOwnClockTimesEverySampleThroughStallsAndWraps) {
  StallingPlc plc;
  EncoderClockConfig cfg;
  cfg.latency_s = 0.0003 + plc.latency_s;  // transport floor + encoder, from the PLC clock of the measurement
  EncoderClock clock(cfg);
  // The PLC's clock runs 4294950 s ahead of the box's (its u32 ms register
  // wraps 17 s into the run) and stamps the scan it latched the sample in.
  const double plc_offset = 4294950.0 - plc.t0_s, wrap = 4294967.296;
  double worst = 0.0, sum = 0.0;
  long n = 0;
  for (long k = 0; k < 3000; ++k) {
    const double plc_time = std::fmod(plc.scan_time(k) + plc_offset, wrap);
    const double t = clock.stamp(plc.arrival_k(k), static_cast<std::uint32_t>(k), plc_time);
    EXPECT_TRUE(clock.using_plc_time());
    if (k < 300) continue;
    const double e = std::abs(t - plc.sample_time_k(k));
    worst = std::max(worst, e);
    sum += e;
    ++n;
  }
  std::printf("PLC clock: stamp error mean %.3f ms, max %.3f ms (with a 100 ms stall and a wrap)\n",
              1e3 * sum / static_cast<double>(n), 1e3 * worst);
  EXPECT_LT(sum / static_cast<double>(n), 0.0005);
  EXPECT_LT(worst, 0.0015);
  // A PLC that leaves the register at a constant is not timing its samples.
  EncoderClock counter_only(cfg);
  for (long k = 0; k < 50; ++k) counter_only.stamp(10.0 + 0.01 * static_cast<double>(k), static_cast<std::uint32_t>(k), 0.0);
  EXPECT_FALSE(counter_only.using_plc_time());
}

}  // namespace
}  // namespace tdh::vision
