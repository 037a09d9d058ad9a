// The flight loop's clock, in nanoseconds.
//
// Real: CLOCK_MONOTONIC, and a wait is an absolute-time clock_nanosleep.
// Simulated (--no-wait): a wait moves the clock forward instead of sleeping,
// and nothing else moves it (the work of a tick takes no simulated time), so
// which frames are late depends only on the recording: runs are fast and
// reproducible.
#pragma once

#include <cstdint>

namespace rbd_flight {

struct FlightClock {
  bool simulated;
  std::int64_t simulated_ns;  // the simulated time (starts at 0)
};

FlightClock clock_start(bool simulated) noexcept;

// The clock's time now.
std::int64_t clock_now_ns(const FlightClock& clock) noexcept;

// Waits until `t_ns` on the clock (no wait if it has passed).
void clock_wait_until(FlightClock* clock, std::int64_t t_ns) noexcept;

// CLOCK_MONOTONIC, whatever the flight clock is: measures the work of a tick.
std::int64_t monotonic_ns() noexcept;

}  // namespace rbd_flight
