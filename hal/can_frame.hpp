// Classic CAN frame as the HAL, the codec and the app exchange it. Plain data, no heap.
#pragma once

#include <cstdint>

namespace lmpc::hal {

struct CanFrame {
  std::uint32_t id = 0;        // 11-bit standard identifier (extended ids are not used)
  std::uint8_t len = 0;        // data length code, 0..8
  std::uint8_t data[8] = {};   // payload, Intel byte order for our signals
  std::uint64_t stamp_us = 0;  // receive timestamp (monotonic, microseconds); 0 on transmit
};

}  // namespace lmpc::hal
