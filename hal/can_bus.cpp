#include "hal/can_bus.hpp"

namespace lmpc::hal {

namespace {

bool isValid(const CanFrame& frame) {
  return frame.id <= CanIdFilter::kMaxStandardId && frame.len <= sizeof(frame.data);
}

}  // namespace

Status CanBus::send(const CanFrame& frame) {
  if (!isValid(frame)) return -EINVAL;
  const Status s = driverSend(frame);
  if (s == kOk) {
    ++counters_.tx_ok;
  } else if (s == -ENOBUFS) {
    ++counters_.tx_dropped;
  }
  return s;
}

Status CanBus::receive(CanFrame& frame) {
  // Backends filter before queueing; this second check keeps the contract for all of them.
  for (;;) {
    const Status s = driverReceive(frame);
    if (s != kOk) return s;
    if (isValid(frame) && filter_.accepts(frame.id)) {
      ++counters_.rx_ok;
      return kOk;
    }
  }
}

Status CanBus::waitReadable(std::uint32_t timeout_us) { return driverWaitReadable(timeout_us); }

Status CanBus::setFilters(const std::uint32_t* ids, std::size_t count) {
  CanIdFilter next;
  const Status s = next.assign(ids, count);
  return s != kOk ? s : applyFilter(next);
}

Status CanBus::setFilterBlocks(const CanIdBlock* blocks, std::size_t count) {
  CanIdFilter next;
  const Status s = next.assign(blocks, count);
  return s != kOk ? s : applyFilter(next);
}

// The driver first; the filter is kept only once the driver took it.
Status CanBus::applyFilter(const CanIdFilter& next) {
  const Status applied = driverApplyFilters(next);
  if (applied == kOk) filter_ = next;
  return applied;
}

}  // namespace lmpc::hal
