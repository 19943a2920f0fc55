// CanBus over a Linux SocketCAN CAN_RAW socket (vcan0, can0, ...). All socket calls live in
// socketcan_bus.cpp, the only file that includes <linux/can.h>. open() does every setup step;
// afterwards nothing is allocated and nothing blocks longer than the ENOBUFS retry budget.
#pragma once

#include <cstdint>

#include "hal/can_bus.hpp"

namespace lmpc::hal {

struct SocketCanConfig {
  std::uint32_t tx_retries = 3;             // ENOBUFS re-tries before a frame counts as dropped
  std::uint32_t tx_retry_budget_us = 1000;  // ... but never past this time since the first attempt
  int rcvbuf_bytes = 0;                     // SO_RCVBUF; 0 keeps the kernel default
  bool receive_own = false;                 // CAN_RAW_RECV_OWN_MSGS
};

class SocketCanBus final : public CanBus {
 public:
  SocketCanBus() = default;
  ~SocketCanBus();

  // Opens ifname. On failure returns -errno, stays closed and failedStep() names the step
  // ("socket" with -EAFNOSUPPORT: the kernel has no CAN; "interface" with -ENODEV: no such
  // interface). Re-opening closes the previous socket first.
  Status open(const char* ifname, const SocketCanConfig& config = SocketCanConfig{});
  void close();

  bool isOpen() const { return fd_ >= 0; }

  // Writes an error frame as a CAN controller reports one: bus-off (CAN_ERR_BUSOFF) or restarted
  // (CAN_ERR_RESTARTED). For virtual buses (SIL, tests) where no controller exists: other sockets
  // on vcan receive it like a driver's report. Real CAN drivers refuse it (-EINVAL).
  Status sendErrorFrame(bool bus_off);
  const char* failedStep() const { return failed_step_; }

 private:
  Status driverSend(const CanFrame& frame) override;
  Status driverReceive(CanFrame& frame) override;
  Status driverWaitReadable(std::uint32_t timeout_us) override;
  Status driverApplyFilters(const CanIdFilter& filter) override;

  Status fail(const char* step, int err);
  void refreshOverflow();

  int fd_ = -1;
  SocketCanConfig config_{};
  std::uint64_t last_stamp_us_ = 0;
  const char* failed_step_ = "";
};

}  // namespace lmpc::hal
