// Clock driven by the caller: tests and lockstep simulation. Sleeping jumps to the deadline.
#pragma once

#include <cstdint>

#include "hal/monotonic_clock.hpp"

namespace lmpc::hal {

class ManualClock final : public MonotonicClock {
 public:
  explicit ManualClock(std::uint64_t start_us = 0) : now_us_(start_us) {}

  void set_us(std::uint64_t t_us) { now_us_ = t_us; }
  void advance_us(std::uint64_t dt_us) { now_us_ += dt_us; }

 private:
  std::uint64_t driverNow_us() const override { return now_us_; }
  Status driverSleepUntil_us(std::uint64_t deadline_us) override {
    if (deadline_us > now_us_) now_us_ = deadline_us;  // time never runs backwards
    return kOk;
  }

  std::uint64_t now_us_;
};

}  // namespace lmpc::hal
