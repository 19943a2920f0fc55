#include "hal/loopback/loopback_bus.hpp"

namespace lmpc::hal {

void LoopbackBus::injectErrorFrame(bool bus_off) {
  CanCounters& c = mutableCounters();
  ++c.error_frames;
  if (bus_off) {
    ++c.bus_off;
    c.in_bus_off = true;
  }
}

void LoopbackBus::injectRestart() {  // SocketCAN reports the restart as an error frame too
  CanCounters& c = mutableCounters();
  ++c.error_frames;
  c.in_bus_off = false;
}

Status LoopbackBus::driverSend(const CanFrame& frame) {
  if (peer_ == nullptr) return -ENOTCONN;
  peer_->deliver(frame);
  return kOk;  // the bus took it; a loss at the receiver is the receiver's overflow
}

void LoopbackBus::deliver(const CanFrame& frame) {
  if (!filters().accepts(frame.id)) return;
  CanFrame stamped = frame;
  stamped.stamp_us = clock_.now_us();
  if (!rx_.push(stamped)) ++mutableCounters().rx_overflow;
}

Status LoopbackBus::driverReceive(CanFrame& frame) { return rx_.pop(frame) ? kOk : -EAGAIN; }

Status LoopbackBus::driverWaitReadable(std::uint32_t /*timeout_us*/) {
  // Nothing can arrive while the caller waits in a single-threaded lockstep run.
  return rx_.empty() ? -ETIMEDOUT : kOk;
}

Status LoopbackBus::driverApplyFilters(const CanIdFilter& /*filter*/) { return kOk; }

}  // namespace lmpc::hal
