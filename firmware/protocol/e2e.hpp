// E2E protection (AUTOSAR Profile 1 style): CRC-8 SAE J1850 in byte 0 over the 16-bit data ID
// (low byte, high byte) and payload bytes 1..dlc-1; alive counter 0..14 in the low nibble of byte 1.
#pragma once

#include <cstddef>
#include <cstdint>

#include "protocol/status.hpp"

namespace lmpc::protocol {

inline constexpr std::uint8_t kCounterModulo = 15;
// Accept up to 2 lost frames in a row (delta 3), matching the 3-period timeout.
inline constexpr std::uint8_t kDefaultMaxDeltaCounter = 3;

// CRC-8 SAE J1850: poly 0x1D, init 0xFF, xorout 0xFF, not reflected.
std::uint8_t crc8J1850(const std::uint8_t* data, std::size_t len);

// E2E CRC of a frame: J1850 over data_id low, data_id high, data[1..dlc-1]. dlc is 1..8.
std::uint8_t e2eCrc(std::uint16_t data_id, const std::uint8_t* data, std::uint8_t dlc);

constexpr std::uint8_t nextCounter(std::uint8_t counter) {
  return static_cast<std::uint8_t>((counter + 1u) % kCounterModulo);
}
// Frames from last to now, modulo 15: 1 is the next frame, 0 a repeat.
constexpr std::uint8_t counterDelta(std::uint8_t last, std::uint8_t now) {
  return static_cast<std::uint8_t>((now + kCounterModulo - last) % kCounterModulo);
}

// Receive-side state of one frame: last counter, last valid time, and a count per fault class.
// Plain data; the app owns one per input frame. Counters saturate.
struct E2eReceiver {
  std::uint8_t max_delta_counter = kDefaultMaxDeltaCounter;  // 1: no loss tolerated
  bool have_counter = false;       // false until the first valid frame, and again after a timeout
  std::uint8_t last_counter = 0;
  bool timed_out = false;
  std::uint64_t last_valid_us = 0;  // stamp_us of the last accepted frame (0: start-up)

  std::uint32_t valid = 0;             // frames accepted
  std::uint32_t lost_frames = 0;       // frames skipped inside the tolerance (delta - 1 summed)
  std::uint32_t unknown_id = 0;
  std::uint32_t wrong_length = 0;
  std::uint32_t bad_crc = 0;
  std::uint32_t counter_repeated = 0;
  std::uint32_t counter_jump = 0;
  std::uint32_t out_of_range = 0;
  std::uint32_t timeouts = 0;          // outages, counted once each
};

// Adds one to the counter of status s (valid for Ok).
void count(E2eReceiver& rx, Status s);

// Sequence check of an authentic frame's counter (0..14). On a jump the receiver resynchronises
// to the new counter, so one jump costs one frame. Does not count; receive() does.
Status checkSequence(E2eReceiver& rx, std::uint8_t counter);

// Timeout when no frame was accepted for more than timeout_ms before now_us (same clock as
// CanFrame::stamp_us). An outage is counted once; the next valid frame starts a new sequence.
Status checkTimeout(E2eReceiver& rx, std::uint32_t timeout_ms, std::uint64_t now_us);

}  // namespace lmpc::protocol
