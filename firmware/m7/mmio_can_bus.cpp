#include "m7/mmio_can_bus.hpp"

namespace lmpc::m7 {

namespace {

std::uint32_t packWord(const std::uint8_t* b) {
  return static_cast<std::uint32_t>(b[0]) | static_cast<std::uint32_t>(b[1]) << 8 |
         static_cast<std::uint32_t>(b[2]) << 16 | static_cast<std::uint32_t>(b[3]) << 24;
}

void unpackWord(std::uint32_t w, std::uint8_t* b) {
  for (int i = 0; i < 4; ++i) b[i] = static_cast<std::uint8_t>(w >> (8 * i));
}

}  // namespace

hal::Status MmioCanBus::driverSend(const hal::CanFrame& frame) {
  const std::uint32_t tsr = regs_.tsr;
  for (int m = 0; m < 3; ++m) {
    if ((tsr & (bxcan::kTsrTme0 << m)) == 0) continue;  // mailbox busy
    BxCanMailbox& box = regs_.tx[m];
    box.dtr = frame.len;
    box.dlr = packWord(&frame.data[0]);
    box.dhr = packWord(&frame.data[4]);
    box.ir = frame.id << bxcan::kIrStidShift | bxcan::kIrTxrq;  // TXRQ last: starts transmission
    return hal::kOk;
  }
  return -ENOBUFS;
}

void MmioCanBus::onRxInterrupt() {
  hal::CanCounters& c = mutableCounters();
  const std::uint32_t rf0r = regs_.rf0r;
  if (rf0r & bxcan::kRfrFovr) {  // the controller dropped a frame: write 1 to clear
    ++c.rx_overflow;
    regs_.rf0r = bxcan::kRfrFovr;
  }
  const std::uint32_t pending = rf0r & bxcan::kRfrFmpMask;
  for (std::uint32_t i = 0; i < pending; ++i) {
    const BxCanMailbox& box = regs_.rx[0];
    const std::uint32_t ir = box.ir;
    hal::CanFrame f;
    f.id = ir >> bxcan::kIrStidShift;
    f.len = static_cast<std::uint8_t>(box.dtr & 0xF);
    unpackWord(box.dlr, &f.data[0]);
    unpackWord(box.dhr, &f.data[4]);
    regs_.rf0r = bxcan::kRfrRfom;  // release the FIFO slot
    // Extended ids, remote frames and DLC > 8 are not ours: drop them here.
    if ((ir & (bxcan::kIrIde | bxcan::kIrRtr)) != 0 || f.len > 8 || !accept_.accepts(f.id)) continue;
    f.stamp_us = clock_.now_us();
    if (!rx_.push(f)) ++c.rx_overflow;
  }
}

void MmioCanBus::onErrorInterrupt() {
  hal::CanCounters& c = mutableCounters();
  const bool off = (regs_.esr & bxcan::kEsrBoff) != 0;
  if (off && !c.in_bus_off) {
    ++c.bus_off;
    ++c.error_frames;
  }
  c.in_bus_off = off;
}

hal::Status MmioCanBus::driverReceive(hal::CanFrame& frame) {
  IrqGuard guard(irq_);
  return rx_.pop(frame) ? hal::kOk : -EAGAIN;
}

hal::Status MmioCanBus::driverWaitReadable(std::uint32_t timeout_us) {
  const std::uint64_t start_us = clock_.now_us();
  for (;;) {
    {
      IrqGuard guard(irq_);
      if (!rx_.empty()) return hal::kOk;
    }
    if (clock_.now_us() - start_us >= timeout_us) return -ETIMEDOUT;
  }
}

hal::Status MmioCanBus::driverApplyFilters(const hal::CanIdFilter& filter) {
  IrqGuard guard(irq_);
  accept_ = filter;
  return hal::kOk;
}

}  // namespace lmpc::m7
