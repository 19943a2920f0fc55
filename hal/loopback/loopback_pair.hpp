// Two connected LoopbackBus endpoints with their receive rings, Capacity frames each.
// a() is conventionally the firmware side, b() the simulator or test side.
#pragma once

#include <cstddef>

#include "hal/loopback/frame_ring.hpp"
#include "hal/loopback/loopback_bus.hpp"
#include "hal/monotonic_clock.hpp"

namespace lmpc::hal {

template <std::size_t Capacity>
class LoopbackPair {
 public:
  explicit LoopbackPair(const MonotonicClock& clock) : a_(rx_a_, clock), b_(rx_b_, clock) {
    a_.connect(b_);
    b_.connect(a_);
  }
  LoopbackPair(const LoopbackPair&) = delete;
  LoopbackPair& operator=(const LoopbackPair&) = delete;

  LoopbackBus& a() { return a_; }
  LoopbackBus& b() { return b_; }

 private:
  FrameRingStorage<Capacity> rx_a_;
  FrameRingStorage<Capacity> rx_b_;
  LoopbackBus a_;
  LoopbackBus b_;
};

}  // namespace lmpc::hal
