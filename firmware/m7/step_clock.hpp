// Execution time of one control step, read from a free-running counter of the core: the replay
// brackets each Lmpc::step with two reads, so the measurement needs no debugger stop inside the
// step (a stop lets host time leak into QEMU's -icount clock). One small interface, as Console:
// SysTick on the MCU (firmware/m7/main.cpp), none on a hosted target.
#pragma once

#include <cstdint>

namespace lmpc::m7 {

class StepClock {
 public:
  StepClock(const StepClock&) = delete;
  StepClock& operator=(const StepClock&) = delete;

  bool available() const { return driverAvailable(); }
  // Counter value; elapsed(a, b) turns two reads into ticks, whatever the counter's width and
  // direction. Valid for intervals shorter than one counter period.
  std::uint32_t now() { return driverNow(); }
  std::uint32_t elapsed(std::uint32_t first, std::uint32_t second) const { return driverElapsed(first, second); }

 protected:
  StepClock() = default;
  ~StepClock() = default;

 private:
  virtual bool driverAvailable() const = 0;
  virtual std::uint32_t driverNow() = 0;
  virtual std::uint32_t driverElapsed(std::uint32_t first, std::uint32_t second) const = 0;
};

// Hosted builds: no counter, the replay prints no step times (the host's figures come from
// callgrind, tools/timing).
class NoStepClock final : public StepClock {
 private:
  bool driverAvailable() const override { return false; }
  std::uint32_t driverNow() override { return 0; }
  std::uint32_t driverElapsed(std::uint32_t /*first*/, std::uint32_t /*second*/) const override { return 0; }
};

}  // namespace lmpc::m7
