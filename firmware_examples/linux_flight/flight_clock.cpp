#include "flight_clock.h"

#include <time.h>

#include <cerrno>

namespace rbd_flight {

namespace {

constexpr std::int64_t kNsPerSecond = 1000000000;

}  // namespace

std::int64_t monotonic_ns() noexcept {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<std::int64_t>(now.tv_sec) * kNsPerSecond + now.tv_nsec;
}

FlightClock clock_start(bool simulated) noexcept { return FlightClock{simulated, 0}; }

std::int64_t clock_now_ns(const FlightClock& clock) noexcept {
  return clock.simulated ? clock.simulated_ns : monotonic_ns();
}

void clock_wait_until(FlightClock* clock, std::int64_t t_ns) noexcept {
  if (clock->simulated) {
    if (t_ns > clock->simulated_ns) {
      clock->simulated_ns = t_ns;
    }
    return;
  }
  timespec until{};
  until.tv_sec = static_cast<time_t>(t_ns / kNsPerSecond);
  until.tv_nsec = static_cast<long>(t_ns % kNsPerSecond);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &until, nullptr) == EINTR) {
  }
}

}  // namespace rbd_flight
