// One CAN endpoint: non-blocking send and receive of classic frames, a wait for lockstep use,
// an id filter and fault counters. Public non-virtual calls over private driver hooks
// (libhal style), so argument checks and counting live here once for every backend.
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/can_filter.hpp"
#include "hal/can_frame.hpp"
#include "hal/status.hpp"

namespace lmpc::hal {

struct CanCounters {
  std::uint32_t tx_ok = 0;         // frames the driver accepted for transmission
  std::uint32_t tx_dropped = 0;    // frames given up: queue full (ENOBUFS) after the retry budget
  std::uint32_t rx_ok = 0;         // data frames handed to the caller
  std::uint32_t rx_overflow = 0;   // frames lost before we read them (SO_RXQ_OVFL, full ring)
  std::uint32_t error_frames = 0;  // error frames seen (controller, protocol, bus-off, ...)
  std::uint32_t bus_off = 0;       // bus-off events
  bool in_bus_off = false;         // set by a bus-off, cleared when the controller restarts
};

class CanBus {
 public:
  CanBus(const CanBus&) = delete;
  CanBus& operator=(const CanBus&) = delete;

  // 0 when queued; -EINVAL bad id/len; -ENOBUFS dropped (counted); -EBADF not open.
  Status send(const CanFrame& frame);

  // 0 and a data frame with its RX time in stamp_us (monotonic us); -EAGAIN when none waits.
  Status receive(CanFrame& frame);

  // 0 once a frame can be read, -ETIMEDOUT after timeout_us (0 = just poll).
  Status waitReadable(std::uint32_t timeout_us);

  // Receive only these ids (count == 0: none). -EINVAL above CanIdFilter::kCapacity.
  Status setFilters(const std::uint32_t* ids, std::size_t count);
  // Receive only ids inside these blocks (base/mask), e.g. a node's whole receive range.
  Status setFilterBlocks(const CanIdBlock* blocks, std::size_t count);

  const CanIdFilter& filters() const { return filter_; }
  const CanCounters& counters() const { return counters_; }

 protected:
  CanBus() = default;
  ~CanBus() = default;
  CanCounters& mutableCounters() { return counters_; }

 private:
  virtual Status driverSend(const CanFrame& frame) = 0;
  virtual Status driverReceive(CanFrame& frame) = 0;
  virtual Status driverWaitReadable(std::uint32_t timeout_us) = 0;
  virtual Status driverApplyFilters(const CanIdFilter& filter) = 0;
  Status applyFilter(const CanIdFilter& next);

  CanIdFilter filter_;
  CanCounters counters_;
};

}  // namespace lmpc::hal
