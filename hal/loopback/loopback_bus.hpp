// In-memory CAN endpoint for single-process use (firmware and simulator in one test or SIL
// run). A frame sent on one endpoint lands in its peer's receive ring, filtered by the peer's
// ids and stamped with the shared clock; a full ring counts rx_overflow at the receiver, as a
// socket queue would. Deterministic: no threads, no waiting.
#pragma once

#include <cstdint>

#include "hal/can_bus.hpp"
#include "hal/loopback/frame_ring.hpp"
#include "hal/monotonic_clock.hpp"

namespace lmpc::hal {

class LoopbackBus final : public CanBus {
 public:
  LoopbackBus(FrameRing& rx, const MonotonicClock& clock) : rx_(rx), clock_(clock) {}

  // Frames sent here go to peer; connect both ways for a full-duplex pair.
  void connect(LoopbackBus& peer) { peer_ = &peer; }

  // Fault injection for tests: an error frame as the controller would report it.
  void injectErrorFrame(bool bus_off);
  // Fault injection for tests: the controller left bus-off.
  void injectRestart();

  std::size_t pending() const { return rx_.size(); }

 private:
  Status driverSend(const CanFrame& frame) override;
  Status driverReceive(CanFrame& frame) override;
  Status driverWaitReadable(std::uint32_t timeout_us) override;
  Status driverApplyFilters(const CanIdFilter& filter) override;

  void deliver(const CanFrame& frame);

  FrameRing& rx_;
  const MonotonicClock& clock_;
  LoopbackBus* peer_ = nullptr;
};

}  // namespace lmpc::hal
