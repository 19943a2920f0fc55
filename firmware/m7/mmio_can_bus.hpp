// CanBus backend for a memory-mapped bxCAN controller (STM32F7 class): transmit through the
// three mailboxes, receive FIFO 0 drained by onRxInterrupt() into a FrameRing that the thread
// side reads with the interrupt masked. No heap; the ring and the register block are the caller's.
#pragma once

#include <cstdint>

#include "hal/can_bus.hpp"
#include "hal/loopback/frame_ring.hpp"
#include "hal/monotonic_clock.hpp"
#include "m7/bxcan_regs.hpp"
#include "m7/irq_mask.hpp"

namespace lmpc::m7 {

class MmioCanBus final : public hal::CanBus {
 public:
  MmioCanBus(BxCanRegs& regs, hal::FrameRing& rx, const hal::MonotonicClock& clock, IrqMask& irq)
      : regs_(regs), rx_(rx), clock_(clock), irq_(irq) {}

  // FIFO 0 message-pending interrupt: bounded work, at most the three frames the FIFO holds.
  void onRxInterrupt();

  // Error/status-change interrupt: counts a bus-off as the controller reports it.
  void onErrorInterrupt();

 private:
  hal::Status driverSend(const hal::CanFrame& frame) override;
  hal::Status driverReceive(hal::CanFrame& frame) override;
  hal::Status driverWaitReadable(std::uint32_t timeout_us) override;
  hal::Status driverApplyFilters(const hal::CanIdFilter& filter) override;

  BxCanRegs& regs_;
  hal::FrameRing& rx_;
  const hal::MonotonicClock& clock_;
  IrqMask& irq_;
  // Read by the interrupt: the filter banks are not programmed, ids are checked in software.
  hal::CanIdFilter accept_;
};

}  // namespace lmpc::m7
