#include "protocol/e2e.hpp"

#include <array>

namespace lmpc::protocol {
namespace {

constexpr std::array<std::uint8_t, 256> makeCrcTable() {
  std::array<std::uint8_t, 256> t{};
  for (unsigned i = 0; i < 256; ++i) {
    unsigned r = i;
    for (int b = 0; b < 8; ++b) r = (r & 0x80u) ? ((r << 1) ^ 0x1Du) : (r << 1);
    t[i] = static_cast<std::uint8_t>(r);
  }
  return t;
}
constexpr std::array<std::uint8_t, 256> kCrcTable = makeCrcTable();

constexpr std::uint8_t crcUpdate(std::uint8_t reg, std::uint8_t byte) { return kCrcTable[reg ^ byte]; }

void bump(std::uint32_t& c) {
  if (c != UINT32_MAX) ++c;
}

}  // namespace

std::uint8_t crc8J1850(const std::uint8_t* data, std::size_t len) {
  std::uint8_t reg = 0xFF;
  for (std::size_t i = 0; i < len; ++i) reg = crcUpdate(reg, data[i]);
  return static_cast<std::uint8_t>(reg ^ 0xFF);
}

std::uint8_t e2eCrc(std::uint16_t data_id, const std::uint8_t* data, std::uint8_t dlc) {
  std::uint8_t reg = 0xFF;
  reg = crcUpdate(reg, static_cast<std::uint8_t>(data_id & 0xFFu));
  reg = crcUpdate(reg, static_cast<std::uint8_t>(data_id >> 8));
  for (std::uint8_t i = 1; i < dlc; ++i) reg = crcUpdate(reg, data[i]);
  return static_cast<std::uint8_t>(reg ^ 0xFF);
}

void count(E2eReceiver& rx, Status s) {
  switch (s) {
    case Status::Ok: bump(rx.valid); break;
    case Status::UnknownId: bump(rx.unknown_id); break;
    case Status::WrongLength: bump(rx.wrong_length); break;
    case Status::BadCrc: bump(rx.bad_crc); break;
    case Status::CounterRepeated: bump(rx.counter_repeated); break;
    case Status::CounterJump: bump(rx.counter_jump); break;
    case Status::OutOfRange:
    case Status::NonFinite: bump(rx.out_of_range); break;
    case Status::Timeout: bump(rx.timeouts); break;
  }
}

Status checkSequence(E2eReceiver& rx, std::uint8_t counter) {
  if (!rx.have_counter) {
    rx.have_counter = true;
    rx.last_counter = counter;
    return Status::Ok;
  }
  const std::uint8_t delta = counterDelta(rx.last_counter, counter);
  if (delta == 0) return Status::CounterRepeated;
  rx.last_counter = counter;
  if (delta > rx.max_delta_counter) return Status::CounterJump;
  const std::uint32_t lost = delta - 1u;
  rx.lost_frames = (UINT32_MAX - rx.lost_frames < lost) ? UINT32_MAX : rx.lost_frames + lost;
  return Status::Ok;
}

Status checkTimeout(E2eReceiver& rx, std::uint32_t timeout_ms, std::uint64_t now_us) {
  const std::uint64_t age_us = now_us > rx.last_valid_us ? now_us - rx.last_valid_us : 0;
  if (age_us <= std::uint64_t{timeout_ms} * 1000u) return Status::Ok;
  if (!rx.timed_out) {
    rx.timed_out = true;
    rx.have_counter = false;
    bump(rx.timeouts);
  }
  return Status::Timeout;
}

}  // namespace lmpc::protocol
