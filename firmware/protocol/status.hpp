// Outcome of encoding or checking one frame. Each fault class is counted apart by E2eReceiver.
#pragma once

#include <cstdint>

namespace lmpc::protocol {

enum class Status : std::uint8_t {
  Ok = 0,
  UnknownId = 1,        // id not in the table, or not the frame this decoder expects
  WrongLength = 2,      // len differs from the table's dlc
  BadCrc = 3,           // CRC-8 J1850 over data ID + payload does not match byte 0
  CounterRepeated = 4,  // alive counter unchanged: sender stuck or frame replayed
  CounterJump = 5,      // counter advanced by more than max_delta_counter: frames lost
  OutOfRange = 6,       // a raw value outside the signal's [min, max] (counter 15 included)
  NonFinite = 7,        // encode only: NaN or infinity given for a signal
  Timeout = 8,          // no valid frame within the timeout (checkTimeout)
};

constexpr const char* toString(Status s) {
  switch (s) {
    case Status::Ok: return "ok";
    case Status::UnknownId: return "unknown_id";
    case Status::WrongLength: return "wrong_length";
    case Status::BadCrc: return "bad_crc";
    case Status::CounterRepeated: return "counter_repeated";
    case Status::CounterJump: return "counter_jump";
    case Status::OutOfRange: return "out_of_range";
    case Status::NonFinite: return "non_finite";
    case Status::Timeout: return "timeout";
  }
  return "unknown";
}

}  // namespace lmpc::protocol
